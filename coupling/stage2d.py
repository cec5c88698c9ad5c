"""The 2D vertical slice of a particle stage: bed, closing walls, inflow buffer, pier, bearings, deck.

Frame: x along the flow, landward +x, from the inflow face at ``stage.face`` (the buffer sits
upstream of it; without an inflow a wall) to the outflow at ``stage.end`` (without one, a wall at
``stage.length``); z up from the stage's datum. The bed is the stage's profile
(``stage.bed_height``) made of three lattice layers of wall particles. With a deck, the pier stands
on the bed under ``deck.x`` and the deck rests on bearing pads under its girders; it touches pier,
pads, shear keys and the ground (a plane at the bed height under the deck) by Hertz contact. What
the water sees of the pier is chosen by ``pier`` (see :func:`coupling.stage.build_stage`). All
particles sit on one lattice whose cells start at x = z = 0, so blocks and walls fit together (the
deck's girder bottoms are put on a lattice line, :func:`coupling.stage.on_lattice`). The water
itself, the particle pool, the velocity scale and the configs are shared with 3D
(:mod:`coupling.stage`).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .bridge import BridgeSpan, deck_section, pier_section
from .interface import InflowSeries
from .scene_config import DeckConfig, ParticleStageConfig
from .stage import BUFFER_LAYERS, WALL_LAYERS, _bed, _bed_rows, _deck_place, _Geometry, lattice_points


def _bearings(span: BridgeSpan, spacing: float) -> np.ndarray:
    """Bearing pads: under each of the deck's lowest particles (the girder bottoms) two pad
    particles a quarter spacing to either side, low enough that it rests in the groove between
    them touching both. (A particle resting on one particle straight below it is in unstable
    equilibrium: the least sideways push would slide the deck off its bearings.)"""
    deck = deck_section(span, spacing)
    bottom = deck[deck[:, 1] < deck[:, 1].min() + 0.5 * spacing]
    drop = math.sqrt(1.0 - 1.0 / 16.0) * spacing
    pads = [bottom + np.array([side * 0.25 * spacing, -drop]) for side in (-1.0, 1.0)]
    return np.concatenate(pads)


def slice_geometry(
    stage: ParticleStageConfig, series: InflowSeries | None, times, deck: DeckConfig | None, pier: str
) -> _Geometry:
    """The 2D slice of :func:`coupling.stage.build_stage`: bed, closing walls, inflow buffer (with a
    ``series``, sampled at ``times``) and, with ``deck``, pier (as ``pier`` says), bearings and deck."""
    dx = stage.spacing
    face, end = stage.face, stage.end
    x_lo = face - (BUFFER_LAYERS * dx if series is not None else 0.0)
    x_hi = end + (4 * dx if stage.outflow is not None else 0.0)
    low, high = _bed_rows(stage, x_lo, x_hi)
    column = lattice_points([x_lo - WALL_LAYERS * dx, low], [x_hi, high], dx)
    depth_below = _bed(stage, column[:, 0]) - column[:, 1]
    bed = column[(depth_below > 0) & (depth_below <= WALL_LAYERS * dx + 1e-9)]

    face_bed = float(_bed(stage, face))
    if series is None:
        surface, speed = np.full(1, face_bed), np.zeros(1)
        buffer = np.zeros((0, 2))
        bed = np.concatenate([bed, lattice_points([x_lo - WALL_LAYERS * dx, low], [x_lo, stage.height], dx)])
    else:
        surface, speed = (np.asarray(v)[:, 0] for v in jax.vmap(series.at)(jnp.asarray(times)))
    top = math.ceil((max(float(surface.max()), face_bed + dx) + dx) / dx) * dx
    if series is not None:
        buffer = lattice_points([x_lo, face_bed], [face, top], dx)
        buffer = buffer[buffer[:, 1] > _bed(stage, buffer[:, 0])]
    if stage.outflow is None:
        bed = np.concatenate([bed, lattice_points([x_hi, low], [x_hi + WALL_LAYERS * dx, stage.height], dx)])

    structure = np.zeros((0, 2))
    body = np.zeros((0, 2))
    span = ground = deck_x = None
    if deck is not None:
        span, deck_x, ground = _deck_place(stage, deck)
        shift = np.array([deck_x, ground])
        pier_particles = pier_section(span, dx, WALL_LAYERS)
        if pier != "full":
            cap_top = math.floor(span.pier_top_height / dx + 1e-9) * dx
            cap = lattice_points(
                [-0.5 * span.pier_cap_width, cap_top - span.pier_cap_depth], [0.5 * span.pier_cap_width, cap_top], dx
            )
            pier_particles = np.concatenate([cap, pier_particles[pier_particles[:, 1] > cap_top]])
        structure = np.concatenate([pier_particles, _bearings(span, dx)]) + shift
        body = deck_section(span, dx) + shift
    margin = 4 * dx
    return _Geometry(
        walls=np.concatenate([bed, structure]) if pier != "support" else bed,
        body=body,
        contact=structure,
        clear=np.zeros((0, 2)),
        buffer=buffer,
        surface=surface,
        speed=speed,
        across=1.0,
        face_bed=face_bed,
        top=top,
        low=low,
        domain_lo=(x_lo - (WALL_LAYERS + 1) * dx - margin, low - dx - margin),
        domain_hi=(x_hi + (WALL_LAYERS + 1) * dx + margin, max(stage.height + dx, 3 * top)),
        span=span,
        deck_x=deck_x,
        ground=ground,
    )
