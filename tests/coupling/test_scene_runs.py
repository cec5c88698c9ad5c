"""Scenes build only their stages: the runner takes a particles-only tank and a long-wave-only scene."""

import dataclasses
import json

import h5py
import numpy as np

from coupling.bridge_scenes import SCENES
from coupling.run import run
from coupling.scene_config import load_scene


def test_particles_only_tank_runs_without_inflow_or_deck(tmp_path):
    """The dam-break tank: no face, no outflow, no deck; the water stays in the closed tank (its walls, not a
    count: the step never changes ``active`` or ``kind``, so a closed tank's fluid count cannot change) and every
    pressure solve converged."""
    scene = load_scene(SCENES / "dam_break.toml")
    scene = dataclasses.replace(scene, duration=0.15)
    outcome = run(scene, tmp_path, progress=False)
    result, chain, series = outcome.summary, outcome.chain, outcome.series
    assert series is None and "washed_away" not in result
    stage = chain[0]
    assert stage.stage.inflow is None and stage.stage.coupled is None
    particles = stage.result.state.particles
    fluid = np.asarray(particles.is_fluid)
    assert stage.result.diagnostics["fluid.ppe_converged"].all()
    position = np.asarray(particles.position)[fluid]
    assert position[:, 0].min() > 0.0 and position[:, 0].max() < scene.particles[0].length
    with h5py.File(tmp_path / "utatsu_bridge.h5") as f:
        assert "deck" not in f and "stages/tank/snapshots" in f
    assert not (tmp_path / "deck.png").exists()


def test_long_wave_only_scene_writes_its_gauges(tmp_path):
    scene = load_scene(SCENES / "swe_only.toml")
    swe = dataclasses.replace(scene.swe, cell_size=1000.0, duration=600.0)
    outcome = run(dataclasses.replace(scene, swe=swe, duration=600.0), tmp_path, progress=False)
    result, chain = outcome.summary, outcome.chain
    assert chain == [] and result["stages"]["swe"]["cell_size_m"] == 1000.0
    with h5py.File(tmp_path / "utatsu_bridge.h5") as f:
        elevation = f["swe/point_elevation"][:]
        assert elevation.shape == (len(f["swe/time"]), len(json.loads(f["swe"].attrs["gauge_names"])))
        assert json.loads(f.attrs["summary"])["steps"] == result["steps"]
    offshore = result["max_gauge_elevation_m"]["offshore"]
    assert 0.1 < offshore < 20.0
    assert (tmp_path / "gauges.png").stat().st_size > 0
