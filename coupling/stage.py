"""Building a particle stage of the chain from its scene config: bed, water, inflow buffer, bridge.

One builder, :func:`build_stage`, for the 2D vertical slice (x along the flow, z up;
:mod:`coupling.stage2d`) and the 3D channel (x, y across, z; :mod:`coupling.stage3d`). The
dimension's geometry module lays out what differs: walls, inflow buffer, the series at the face,
pier, bearings and deck, the fluid config's box (a :class:`_Geometry`). The rest is shared: the
water blocks (or a coarser stage's profile) filling the lattice above the bed clear of walls and
deck, the velocity scale, the particle pool sized for the water the series brings in, the
particles, the inflow and ISPH configs, and the deck as a rigid body (:func:`finish_stage`). All
particles sit on one lattice whose cells start at 0 on every axis, so blocks and walls fit together
(the deck's girder bottoms are put on a lattice line, :func:`on_lattice`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from sphjax import BODY, ISPHConfig, default_params, initial_state, make_particles, make_step

from .bridge import BridgeSpan
from .fluid import CoupledConfig, CoupledParams, CoupledState, check_coupled, make_coupled_step
from .interface import InflowConfig, InflowParams, InflowSeries, make_inflow_step
from .rigid import RigidConfig, make_bodies, mass_properties, rigid_params
from .scene_config import DeckConfig, ParticleStageConfig

WALL_LAYERS = 3
BUFFER_LAYERS = 4
PIER_MODES = ("support", "cap", "full")


@dataclass(frozen=True, kw_only=True)
class WaterBody:
    """Water at t = 0 filling ``x`` × ``z`` (m) above the bed, moving at ``speed`` (m/s) along +x."""

    x: tuple[float, float]
    z: tuple[float, float]
    speed: float = 0.0


@dataclass(frozen=True, kw_only=True)
class WaterProfile:
    """Water at t = 0 between the bed and ``surface`` (m) at the points ``x`` (m), moving along x at
    ``velocity`` (m/s), linear between the points: a coarser stage's water handed to a finer one."""

    x: np.ndarray
    surface: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class Stage:
    """A built particle stage: ``state`` and ``params`` of its step (coupled when it carries the
    deck; inflow-driven, with ``InflowParams``, when a series feeds it), the configs, and for a
    deck its geometry, nominal mass (kg/m in 2D, kg in 3D), centre ``deck_x`` and the fixed
    particles it can touch."""

    config: ParticleStageConfig
    state: object
    params: object
    fluid_config: ISPHConfig
    inflow: InflowConfig | None
    coupled: CoupledConfig | None = None
    span: BridgeSpan | None = None
    deck_x: float | None = None
    deck_mass: float | None = None
    structure: np.ndarray | None = None

    def make_step(self, fluid: ISPHConfig):
        """The stage's step for ``fluid`` (the fluid config, whose capacities may grow): coupled
        when it carries the deck, inflow-driven when it has a face."""
        if self.coupled is None:
            inner = make_step(fluid)
        else:
            inner = make_coupled_step(dataclasses.replace(self.coupled, fluid=fluid))
        if self.inflow is None:
            return inner
        if fluid.adaptive_dt:
            raise ValueError("fluid.adaptive_dt: an inflow face needs a fixed step (its buffer moves at mid-step)")
        return make_inflow_step(inner, self.inflow, fluid.dt)


def lattice_points(lo, hi, spacing: float) -> np.ndarray:
    """Points of the lattice whose cells start at 0 with centres inside the box [lo, hi] (m)."""
    first = np.ceil(np.asarray(lo, dtype=float) / spacing - 0.5 - 1e-9).astype(int)
    last = np.floor(np.asarray(hi, dtype=float) / spacing - 0.5 + 1e-9).astype(int)
    if np.any(last < first):
        return np.zeros((0, len(lo)))
    axes = [(np.arange(a, b + 1) + 0.5) * spacing for a, b in zip(first, last)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def _bed(stage: ParticleStageConfig, x):
    return np.interp(x, *zip(*(stage.bed or ((0.0, 0.0),))))


def on_lattice(span: BridgeSpan, spacing: float) -> BridgeSpan:
    """The span with its girder bottoms moved to the nearest lattice line (at most half a spacing),
    so that the deck's lattice and the pier's (cells from the ground) are one lattice: shear keys
    and girders then meet level at every spacing, not by the accident of 8 m being a multiple of it."""
    height = max(round(span.deck_bottom_height / spacing), 1) * spacing
    if abs(height - span.deck_bottom_height) < 1e-9:
        return span
    return dataclasses.replace(span, deck_bottom_height=height)


def _snap(value: float, spacing: float) -> float:
    return round(value / spacing) * spacing


@dataclass(frozen=True)
class _Geometry:
    """What a dimension's geometry hands the shared assembly of :func:`build_stage` (points (n, dim), m).

    ``walls`` are the fixed particles the water sees, ``body`` the deck's particles, ``contact`` the fixed
    particles the deck may touch, ``clear`` further points the water keeps a spacing from; ``buffer`` is the
    inflow buffer (no rows without a series). ``surface`` and ``speed`` hold the series at the shared sample
    times, each column standing for ``across`` m of face (1 in a slice); ``top`` is the buffer's top,
    ``low`` the lattice's lowest wall row, ``domain_lo`` / ``domain_hi`` the fluid config's box."""

    walls: np.ndarray
    body: np.ndarray
    contact: np.ndarray
    clear: np.ndarray
    buffer: np.ndarray
    surface: np.ndarray
    speed: np.ndarray
    across: float
    face_bed: float
    top: float
    low: float
    domain_lo: tuple[float, ...]
    domain_hi: tuple[float, ...]
    span: BridgeSpan | None = None
    deck_x: float | None = None
    ground: float | None = None
    transverse: tuple[float, float] | None = None


@dataclass(frozen=True)
class _Block:
    """A box of water at t = 0, ``lo`` to ``hi`` (m, already clipped to the stage), moving at ``speed``
    (m/s) along +x; ``height`` (m) is its water column for the velocity scale."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    speed: float
    height: float


def build_stage(
    stage: ParticleStageConfig,
    series: InflowSeries | None,
    *,
    duration: float,
    water: tuple[WaterBody, ...] = (),
    profile: WaterProfile | None = None,
    deck: DeckConfig | None = None,
    pier: str = "support",
    wall_top: float | None = None,
    dtype=None,
) -> Stage:
    """Build a particle stage, a 2D slice or (``stage.width`` given) a 3D channel, fed through its
    face by ``series`` for ``duration`` s; with no series the face is a wall (a closed tank when the
    stage has no outflow either; 2D only).

    ``water`` adds moving water bodies (the seed's reservoir; in 3D across the whole width) to the
    stage's ``initial_water`` (at rest); a ``profile`` (a coarser stage's water at this stage's start,
    2D only) takes the place of ``initial_water``. The particle pool is sized for the water ``series``
    brings in over ``duration`` (integrated across the width in 3D).

    ``pier`` (2D only) says what the water sees of the pier in the slice. The real pier is a few
    metres of a 30 m span, so most of the water passes beside it, where a pier in a 2D slice would be
    a dam across the whole flow: with ``"support"`` (the default) cap, bearings and shear keys hold
    the deck by contact but the water passes through them; ``"cap"`` makes them walls to the water
    too; ``"full"`` adds the column down to the bed. In 3D the piers are walls down to the bed and
    ``wall_top`` (m) sets the side walls' top (:mod:`coupling.stage3d`).
    """
    if pier not in PIER_MODES:
        raise ValueError(f"pier: must be one of {', '.join(PIER_MODES)}, got {pier!r}")
    from . import stage2d, stage3d  # the geometries, built on this module's helpers

    times = np.linspace(0.0, duration, 512)
    if stage.dim == 2:
        if wall_top is not None:
            raise ValueError(f"wall_top: only in 3D (the channel's side walls), got {wall_top}")
        geometry = stage2d.slice_geometry(stage, series, times, deck, pier)
    else:
        if series is None:
            raise ValueError("series: a 3D stage is fed through its face; got no series")
        if profile is not None:
            raise ValueError("profile: only in 2D; a 3D stage starts from its blocks of water")
        if pier != "support":
            raise ValueError(f"pier: only in 2D (in 3D the piers are walls down to the bed), got {pier!r}")
        geometry = stage3d.channel_geometry(stage, series, times, deck, wall_top)
    blocks = _blocks(stage, water, initial=profile is None)
    fluid, fluid_velocity = _fill(stage, geometry, blocks, profile)
    scale = _velocity_scale(stage, geometry, blocks)
    pool = 0 if series is None else _pool_size(stage, geometry, times)
    return _assemble(stage, geometry, series, fluid, fluid_velocity, pool, scale, deck=deck, dtype=dtype)


def _bed_rows(stage: ParticleStageConfig, x_lo: float, x_hi: float) -> tuple[float, float]:
    """Over the lattice columns from ``x_lo`` (less the walls) to ``x_hi``: z (m) of the lattice row
    three wall layers under the bed's lowest point, and the bed's highest point."""
    dx = stage.spacing
    bed_z = _bed(stage, lattice_points([x_lo - WALL_LAYERS * dx], [x_hi], dx)[:, 0])
    return math.floor((bed_z.min() - WALL_LAYERS * dx) / dx) * dx, float(bed_z.max())


def _deck_place(stage: ParticleStageConfig, deck: DeckConfig) -> tuple[BridgeSpan, float, float]:
    """The deck's span on the stage's lattice (:func:`on_lattice`), its centre's x and the ground
    height under it, both snapped to the lattice (m)."""
    dx = stage.spacing
    geometry = deck.geometry if isinstance(deck.geometry, BridgeSpan) else BridgeSpan.from_dict(deck.geometry_values())
    span = on_lattice(geometry, dx)
    deck_x = _snap(deck.x, dx)
    return span, deck_x, _snap(float(_bed(stage, deck_x)), dx)


def _blocks(stage: ParticleStageConfig, water, *, initial: bool) -> list[_Block]:
    """The moving ``water`` bodies and (with ``initial``) the stage's ``initial_water`` at rest, as boxes
    clipped to face–outflow along x (and the channel's width in 3D)."""
    face, end = stage.face, stage.end
    boxes = [(b.x, None, b.z, b.speed) for b in water]
    if stage.initial_water is not None and initial:
        boxes.append((stage.initial_water.x, stage.initial_water.y, stage.initial_water.z, 0.0))
    blocks = []
    for (x0, x1), y, (z0, z1), speed in boxes:
        if stage.dim == 2:
            lo, hi = (max(x0, face), z0), (min(x1, end), z1)
        else:
            y_lo, y_hi = y or (0.0, stage.width)
            lo, hi = (max(x0, face), max(y_lo, 0.0), z0), (min(x1, end), min(y_hi, stage.width), z1)
        blocks.append(_Block(lo=lo, hi=hi, speed=speed, height=z1 - z0))
    return blocks


def _fill(stage: ParticleStageConfig, geometry: _Geometry, blocks, profile: WaterProfile | None):
    """Fluid positions and velocities: the lattice points of each block, then of ``profile``'s water,
    above the bed and (almost) a spacing clear of walls, deck, ``geometry.clear`` and the water before."""
    dx, dim = stage.spacing, stage.dim
    fluid, velocities = [np.zeros((0, dim))], [np.zeros((0, dim))]
    taken = np.concatenate([geometry.walls, geometry.body, geometry.clear])

    def add(points, velocity):
        nonlocal taken
        velocity = np.broadcast_to(velocity, points.shape)
        keep = points[:, -1] > _bed(stage, points[:, 0])
        if keep.any() and len(taken):
            distance, _ = cKDTree(taken).query(points[keep], distance_upper_bound=dx)
            keep[np.flatnonzero(keep)[distance <= 0.99 * dx]] = False
        fluid.append(points[keep])
        velocities.append(velocity[keep])
        taken = np.concatenate([taken, points[keep]])

    for block in blocks:
        add(lattice_points(block.lo, block.hi, dx), np.array([block.speed] + [0.0] * (dim - 1)))
    if profile is not None:
        points = lattice_points([stage.face, geometry.low], [stage.end, float(np.max(profile.surface))], dx)
        points = points[points[:, 1] < np.interp(points[:, 0], profile.x, profile.surface)]
        speed_at = np.interp(points[:, 0], profile.x, profile.velocity)
        add(points, np.stack([speed_at, np.zeros_like(speed_at)], axis=1))
    return np.concatenate(fluid), np.concatenate(velocities)


def _velocity_scale(stage: ParticleStageConfig, geometry: _Geometry, blocks) -> float:
    """The stage's ``velocity_scale``, else the fastest inflow or block speed plus 2 √(g h) of the
    highest water column (inflow above the face's bed or block; at least a spacing) (m/s)."""
    head = max(
        float(geometry.surface.max()) - geometry.face_bed, max((b.height for b in blocks), default=0.0), stage.spacing
    )
    fastest = max(float(np.abs(geometry.speed).max()), max((abs(b.speed) for b in blocks), default=0.0))
    return stage.velocity_scale or fastest + 2.0 * math.sqrt(9.81 * head)


def _pool_size(stage: ParticleStageConfig, geometry: _Geometry, times: np.ndarray) -> int:
    """Free slots for the water the series brings in at ``times``: 1.2 times the volume entering above
    the face's bed (integrated across the width in 3D) in particles, plus a buffer's worth and 64."""
    depth = np.maximum(geometry.surface - geometry.face_bed, 0.0)
    entering = float(np.sum(depth * np.maximum(geometry.speed, 0.0)) * geometry.across * (times[1] - times[0]))
    return int(1.2 * entering / stage.spacing**stage.dim) + len(geometry.buffer) + 64


def _assemble(stage, geometry: _Geometry, series, fluid, fluid_velocity, pool, scale, *, deck, dtype) -> Stage:
    """Particles, inflow and fluid configs and parameters of the built geometry, then :func:`finish_stage`."""
    dx, dim = stage.spacing, stage.dim
    walls, body, buffer = geometry.walls, geometry.body, geometry.buffer
    particles = make_particles(
        fluid,
        walls,
        body_position=body if len(body) else None,
        inflow_position=buffer,
        capacity=len(fluid) + len(walls) + len(body) + len(buffer) + pool,
        fluid_velocity=fluid_velocity,
        dtype=dtype,
    )
    inflow = None if series is None else InflowConfig(
        spacing=dx,
        face=stage.face,
        outflow=stage.end,
        bed=geometry.face_bed,
        top=geometry.top,
        first_slot=len(fluid) + len(walls) + len(body),
        count=len(buffer),
        layers=BUFFER_LAYERS,
        transverse=geometry.transverse,
    )
    fluid_config = ISPHConfig(
        dim=dim,
        spacing=dx,
        domain_lo=geometry.domain_lo,
        domain_hi=geometry.domain_hi,
        dt=stage.cfl * stage.smoothing_ratio * dx / scale,
        velocity_scale=scale,
        **stage.isph_options(),
    )
    fluid_params = default_params(dim, **stage.params_options())
    return finish_stage(
        stage,
        particles,
        fluid_config,
        fluid_params,
        series,
        inflow,
        deck=deck,
        span=geometry.span,
        body=body,
        ground=geometry.ground,
        deck_x=geometry.deck_x,
        structure=geometry.contact,
    )


def finish_stage(
    stage: ParticleStageConfig,
    particles,
    fluid_config: ISPHConfig,
    fluid_params,
    series: InflowSeries | None,
    inflow: InflowConfig | None,
    *,
    deck: DeckConfig | None = None,
    span: BridgeSpan | None = None,
    body: np.ndarray | None = None,
    ground: float | None = None,
    deck_x: float | None = None,
    structure: np.ndarray | None = None,
) -> Stage:
    """The :class:`Stage` of built particles (2D or 3D): plain, or with the deck as one rigid body
    whose lattice particles ``body`` get the density that gives the span's nominal mass, touching
    by Hertz contact the ground plane at height ``ground`` and the fixed particles of
    ``structure`` that lie within the deck's depth and two spacings of its girder bottoms."""

    def params_of(inner):
        return inner if series is None else InflowParams(inner=inner, series=series)

    if deck is None:
        return Stage(
            config=stage,
            state=initial_state(particles),
            params=params_of(fluid_params),
            fluid_config=fluid_config,
            inflow=inflow,
        )
    dim, dx = fluid_config.dim, fluid_config.spacing
    reach = structure[np.abs(structure[:, -1] - (ground + span.deck_bottom_height)) < span.deck_depth + 2 * dx]
    rigid = RigidConfig(
        dimension=dim,
        body_count=1,
        particle_spacing=dx,
        plane_count=1,
        wall_particle_count=len(reach),
        **deck.rigid_config_options(),
    )
    slots = tuple(int(i) for i in np.flatnonzero(np.asarray(particles.kind) == BODY))
    coupled = CoupledConfig(fluid=fluid_config, rigid=rigid, body_slots=slots)
    bodies = make_bodies(body, np.zeros(len(body), dtype=int), rigid)
    options = deck.rigid_params_options()
    nominal = span.section_area * (span.span_length if dim == 3 else 1.0)
    options["density"] = deck.density * nominal / (len(body) * dx**dim)
    state = CoupledState(fluid=initial_state(particles), bodies=bodies)
    check_coupled(state, coupled)
    up = np.eye(dim)[-1]
    rigid_values = rigid_params(
        rigid, plane_point=[ground * up], plane_normal=[up], wall_particle_position=reach, **options
    )
    return Stage(
        config=stage,
        state=state,
        params=params_of(CoupledParams(fluid=fluid_params, rigid=rigid_values)),
        fluid_config=fluid_config,
        inflow=inflow,
        coupled=coupled,
        span=span,
        deck_x=deck_x,
        deck_mass=float(mass_properties(bodies, rigid_values, rigid).mass[0]),
        structure=structure,
    )
