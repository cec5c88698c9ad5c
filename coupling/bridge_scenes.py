"""The Utatsu Bridge scenes: the seed's case, the multi-scale chain, and the seed's stage as a 2D slice or a 3D span.

The scene files live in the repository's ``scenes/`` directory (:data:`SCENES`); see ``docs/scenes.md``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .interface import constant_inflow
from .scene_config import ParticleStageConfig, SceneConfig, load_scene
from .stage import WaterBody, build_stage
from .stage3d import build_stage_3d

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _with_finest_spacing(scene: SceneConfig, spacing: float | None) -> SceneConfig:
    if spacing is None:
        return scene
    stages = scene.particles[:-1] + (dataclasses.replace(scene.particles[-1], spacing=spacing),)
    return dataclasses.replace(scene, particles=stages)


def seed_scene(
    spacing: float | None = None, velocity: float = 10.0, surface: float = 15.0, duration: float = 3.5
) -> SceneConfig:
    """The seed's case (``scenes/utatsu_seed_2d.toml``) with its inflow velocity (m/s), height (m),
    duration (s) and, given, the structure stage's spacing (m)."""
    scene = load_scene(SCENES / "utatsu_seed_2d.toml")
    inflow = dataclasses.replace(scene.inflow, velocity=velocity, surface=surface)
    return _with_finest_spacing(dataclasses.replace(scene, inflow=inflow, duration=duration), spacing)


def multiscale_scene(spacing: float | None = None) -> SceneConfig:
    """The default chain (``scenes/utatsu_multiscale_2d.toml``), the structure stage at ``spacing`` (m) if given."""
    return _with_finest_spacing(load_scene(SCENES / "utatsu_multiscale_2d.toml"), spacing)


def seed_stages(
    spacing: float, duration: float, width: float, length: float, cfl: float | None = None
) -> tuple[SceneConfig, ParticleStageConfig, ParticleStageConfig]:
    """The seed scene's structure stage cut to ``length`` (outflow 5 m before its end) as a 2D slice
    and as a 3D channel ``width`` wide, with the seed's deck, inflow and reservoir (and CFL number
    ``cfl`` in place of the seed's 0.2 where given). Returns (scene, slice, span)."""
    scene = seed_scene(spacing, duration=duration)
    base = dataclasses.replace(scene.particles[0], length=length, outflow=length - 5.0)
    if cfl is not None:
        base = dataclasses.replace(base, cfl=cfl)
    slice_2d = dataclasses.replace(base, name="slice_2d")
    span_3d = dataclasses.replace(base, name="span_3d", width=width, origin=None)
    return scene, slice_2d, span_3d


def build_seed_stage(run: str, spacing: float, duration: float, width: float, length: float):
    """The built stage of ``run``: "3d" (:func:`coupling.stage3d.build_stage_3d`, fed across the whole
    width), "2d" (:func:`coupling.stage.build_stage`), or "2d_cfl<number>" (the 2D slice at that CFL
    number), from :func:`seed_stages`."""
    cfl = float(run.removeprefix("2d_cfl")) if run.startswith("2d_cfl") else None
    scene, slice_2d, span_3d = seed_stages(spacing, duration, width, length, cfl)
    inflow = scene.inflow
    water = (WaterBody(x=(0.0, inflow.front), z=(0.0, inflow.surface), speed=inflow.velocity),)
    if run == "3d":
        series = constant_inflow(inflow.surface, inflow.velocity, duration, transverse=(0.0, width))
        return build_stage_3d(span_3d, series, duration=duration, water=water, deck=scene.deck)
    series = constant_inflow(inflow.surface, inflow.velocity, duration)
    return build_stage(slice_2d, series, duration=duration, water=water, deck=scene.deck)
