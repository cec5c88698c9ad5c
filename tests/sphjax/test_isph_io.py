"""HDF5 run files and their XDMF sidecar (sphjax/io.py): what is written is what is read back."""

import dataclasses
import json
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

import sphjax
from sphjax import scenes
from sphjax.io import DIAGNOSTIC_FIELDS, RunWriter, read_diagnostics, read_metadata, read_snapshots

STEPS, CHUNK = 6, 2


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 3 x 3-particle tank, 6 steps in chunks of 2: a snapshot at the start and after each chunk."""
    scene = scenes.hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)
    path = tmp_path_factory.mktemp("io") / "tank.h5"
    description = {"name": "hydrostatic_tank", **scene.description}
    with RunWriter(path, scene.config, scene.params, description) as writer:
        assert writer.snapshot(scene.state)
        state, config, history = sphjax.simulate(
            scene.state, scene.params, scene.config, steps=STEPS, chunk=CHUNK, callback=writer.snapshot, progress=False
        )
        writer.diagnostics(history, config=config)
    return scene, state, config, history, path


def test_snapshots_round_trip(run):
    scene, state, config, _, path = run
    snapshots = read_snapshots(path)
    assert [s.step for s in snapshots] == [0, 2, 4, 6]
    np.testing.assert_allclose([s.time for s in snapshots], np.arange(0, STEPS + 1, CHUNK) * config.dt, rtol=1e-5)
    n = int(np.asarray(scene.state.particles.active).sum())
    for s in snapshots:
        assert s.position.shape == (n, 2) and s.velocity.shape == (n, 2)
        assert s.pressure.shape == s.kind.shape == s.index.shape == (n,)
    assert int((snapshots[0].kind == sphjax.FLUID).sum()) == scene.description["fluid_particles"] == 9
    np.testing.assert_array_equal(snapshots[-1].position, np.asarray(state.particles.position))
    np.testing.assert_array_equal(snapshots[-1].pressure, np.asarray(state.particles.pressure))


def test_only_active_particles_are_written(tmp_path):
    scene = scenes.hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)
    particles = scene.state.particles
    active = np.asarray(particles.active).copy()
    active[[0, 4]] = False
    state = dataclasses.replace(scene.state, particles=dataclasses.replace(particles, active=np.asarray(active)))
    with RunWriter(tmp_path / "masked.h5", scene.config, scene.params) as writer:
        writer.snapshot(state)
    (snapshot,) = read_snapshots(tmp_path / "masked.h5")
    np.testing.assert_array_equal(snapshot.index, np.flatnonzero(active))
    np.testing.assert_array_equal(snapshot.position, np.asarray(particles.position)[active])


def test_attributes_hold_config_params_and_scene(run):
    scene, _, config, _, path = run
    meta = read_metadata(path)
    assert meta["config"] == config
    for field in dataclasses.fields(sphjax.ISPHParams):
        np.testing.assert_allclose(meta["params"][field.name], np.asarray(getattr(scene.params, field.name)))
    assert meta["scene"]["name"] == "hydrostatic_tank" and meta["scene"]["depth"] == 0.3
    with h5py.File(path, "r") as file:
        assert file.attrs["config.domain_lo"].shape == (2,)
        assert {f"config.{f.name}" for f in dataclasses.fields(sphjax.ISPHConfig)} <= set(file.attrs)
        assert json.loads(file.attrs["scene"])["fluid_particles"] == 9


def test_diagnostics_series(run):
    _, _, config, history, path = run
    stored = read_diagnostics(path)
    assert set(stored) == set(DIAGNOSTIC_FIELDS) | {"step", "time"}
    for name in DIAGNOSTIC_FIELDS:
        np.testing.assert_array_equal(stored[name], history[name])
    np.testing.assert_array_equal(stored["step"], np.arange(1, STEPS + 1))
    np.testing.assert_allclose(stored["time"], np.arange(1, STEPS + 1) * config.dt)


def test_diagnostics_append_across_simulate_calls(tmp_path):
    scene = scenes.hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)
    with RunWriter(tmp_path / "two.h5", scene.config, scene.params) as writer:
        state, config, first = sphjax.simulate(
            scene.state, scene.params, scene.config, steps=2, chunk=2, progress=False
        )
        writer.diagnostics(first)
        _, _, second = sphjax.simulate(state, scene.params, config, steps=3, chunk=3, progress=False)
        writer.diagnostics(second)
    stored = read_diagnostics(tmp_path / "two.h5")
    np.testing.assert_array_equal(stored["step"], np.arange(1, 6))
    np.testing.assert_array_equal(
        stored["ppe_iterations"], np.concatenate([first["ppe_iterations"], second["ppe_iterations"]])
    )


def test_xdmf_references_existing_datasets(run):
    _, _, _, _, path = run
    xdmf = path.with_suffix(".xdmf")
    root = ET.parse(xdmf).getroot()
    collection = root.find("Domain/Grid")
    assert collection.get("GridType") == "Collection" and collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    snapshots = read_snapshots(path)
    assert len(grids) == len(snapshots)
    checked = 0
    with h5py.File(path, "r") as file:
        for grid, snapshot in zip(grids, snapshots):
            assert float(grid.find("Time").get("Value")) == pytest.approx(snapshot.time)
            topology = grid.find("Topology")
            assert topology.get("TopologyType") == "Polyvertex"
            assert int(topology.get("NumberOfElements")) == len(snapshot.pressure)
            assert grid.find("Geometry").get("GeometryType") == "XY"
            names = {a.get("Name") for a in grid.findall("Attribute")}
            assert {"pressure", "kind", "velocity_x", "velocity_z"} <= names
            for item in grid.iter("DataItem"):
                if item.get("Format") != "HDF":
                    continue
                filename, dataset = item.text.strip().split(":")
                assert filename == path.name
                assert dataset in file, dataset
                assert tuple(int(n) for n in item.get("Dimensions").split()) == file[dataset].shape
                assert int(item.get("Precision")) == file[dataset].dtype.itemsize
                checked += 1
    assert checked == len(grids) * 6  # position, pressure, kind, index, velocity twice (two hyperslabs)


def test_interval_skips_snapshots(tmp_path):
    scene = scenes.hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)
    dt = scene.config.dt
    with RunWriter(tmp_path / "cadence.h5", scene.config, scene.params, interval=3.7 * dt) as writer:
        state, _, _ = sphjax.simulate(
            scene.state, scene.params, scene.config, steps=10, chunk=1, callback=writer.snapshot, progress=False
        )
        assert not writer.snapshot(state)  # step 10 is before the next due time, 12.1 dt
        assert writer.snapshot(state, force=True)
        assert not writer.snapshot(state, force=True)  # the same step twice is never written
    # due times 4.7 dt, 8.4 dt, 12.1 dt; a state within half a step of one is written
    assert [s.step for s in read_snapshots(tmp_path / "cadence.h5")] == [1, 5, 8, 10]


def test_bad_input_is_refused(tmp_path):
    scene = scenes.hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)
    with pytest.raises(ValueError, match="interval"):
        RunWriter(tmp_path / "a.h5", scene.config, scene.params, interval=0.0)
    with pytest.raises(ValueError, match="description"):
        RunWriter(tmp_path / "b.h5", scene.config, scene.params, {"bad": object()})
    with pytest.raises(TypeError, match="config"):
        RunWriter(tmp_path / "c.h5", {"dim": 2}, scene.params)
    with RunWriter(tmp_path / "d.h5", scene.config, scene.params) as writer:
        with pytest.raises(ValueError, match="history.ppe_residual"):
            writer.diagnostics({"ppe_iterations": np.zeros(3)})
        full = {name: np.zeros(3) for name in DIAGNOSTIC_FIELDS}
        with pytest.raises(ValueError, match="history.extra"):
            writer.diagnostics({**full, "extra": np.zeros(3)})
        with pytest.raises(ValueError, match="history.cfl"):
            writer.diagnostics({**full, "cfl": np.zeros(4)})
    with pytest.raises(RuntimeError, match="closed"):
        writer.snapshot(scene.state)


def test_experiments_write_their_files_and_metrics(tmp_path):
    """Smoke runs of experiments.hydrostatic and experiments.dam_break at toy size: files and JSON keys."""
    from experiments import dam_break, hydrostatic

    out = tmp_path / "hydrostatic"
    metrics = hydrostatic.main(
        [
            "--spacing",
            "0.1",
            "--depth",
            "0.5",
            "--time",
            "0.1",
            "--out",
            str(out),
            "--json",
            str(out / "m.json"),
            "--no-progress",
        ]
    )
    assert json.loads((out / "m.json").read_text()) == json.loads(json.dumps(metrics))
    for key in (
        "pressure_rms_error",
        "density_deviation",
        "particles_left_tank",
        "kinetic_energy",
        "wall_time_s",
        "steps",
        "particles",
    ):
        assert key in metrics, key
    assert {"first", "last", "max"} <= set(metrics["kinetic_energy"])
    assert (out / "hydrostatic.png").stat().st_size > 0 and (out / "run.xdmf").is_file()
    assert read_snapshots(out / "run.h5")[-1].step == metrics["steps"]

    out = tmp_path / "dam_break"
    metrics = dam_break.main(
        ["--resolution", "8", "--time", "0.05", "--out", str(out), "--json", str(out / "m.json"), "--no-progress"]
        + ["--compilation-cache", "none"]
    )
    for key in (
        "front",
        "front_rms_unshifted",
        "front_rms_shifted",
        "wall_time_s",
        "stepping_time_s",
        "compile_time_s",
        "steps",
        "particles",
        "fluid_particles",
        "dx",
        "ppe_iterations_mean",
    ):
        assert key in metrics, key
    front = np.asarray(metrics["front"])
    assert front[0].tolist() == [0.0, 1.0] and front.shape == (metrics["steps"] // metrics["chunk"] + 1, 2)
    assert np.all(np.diff(front[:, 0]) > 0)
    # 0.05 s is far too short for the comparison over 0.4 <= T <= 3: reported as null with the reason
    assert metrics["front_rms_unshifted"] is None and "covers" in metrics["front_rms_problems"]["unshifted"]
    assert len(read_diagnostics(out / "run.h5")["step"]) == metrics["steps"]
    assert (out / "snapshots.png").stat().st_size > 0 and (out / "front.png").stat().st_size > 0

    adaptive = dam_break.main(
        ["--resolution", "8", "--time", "0.05", "--out", str(out), "--no-progress", "--time-step", "adaptive"]
        + ["--compilation-cache", "none"]
    )
    np.testing.assert_allclose(adaptive["front_time_s"], [0.0, 0.015, 0.03, 0.045, 0.05], atol=1e-6)
    assert adaptive["steps"] == len(read_diagnostics(out / "run.h5")["step"])
