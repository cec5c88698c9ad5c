"""The bridge runner's multi-scale path end to end on a coarse chain: fault → long waves → run-up
particles → structure particles with the deck (under water, in the arriving wave); every output is
written and the summary is consistent. Wiring checks of the chain, not validation of its physics."""

import json

import h5py
import numpy as np
import pytest

from coupling.run import run
from coupling.scene_config import SceneConfig

pytestmark = pytest.mark.validate

STILL = 16.9

SCENE = {
    "scene": {"name": "coarse_chain", "dim": 2, "duration": 1.0},
    "swe": {
        "cell_size": 1000.0,
        "duration": 900.0,
        "fault": {
            "x": 42_000.0, "y": 0.0, "depth": 6_000.0, "strike": 0.0, "dip": 15.0, "rake": 90.0,
            "slip": 40.0, "length": 60_000.0, "width": 24_000.0,
        },
        "interface": {"x": 8_000.0, "y": 0.0, "z_bed": 0.0, "start": 800.0},
    },
    "particles": [
        {
            "name": "runup",
            "spacing": 4.0,
            "length": 100.0,
            "height": 50.0,
            "outflow": 92.0,
            "initial_water": {"x": [0.0, 100.0], "z": [0.0, STILL]},
        },
        {
            "name": "structure",
            "spacing": 1.0,
            "length": 30.0,
            "height": 40.0,
            "outflow": 28.0,
            "origin": [50.0, 0.0],
            "start": 2.0,
            "initial_water": {"x": [0.0, 28.0], "z": [0.0, STILL]},
        },
    ],
    "deck": {"x": 15.0, "damping": 0.05, "relative_tolerance": 1e-4, "absolute_tolerance": 1e-7},
}


@pytest.fixture(scope="module")
def outcome(tmp_path_factory):
    out = tmp_path_factory.mktemp("chain")
    outcome = run(SceneConfig.from_dict(SCENE), out, progress=False, mode="multiscale")
    return out, outcome.summary, outcome.chain, outcome.series


def test_every_output_is_written(outcome):
    out, result, _, _ = outcome
    for name in ("utatsu_bridge.h5", "runup.h5", "runup.xdmf", "structure.h5", "structure.xdmf", "deck.png"):
        assert (out / name).stat().st_size > 0
    with h5py.File(out / "utatsu_bridge.h5") as f:
        assert json.loads(f.attrs["summary"])["steps"] == result["steps"]
        assert np.all(f["swe/interface_depth"][:] > STILL - 0.2)  # the wave is arriving: never below still water
        assert f["deck/displacement"].shape == (result["stages"]["structure"]["steps"], 2)
        assert f["stages/structure/snapshots/snapshots"]


def test_wiring_summary_is_finite_and_the_deck_is_loaded(outcome):
    """Wiring check of the multi-scale path's summary: finite, its step count the stages' sum, and the water
    that arrives through the chain reaches the deck (a force above 5 % of its weight). This is not a physics
    check; an earlier "impulse check" here re-added the recorded water and contact forces, which are the body
    integrator's own inputs, so it held whatever the physics did and was removed."""
    _, result, chain, series = outcome
    for key in ("max_rotation_deg", "max_horizontal_force_N", "max_vertical_force_N", "wall_time_s"):
        assert np.isfinite(result[key])
    assert len(result["final_displacement_m"]) == 2 and np.all(np.isfinite(result["final_displacement_m"]))
    assert result["particles"] > 0 and result["steps"] == sum(c.result.steps for c in chain)
    weight = chain[-1].stage.deck_mass * 9.81
    assert np.max(np.abs(series["fluid_force"])) > 0.05 * weight
