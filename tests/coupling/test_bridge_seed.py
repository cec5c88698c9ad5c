"""The seed case of the bridge runner (coupling/run.py), 2D slice at 0.5 m.

Two runs, each shared by the tests of its module-scoped fixture:
- the seed's inflow, 15 m of water at 10 m/s, for 2.75 s: the time the deck takes at 0.5 m to tip
  landward about its landward shear keys, clear them and be carried off the pier cap (its centre
  passes 4.3 m at 2.3 s; docs/accuracy.md, "Bridge deck in the seed case (2D)");
- a slow inflow, 15 m at 2 m/s, for 1.5 s: the reservoir drains as a dam break and its water stays
  below the girders (8 m) over the whole 3.5 s of the seed, so the deck must stay on its bearings,
  carried by them; this checks the support and that nothing but the water moves the deck.

0.5 m is the scene's default spacing: at 1 m the 0.5 m shear keys round away, so nothing but
the bearing pads holds the deck. The seed outcome is not converged in spacing: washed away at 1, 0.5,
0.4 and 0.25 m, slid to its keys and held at 0.35 and 0.3 m (docs/accuracy.md, "Bridge deck in the seed
case (2D)"). The tests of the fast run's outcome (lifted, off its piers, turned) are therefore regression
checks, named ``test_regression_…``: they pin this code's verdict at 0.5 m with bounds from the geometry,
and are not a validation of the bridge. The fast run's peak force is checked against the momentum flux at
the spread the loads show across spacings (they do agree, 452–590 kN/m over 50 ms at 0.25–1 m).
"""

import json
import math

import h5py
import numpy as np
import pytest

from coupling.bridge_scenes import seed_scene
from coupling.run import run
from sphjax import BODY

SPACING = 0.5
FAST, FAST_DURATION = 10.0, 2.75
SLOW, SLOW_DURATION = 2.0, 1.5
SURFACE = 15.0
WATER_DENSITY = 1000.0
GRAVITY = 9.81


def _run(tmp_path_factory, name, velocity, duration):
    out = tmp_path_factory.mktemp(name)
    scene = seed_scene(SPACING, velocity, surface=SURFACE, duration=duration)
    outcome = run(scene, out, progress=False, mode="seed")
    chain = outcome.chain
    return {"result": outcome.summary, "chain": chain, "series": outcome.series, "out": out, "span": chain[-1].stage.span}


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    return _run(tmp_path_factory, "seed_fast", FAST, FAST_DURATION)


@pytest.fixture(scope="module")
def slow(tmp_path_factory):
    return _run(tmp_path_factory, "seed_slow", SLOW, SLOW_DURATION)


# ---- the seed's inflow: lifted, pushed off its piers, turned landward -----------------------------


@pytest.mark.validate
def test_regression_fast_inflow_lifts_the_deck_over_its_shear_keys(fast):
    """Regression check, not validation: pins the current verdict at 0.5 m, which docs/accuracy.md shows is not
    converged (at 0.35 and 0.3 m the deck rises 0.21 and 0.13 m and stays behind its keys). To leave its piers landward the deck must rise over the shear keys: nominally they reach
    shear_key_height - bearing_height (0.25 m) above the girder bottoms; on the 0.5 m lattice the
    deck's bottom particles must rise until they pass one spacing above the keys' top particles."""
    span, stage = fast["span"], fast["chain"][-1].stage
    nominal = span.shear_key_height - span.bearing_height
    particles = stage.state.fluid.particles
    deck = np.asarray(particles.position)[np.asarray(particles.kind) == BODY]
    lattice = stage.structure[:, 1].max() + SPACING - deck[:, 1].min()
    assert nominal > 0 and lattice > 0
    lift = fast["series"]["displacement"][:, 1].max()
    assert lift > max(nominal, lattice), f"max lift {lift:.3f} m does not clear the shear keys ({nominal}, {lattice} m)"


@pytest.mark.validate
def test_regression_fast_inflow_pushes_the_deck_landward_off_its_piers(fast):
    """Regression check, not validation: pins the current verdict at 0.5 m ("washed away"), which
    docs/accuracy.md shows is not converged (at 0.35 m the deck slides to its keys and is held). Off its piers: the centre has moved landward (+x) by more than half the pier cap's width, so
    no girder is above the cap any more; and washed_away says so."""
    span = fast["span"]
    dx = fast["series"]["displacement"][-1, 0]
    assert dx > 0.5 * span.pier_cap_width, f"final landward displacement {dx:.2f} m is on the cap"
    assert fast["result"]["washed_away"] is True


@pytest.mark.validate
def test_regression_fast_inflow_turns_the_deck_landward(fast):
    """Regression check, not validation: pins the current verdict at 0.5 m, which docs/accuracy.md shows is not
    converged (at 0.35 and 0.3 m the largest rotation is 3.0° and 1.1°). Landward overturning is clockwise with x landward and z up: a negative angle. More than 10°:
    resting on its outer bearings the deck can tilt by at most atan(0.25 / 8.2) = 1.7° (the keys'
    reach over the girder extent) before its seaward girder leaves the cap, so 10° is a deck tipped
    about its landward support, not one rocking on its bearings."""
    span = fast["span"]
    rotation = fast["series"]["rotation_deg"]
    rocking = math.degrees(math.atan((span.shear_key_height - span.bearing_height) / span.girder_extent))
    assert rocking < 2.0
    assert rotation.min() < -10.0, f"most landward rotation {rotation.min():.1f}°"
    assert rotation.max() < -0.2 * rotation.min(), "the deck turned seaward as much as landward"


@pytest.mark.validate
def test_wiring_recorded_rotation_sign_agrees_with_the_particles(fast):
    """Wiring check of the sign convention (the body's particles are placed from its rigid state, so this is
    not an independent measurement of the rotation). The recorded angle is the tilt of the deck's particles: the section is symmetric about its
    centre line, so its long principal axis is the deck's x axis, and at the end that axis makes
    the recorded angle with the horizontal; negative, the seaward (−x) end is the higher."""
    state = fast["chain"][-1].result.state.fluid
    kind = np.asarray(state.particles.kind)
    deck = np.asarray(state.particles.position)[kind == BODY]
    values, vectors = np.linalg.eigh(np.cov(deck.T))
    axis = vectors[:, np.argmax(values)]
    tilt = math.degrees(math.atan(axis[1] / axis[0]))
    final = fast["series"]["rotation_deg"][-1]
    left, right = deck[deck[:, 0] < np.median(deck[:, 0])], deck[deck[:, 0] >= np.median(deck[:, 0])]
    assert final < 0 and tilt < 0 and left[:, 1].mean() > right[:, 1].mean()
    assert tilt == pytest.approx(final, abs=0.5)


@pytest.mark.validate
def test_fast_inflow_force_against_the_momentum_flux(fast):
    """The water's peak horizontal force (50 ms mean, per metre) against ρ u² h over the deck's
    depth h (girders, slab and curbs: 2.1 m), 210 kN/m. The load is the part of the answer that agrees
    across spacings: 452–590 kN/m, 2.15–2.81 ρu²h, at 1, 0.5, 0.4, 0.35, 0.3 and 0.25 m (docs/accuracy.md,
    "Why the outcome depends on the spacing"; 556 kN/m = 2.65 at 0.5 m over 3.5 s, and 555 kN/m = 2.64 in
    this 2.75 s run). Bound: that spread with a margin of 0.05 either side, 2.1–2.9: a force 10 % higher or
    20 % lower than measured fails, and so does a wrong density or a lost area factor."""
    span = fast["span"]
    depth = span.deck_depth + span.curb_height
    reference = WATER_DENSITY * FAST**2 * depth
    peak = fast["result"]["max_horizontal_force_smoothed_N"]
    assert 2.1 < peak / reference < 2.9, f"peak {peak / 1e3:.0f} kN/m against ρu²h = {reference / 1e3:.0f} kN/m"
    assert fast["result"]["max_horizontal_force_N"] >= peak


# ---- a slow inflow: the deck stays on its piers -----------------------------------------------------


@pytest.mark.validate
def test_slow_inflow_leaves_the_deck_on_its_piers(slow):
    series = slow["series"]
    assert np.abs(series["displacement"]).max() < 0.03, "the deck moved more than 3 cm"
    assert np.abs(series["rotation_deg"]).max() < 1.0
    assert slow["result"]["washed_away"] is False


@pytest.mark.validate
def test_slow_inflow_deck_is_carried_by_its_bearings(slow):
    """The deck stays within 1 mm of its seat: concrete Hertz pads indent by about 0.1 mm under its weight.
    The balance of the bearings' contact force and the water's vertical force with the weight m g is a wiring
    check of the recorded series, not a measurement: both are the body integrator's own inputs, so their mean
    differs from m g only by m Δv / T whatever the physics (< 0.5 % for the few cm/s the deck rattles at)."""
    series = slow["series"]
    weight = slow["result"]["deck_mass_kg_per_m"] * GRAVITY
    support = series["contact_force"][:, 1] + series["fluid_force"][:, 1]
    assert support.mean() == pytest.approx(weight, rel=0.01)
    assert np.abs(series["displacement"]).max() < 1e-3


# ---- what a run writes ---------------------------------------------------------------------------


KEYS = (
    "max_rotation_deg",
    "max_horizontal_force_N",
    "max_vertical_force_N",
    "final_displacement_m",
    "washed_away",
    "particles",
    "steps",
    "wall_time_s",
)


@pytest.mark.validate
@pytest.mark.parametrize("name", ["fast", "slow"])
def test_summary_keys_exist_and_are_finite(name, request):
    run = request.getfixturevalue(name)
    result = run["result"]
    for key in KEYS:
        assert key in result, key
    for key in ("max_rotation_deg", "max_horizontal_force_N", "max_vertical_force_N", "wall_time_s"):
        assert isinstance(result[key], float) and math.isfinite(result[key]) and result[key] >= 0, key
    assert len(result["final_displacement_m"]) == 2 and all(math.isfinite(v) for v in result["final_displacement_m"])
    assert isinstance(result["washed_away"], bool)
    assert isinstance(result["particles"], int) and result["particles"] > 0
    steps = result["steps"]
    dt = result["stages"]["structure"]["dt_s"]
    duration = FAST_DURATION if name == "fast" else SLOW_DURATION
    assert isinstance(steps, int) and steps == round(duration / dt)
    assert json.loads(json.dumps(result)) == result


@pytest.mark.validate
@pytest.mark.parametrize("name", ["fast", "slow"])
def test_outputs_are_written(name, request):
    run = request.getfixturevalue(name)
    out, result = run["out"], run["result"]
    for file in ("utatsu_bridge.h5", "structure.h5", "structure.xdmf", "deck.png", "snapshots.png"):
        assert (out / file).is_file() and (out / file).stat().st_size > 0, file
    with h5py.File(out / "utatsu_bridge.h5", "r") as f:
        assert json.loads(f.attrs["summary"]) == result
        deck = f["deck"]
        assert deck["time"].shape == (result["steps"],)
        assert deck["displacement"].shape == (result["steps"], 2)
        np.testing.assert_allclose(deck["displacement"][-1], result["final_displacement_m"], rtol=1e-6)
        assert "structure" in f["stages"] and "snapshots" in f["stages/structure"]


# ---- the threshold search (coupling/threshold.py) ------------------------------------------------


def test_bisection_brackets_a_step_threshold():
    from coupling.threshold import bisect

    def trial(v):
        return {"lost": v > 6.3, "final_displacement_m": [0.0, 0.0], "max_rotation_deg": 0.0, "wall_time_s": 0.0}

    found = bisect(2.0, 10.0, 0.5, trial, criterion="lost", report=lambda line: None)
    low, high = found["bracket_m_s"]
    assert low <= 6.3 < high and high - low <= 0.5
    assert [r["lost"] for r in found["runs"][:2]] == [False, True]
    assert len(found["runs"]) == 2 + 4  # the ends, then log2(8 / 0.5) halvings
    assert all(b[0] <= 6.3 < b[1] for b in found["brackets"])
    with pytest.raises(ValueError, match="--high"):
        bisect(2.0, 5.0, 0.5, trial, criterion="lost", report=lambda line: None)
