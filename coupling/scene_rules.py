"""How the sections of a scene combine (docs/scenes.md, "Combining stages"): the checks that
:class:`coupling.scene_config.SceneConfig` makes across its sections once each is valid on its own, and the
values it fills in from the others (the interface's bed, the long-wave duration, the deck's y). Each
raises a :class:`~coupling.scene_keys.SceneError` whose field is relative to the section checked."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .scene_keys import SceneError, within
from .scene_stages import ConstantInflowConfig, ParticleStageConfig
from .scene_swe import SWEStageConfig

if TYPE_CHECKING:
    from .scene_config import DeckConfig

RESERVED_STAGE_NAMES = ("swe", "inflow", "deck")


def check_combination(scene) -> None:
    """Which stages a scene may combine: at least one; at most two particle stages; one source of water
    for the first; an interface exactly when [swe] feeds particles; a deck only with particles; stage
    names unique and not reserved."""
    if scene.swe is None and not scene.particles:
        raise SceneError("scene", "no stage: give [swe] and/or [[particles]]")
    if len(scene.particles) > 2:
        raise SceneError("particles", f"at most two particle stages (coarse, then fine), got {len(scene.particles)}")
    if scene.inflow is not None and not scene.particles:
        raise SceneError("inflow", "feeds a particle stage: add [[particles]]")
    if scene.inflow is not None and scene.swe is not None:
        raise SceneError("inflow", "the first particle stage takes its water from [swe] or from [inflow], not both")
    if scene.swe is not None and scene.particles and scene.swe.interface is None:
        raise SceneError("swe.interface", "required: where the particle stage starts in the long-wave grid")
    if scene.swe is not None and not scene.particles and scene.swe.interface is not None:
        raise SceneError("swe.interface", "only with [[particles]] to feed")
    if scene.deck is not None and not scene.particles:
        raise SceneError("deck", "needs a particle stage: the deck sits in the finest [[particles]] stage")
    names = [stage.name for stage in scene.particles]
    for index, name in enumerate(names):
        if name in RESERVED_STAGE_NAMES:
            raise SceneError(
                f"particles[{index}].name", f"{name!r} is reserved ({', '.join(RESERVED_STAGE_NAMES)})"
            )
        if name in names[:index]:
            raise SceneError(f"particles[{index}].name", f"{name!r} is already the name of particles[0]")


def check_stage(scene, index: int, stage: ParticleStageConfig) -> None:
    """Particle stage ``index`` against the scene: its dimension; the first without origin or start and
    with water; a fine stage finer than the coarse one, inside it, on its bed, its face in its water."""
    if stage.dim != scene.dim:
        if scene.dim == 3:
            raise SceneError("width", "required in 3D: the stage's extent across the flow (m)")
        raise SceneError("width", f"only in 3D (scene.dim = 3), got {stage.width:g}")
    if index == 0:
        if any(stage.origin):
            raise SceneError("origin", "only a fine stage (particles[1]) has an origin in the coarse stage's frame")
        if stage.start != 0.0:
            raise SceneError("start", "only a fine stage (particles[1]) starts later on the coarse stage's clock")
        if scene.swe is None and scene.inflow is None and stage.initial_water is None:
            raise SceneError(
                "initial_water", "required: without [swe] or [inflow] the stage's only water is this block"
            )
        return
    coarse = scene.particles[0]
    if not stage.spacing < coarse.spacing:
        raise SceneError(
            "spacing", f"must be smaller than particles[0].spacing ({coarse.spacing:g} m), got {stage.spacing:g}"
        )
    lo, hi = stage.origin, tuple(o + e for o, e in zip(stage.origin, stage.extent))
    if any(a < -1e-9 for a in lo) or any(b > e + 1e-9 for b, e in zip(hi, coarse.extent)):
        box = " × ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))
        domain = " × ".join(f"[0, {e:g}]" for e in coarse.extent)
        raise SceneError("origin", f"the stage's box {box} m must lie inside particles[0]'s domain {domain} m")
    x0, z0 = stage.origin[0], stage.origin[-1]
    samples = {0.0, stage.length} | {x for x, _ in stage.bed or ()}
    samples |= {x - x0 for x, _ in coarse.bed or () if 0.0 <= x - x0 <= stage.length}
    for x in sorted(samples):
        fine, below = stage.bed_height(x), coarse.bed_height(x0 + x) - z0
        if abs(fine - below) > 0.5 * coarse.spacing:
            raise SceneError(
                "bed",
                f"lies at z = {fine:g} m at x = {x:g} m, where particles[0]'s bed lies at {below:g} m in this "
                f"frame; the beds must agree within half the coarse spacing ({0.5 * coarse.spacing:g} m)",
            )
    face = x0 + stage.face
    if not coarse.face <= face < coarse.end:
        raise SceneError(
            "face",
            f"at x = {face:g} m in particles[0]'s frame must lie where it has water, "
            f"in [{coarse.face:g}, {coarse.end:g}) m",
        )


def check_inflow(inflow: ConstantInflowConfig, stage: ParticleStageConfig) -> None:
    """The constant inflow's front and surface inside the first particle stage."""
    if not stage.face < inflow.front <= stage.end:
        raise SceneError(
            "front",
            f"must lie in (face, outflow] = ({stage.face:g}, {stage.end:g}] m of particles[0], "
            f"got {inflow.front:g}",
        )
    bed = stage.bed_height(stage.face)
    if not bed < inflow.surface < stage.height:
        raise SceneError(
            "surface",
            f"must lie above the bed at the face ({bed:g} m) and below the stage's height "
            f"({stage.height:g} m), got {inflow.surface:g}",
        )


def with_interface_bed(swe: SWEStageConfig, stage: ParticleStageConfig) -> SWEStageConfig:
    """``swe`` with its interface's ``z_bed`` filled in from the first particle stage's bed at its face, or
    checked against it (within half a spacing)."""
    interface = swe.interface
    bed = stage.bed_height(stage.face)
    if interface.z_bed is None:
        return dataclasses.replace(swe, interface=dataclasses.replace(interface, z_bed=bed))
    if abs(interface.z_bed - bed) > 0.5 * stage.spacing:
        raise SceneError(
            "z_bed",
            f"must match particles[0]'s bed at its face ({bed:g} m, within half a spacing), "
            f"got {interface.z_bed:g}",
        )
    return swe


def with_swe_duration(scene) -> SWEStageConfig | None:
    """The scene's ``swe`` with its duration filled in (what the particle stages need of it, or the
    scene's duration without them), or checked to cover that."""
    particle_time = scene.duration + (scene.particles[1].start if len(scene.particles) == 2 else 0.0)
    if scene.swe is None:
        return None
    if not scene.particles:
        needed, what = scene.duration, "scene.duration"
    else:
        needed, what = scene.swe.interface.start + particle_time, "interface.start + the particle stages' time"
    if scene.swe.duration is None:
        with within("swe"):
            return dataclasses.replace(scene.swe, duration=needed)
    if not scene.particles and scene.swe.duration != needed:
        raise SceneError(
            "swe.duration",
            f"is the scene's duration in a long-wave-only scene ({needed:g} s), got {scene.swe.duration:g}",
        )
    if scene.swe.duration < needed - 1e-9:
        raise SceneError("swe.duration", f"must cover {what} ({needed:g} s), got {scene.swe.duration:g}")
    return scene.swe


def placed_deck(scene) -> DeckConfig:
    """The scene's deck checked to sit in the finest stage, with its ``y`` filled in (mid-width) in 3D."""
    stage, deck = scene.particles[-1], scene.deck
    if not stage.face < deck.x < stage.end:
        raise SceneError(
            "x",
            f"must lie between the face and the outflow of {stage.name!r}, ({stage.face:g}, {stage.end:g}) m, "
            f"got {deck.x:g}",
        )
    if scene.dim == 2 and deck.y is not None:
        raise SceneError("y", "only in 3D")
    if scene.dim == 3:
        if deck.y is None:
            deck = dataclasses.replace(deck, y=0.5 * stage.width)
        elif not 0.0 < deck.y < stage.width:
            raise SceneError("y", f"must lie in (0, width) = (0, {stage.width:g}) m, got {deck.y:g}")
    if deck.geometry is not None and not isinstance(deck.geometry, tuple):
        _check_deck_fits(scene.dim, stage, deck, deck.geometry)
    return deck


def _check_deck_fits(dim: int, stage: ParticleStageConfig, deck: DeckConfig, span):
    """The span's section (and in 3D its length) inside the finest stage, its top below the stage's lid."""
    half = 0.5 * getattr(span, "deck_width", 0.0)
    if not (stage.face < deck.x - half and deck.x + half < stage.end):
        raise SceneError(
            "x",
            f"the deck, {2 * half:g} m wide, spans [{deck.x - half:g}, {deck.x + half:g}] m; it must lie between "
            f"the face and the outflow of {stage.name!r}, ({stage.face:g}, {stage.end:g}) m",
        )
    parts = ("deck_bottom_height", "girder_depth", "slab_thickness", "curb_height")
    if all(hasattr(span, name) for name in parts):
        top = stage.bed_height(deck.x) + sum(getattr(span, name) for name in parts)
        if not top < stage.height:
            raise SceneError(
                "geometry",
                f"the deck's top at z = {top:g} m (bed + deck_bottom_height + girder_depth + slab_thickness "
                f"+ curb_height) must lie below {stage.name!r}'s height ({stage.height:g} m)",
            )
    if dim == 3 and hasattr(span, "span_length"):
        half_span = 0.5 * span.span_length
        if not (deck.y - half_span >= 0.0 and deck.y + half_span <= stage.width):
            raise SceneError(
                "y",
                f"the span, {span.span_length:g} m long, covers [{deck.y - half_span:g}, {deck.y + half_span:g}] m "
                f"across; it must lie in {stage.name!r}'s width [0, {stage.width:g}] m",
            )
