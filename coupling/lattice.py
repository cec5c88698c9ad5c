"""Bodies built on a square (2D) or cubic (3D) particle lattice: particle centres and surface marking."""

import numpy as np
from jaxtyping import Float


def box_particles(lower_corner, counts, spacing: float) -> Float[np.ndarray, "particles d"]:
    """Centres of a box of counts[0] × … × counts[d−1] lattice cells of size dx whose lower corner is given [m].

    The particles sit at lower_corner + (index + ½) dx, so the box they fill spans counts · dx exactly.
    """
    lower_corner = np.asarray(lower_corner, dtype=float)
    axes = [np.arange(count) for count in counts]
    index = np.stack([grid.ravel() for grid in np.meshgrid(*axes, indexing="ij")], axis=-1)
    return lower_corner[None, :] + (index + 0.5) * spacing


def lattice_surface(
    positions, body_index, spacing: float
) -> tuple[Float[np.ndarray, "particles d"], Float[np.ndarray, " particles"]]:
    """Mark the surface particles of bodies built on a square/cubic lattice of spacing dx.

    A particle is on the surface when one of its 2d lattice neighbours (±dx along an axis) is not a particle
    of the same body.  Each missing neighbour in direction e contributes a face patch dx^(d−1) e; the sum of a
    particle's patches gives its area vector, whose length is ΔS [m^(d−1)] and direction the outward normal n.
    The patches of a closed lattice body sum to zero, so a uniform pressure gives no net force.

    Args:
        positions: particle positions [m], shape (particles, d), on a lattice of spacing dx.
        body_index: body of each particle, shape (particles,).
        spacing: lattice spacing dx [m].

    Returns:
        (normal, area): unit outward normals (zero for interior particles) and areas ΔS (zero inside).
    """
    positions = np.asarray(positions, dtype=float)
    body_index = np.asarray(body_index, dtype=np.int64)
    n, d = positions.shape
    keys = np.rint((positions - positions.min(axis=0)) / spacing).astype(np.int64) + 1
    span = keys.max(axis=0) + 2
    strides = np.cumprod(np.concatenate([[1], span[:-1]]))
    cells = body_index * int(np.prod(span)) + keys @ strides
    present = np.sort(cells)
    area_vector = np.zeros((n, d))
    for axis in range(d):
        for sign in (-1, 1):
            neighbour = cells + sign * strides[axis]
            where = np.searchsorted(present, neighbour).clip(0, n - 1)
            missing = present[where] != neighbour
            area_vector[missing, axis] += sign * spacing ** (d - 1)
    area = np.linalg.norm(area_vector, axis=-1)
    normal = area_vector / np.where(area > 0.0, area, 1.0)[:, None]
    return normal, area
