"""Building a 3D particle stage of the chain: the whole span between its piers, in a closed channel.

Frame: x along the flow (landward +x) from the inflow face at ``stage.face`` (the buffer sits
upstream of it) to the outflow at ``stage.end``; y along the span, across the channel from
y = 0 to y = ``stage.width``; z up from the stage's datum. The bed is the stage's profile
(``stage.bed_height``, uniform in y) made of three lattice layers of wall particles; side walls of
three layers close the channel at y = 0 and y = width, from under the bed up to ``wall_top``. The
inflow buffer spans the whole width (``InflowConfig(transverse=(0, width))``), so a series with
transverse points drives each y by interpolation and a one-point series drives all of it alike.

With a deck (``coupling.bridge.deck_3d``) its span runs along y centred at ``deck.y`` (mid-width by
default) between two piers (``coupling.bridge.piers_3d``, centred under the span's ends). In 3D
the piers are what they are, walls to the water down to the bed: the water passes between them,
under and over the deck. The deck rests on bearing pads (:func:`bearing_pads`) over the
deck-side half of each cap, and touches caps, shear keys (the pier particles near the deck), pads
and the ground (a plane at the bed height under the deck) by Hertz contact; the pads hold the deck
by contact only, the water does not see them. All particles but the deck's and the pads sit on
one lattice whose cells start at x = y = z = 0 (the deck's z cells start at its girder bottoms,
``coupling.bridge``), as in the 2D slice (:mod:`coupling.stage2d`). This module lays out the
channel's geometry (:func:`channel_geometry`); the water, pool, velocity scale and configs are the
shared builder's, :func:`coupling.stage.build_stage`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import cKDTree

from .bridge import BridgeSpan, deck_3d, piers_3d
from .interface import InflowSeries
from .scene_config import DeckConfig, ParticleStageConfig
from .stage import (
    BUFFER_LAYERS,
    WALL_LAYERS,
    Stage,
    WaterBody,
    _bed,
    _bed_rows,
    _deck_place,
    _Geometry,
    _snap,
    build_stage,
    lattice_points,
)

SIDE_WALL_RISE = 1.3
"""Side walls reach ``SIDE_WALL_RISE`` times the highest inflow surface above the face's bed (at
least 4 spacings above it and above the deck), where the 2D slice's splash stays (19 m for the
seed's 15 m at 1 m spacing)."""


def bearing_pads(span: BridgeSpan, spacing: float) -> np.ndarray:
    """Bearing pads (x, y, z) [m] of the span in the frame of ``deck_3d``: under each bottom-layer
    particle of the deck (the girder bottoms) that lies over a pier's deck-side half (y within
    ``pier_thickness / 2`` of a span end), four pad particles a quarter spacing to either side in
    x and in y, low enough (by √(7/8) spacings) that it rests in the dimple between them touching
    all four. The 3D form of ``coupling.stage2d._bearings``, whose two pads per particle make a
    groove in the slice: resting on one pad straight below is unstable, and a groove along x alone
    would leave the deck free to slide along the span."""
    dx = spacing
    deck = deck_3d(span, dx)
    bottom = deck[deck[:, 2] < deck[:, 2].min() + 0.5 * dx]
    half = 0.5 * span.pier_thickness
    y = bottom[:, 1]
    bottom = bottom[(y <= half + 1e-9) | (y >= span.span_length - half - 1e-9)]
    drop = math.sqrt(1.0 - 2.0 / 16.0) * dx
    corners = [np.array([sx * 0.25 * dx, sy * 0.25 * dx, -drop]) for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]
    return np.concatenate([bottom + corner for corner in corners])


def _away_from(points: np.ndarray, taken: np.ndarray, spacing: float) -> np.ndarray:
    """The points at least (almost) one spacing from every taken point."""
    if not len(points) or not len(taken):
        return points
    distance, _ = cKDTree(taken).query(points)
    return points[distance > 0.99 * spacing]


def _surface_and_speed(series: InflowSeries, times: np.ndarray, ys: np.ndarray):
    """Surface and normal velocity of ``series`` at ``times`` and the face's y values, (t, y)."""
    surface, speed = (np.asarray(v) for v in jax.vmap(series.at)(jnp.asarray(times)))
    transverse = np.asarray(series.transverse)
    if transverse.shape[0] == 1:
        return np.repeat(surface, len(ys), axis=1), np.repeat(speed, len(ys), axis=1)
    interpolate = np.vectorize(np.interp, signature="(y),(m),(m)->(y)")
    return interpolate(ys, transverse, surface), interpolate(ys, transverse, speed)


def build_stage_3d(
    stage: ParticleStageConfig,
    series: InflowSeries,
    *,
    duration: float,
    water: tuple[WaterBody, ...] = (),
    deck: DeckConfig | None = None,
    wall_top: float | None = None,
    dtype=None,
) -> Stage:
    """Build a 3D particle stage (a ``ParticleStageConfig`` with a ``width``) fed through its face by
    ``series`` for ``duration`` s; the frame is in the module doc. :func:`coupling.stage.build_stage`
    for 3D stages only.

    ``water`` adds moving water bodies (x × z, across the whole width) to the stage's
    ``initial_water`` (at rest; its ``y`` range when given). The particle pool is sized, as in 2D,
    for the water ``series`` brings in over ``duration`` (integrated across the width). ``wall_top``
    (m) is the side walls' top, by default :data:`SIDE_WALL_RISE` times the highest surface above
    the face's bed. With ``deck`` the span's piers (``deck.geometry``) must fit inside the
    channel. Returns a :class:`coupling.stage.Stage` whose ``deck_mass`` is the span's mass (kg)
    and ``deck_x`` its centre's x; ``structure`` holds the piers (walls to the water) and the
    bearing pads (contact only).
    """
    if stage.dim != 3:
        raise ValueError("particles.width: build_stage_3d makes 3D stages; got a 2D stage (no width)")
    return build_stage(stage, series, duration=duration, water=water, deck=deck, wall_top=wall_top, dtype=dtype)


def channel_geometry(stage: ParticleStageConfig, series: InflowSeries, times, deck: DeckConfig | None, wall_top):
    """The 3D channel of :func:`coupling.stage.build_stage`: bed, side walls, the buffer across the
    width and (with ``deck``) piers, bearing pads and deck; ``series`` sampled at ``times``."""
    dx = stage.spacing
    width = float(stage.width)
    face, end = stage.face, stage.end
    pad = WALL_LAYERS * dx
    x_lo = face - BUFFER_LAYERS * dx
    x_hi = end + 4 * dx
    low, _ = _bed_rows(stage, x_lo, x_hi)
    ys = lattice_points([0.0], [width], dx)[:, 0]

    surface, speed = _surface_and_speed(series, times, ys)
    face_bed = float(_bed(stage, face))
    top = math.ceil((max(float(surface.max()), face_bed + dx) + dx) / dx - 1e-6) * dx  # float32 round-off of the surface

    span = deck_x = ground = None
    structure = pads = np.zeros((0, 3))
    body = np.zeros((0, 3))
    top_of_deck = -math.inf
    if deck is not None:
        span, deck_x, ground = _deck_place(stage, deck)
        deck_y = 0.5 * width if deck.y is None else deck.y
        y0 = _snap(deck_y - 0.5 * span.span_length, dx)
        half = 0.5 * span.pier_thickness
        if y0 - half < -1e-9 or y0 + span.span_length + half > width + 1e-9:
            raise ValueError(
                f"deck.y: the piers span y = [{y0 - half:g}, {y0 + span.span_length + half:g}] m, which must lie "
                f"inside the channel [0, width = {width:g}] m (span_length {span.span_length:g} m, pier_thickness "
                f"{span.pier_thickness:g} m)"
            )
        shift = np.array([deck_x, y0, ground])
        structure = piers_3d(span, dx, WALL_LAYERS) + shift
        pads = bearing_pads(span, dx) + shift
        body = deck_3d(span, dx) + shift
        top_of_deck = ground + span.deck_bottom_height + span.deck_depth + span.curb_height
    if wall_top is None:
        rise = max(SIDE_WALL_RISE * (top - face_bed), top - face_bed + 4 * dx)
        wall_top = max(face_bed + rise, top_of_deck + 4 * dx)
    wall_top = math.ceil(wall_top / dx - 1e-9) * dx

    box = lattice_points([x_lo - pad, -pad, low], [x_hi, width + pad, wall_top], dx)
    depth_below = _bed(stage, box[:, 0]) - box[:, 2]
    outside = (box[:, 1] < 0.0) | (box[:, 1] > width)
    walls = box[(depth_below <= pad + 1e-9) & ((depth_below > 0) | outside)]
    walls = _away_from(walls, structure, dx) if len(structure) else walls

    buffer = lattice_points([x_lo, 0.0, face_bed], [face, width, top], dx)
    buffer = buffer[buffer[:, 2] > _bed(stage, buffer[:, 0])]
    margin = 4 * dx
    side = (WALL_LAYERS + 1) * dx + margin
    return _Geometry(
        walls=np.concatenate([walls, structure]),
        body=body,
        contact=np.concatenate([structure, pads]),
        clear=pads,
        buffer=buffer,
        surface=surface,
        speed=speed,
        across=dx,
        face_bed=face_bed,
        top=top,
        low=low,
        domain_lo=(x_lo - side, -side, low - dx - margin),
        domain_hi=(x_hi + dx + margin, width + side, max(stage.height, 3 * top, wall_top + margin)),
        span=span,
        deck_x=deck_x,
        ground=ground,
        transverse=(0.0, width),
    )
