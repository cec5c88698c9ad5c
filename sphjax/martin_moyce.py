"""Martin & Moyce (1952) dam-break data and the surge-front metrics every dam-break run reports.

NumPy only (no JAX), so that a peer code's separate environment can load this file by path.

Conventions (those of the peer benchmark in docs/benchmarks.md):

* column of width ``a`` and height ``2a`` at the left of the tank, floor at ``y = 0``;
* dimensionless time ``T = t * sqrt(2 g / a)`` and front position ``Z = x / a`` with ``x`` measured
  from the column's left edge;
* the front is the 99.5th percentile of ``x`` of the fluid particles within ``2 dx`` of the floor,
  plus ``dx / 2`` (a particle stands for a cell of width ``dx``; its centre is half a cell behind
  the fluid's edge).

API
---
``load_martin_moyce(path=None) -> (T, Z)``
``surge_front(x, y, is_fluid, dx, x_left=0.0, a=1.0) -> Z``
``front_rms(T_sim, Z_sim, shift=0.0, t_range=(0.4, 3.0)) -> relative RMS``
``front_rms_pair(T_sim, Z_sim, shift=GATE_SHIFT, ...) -> (unshifted, shifted)``
``front_figures(T_sim, Z_sim) -> ({"unshifted", "shifted"}: RMS or None, {key: why None})``
``dimensionless_time(t, a=1.0, g=9.81) -> T``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "GATE_SHIFT",
    "T_RANGE",
    "default_csv_path",
    "dimensionless_time",
    "front_figures",
    "front_rms",
    "front_rms_pair",
    "load_martin_moyce",
    "surge_front",
]

#: The usual shift of simulated T for the gate release (Martin & Moyce's gate took time to open).
GATE_SHIFT = 0.175
#: Experimental points compared: those with 0.4 <= T <= 3 (before the front reaches the far wall).
T_RANGE = (0.4, 3.0)


def default_csv_path() -> Path:
    """Where the data lie: ``sphjax/data/martin_moyce_1952_n2.csv``, shipped with the package."""
    return Path(__file__).resolve().parent / "data" / "martin_moyce_1952_n2.csv"


def load_martin_moyce(path: str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Load Martin & Moyce's n^2 = 2 surge-front data as ``(T, Z)`` float64 arrays, sorted by T.

    ``path`` defaults to :func:`default_csv_path`. Lines starting with ``#`` are comments; the first
    other line must be the header ``T,Z``.
    """
    p = Path(path) if path is not None else default_csv_path()
    if not p.is_file():
        raise FileNotFoundError(
            f"Martin & Moyce data not found at {p}; expected the CSV "
            "sphjax/data/martin_moyce_1952_n2.csv of the package (or pass its path explicitly)"
        )
    rows = [ln.strip() for ln in p.read_text().splitlines()]
    rows = [ln for ln in rows if ln and not ln.startswith("#")]
    if not rows or [c.strip() for c in rows[0].split(",")] != ["T", "Z"]:
        raise ValueError(f"{p}: expected a header line 'T,Z' before the data")
    try:
        data = np.array([[float(c) for c in ln.split(",")] for ln in rows[1:]], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{p}: non-numeric data line ({exc})") from None
    if data.ndim != 2 or data.shape[1] != 2 or len(data) < 2:
        raise ValueError(f"{p}: expected at least two rows of two columns T,Z")
    order = np.argsort(data[:, 0], kind="stable")
    return data[order, 0].copy(), data[order, 1].copy()


def dimensionless_time(t, a: float = 1.0, g: float = 9.81):
    """``T = t * sqrt(2 g / a)``."""
    return np.asarray(t, dtype=np.float64) * np.sqrt(2.0 * g / a)


def surge_front(x, y, is_fluid, dx: float, x_left: float = 0.0, a: float = 1.0) -> float:
    """Surge-front position ``Z`` of one particle snapshot (the peer definition).

    ``Z = (P99.5{x_i : fluid, y_i <= 2 dx} + dx/2 - x_left) / a`` with the floor at ``y = 0``
    (shift ``y`` first if the floor lies elsewhere) and ``x_left`` the column's left edge.
    The percentile is NumPy's default (linear interpolation between order statistics).
    Raises ``ValueError`` when no fluid particle lies within ``2 dx`` of the floor.
    """
    if not dx > 0:
        raise ValueError(f"dx must be > 0, got {dx}")
    if not a > 0:
        raise ValueError(f"a must be > 0, got {a}")
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    fluid = np.asarray(is_fluid, dtype=bool).ravel()
    if not (x.shape == y.shape == fluid.shape):
        raise ValueError(f"x, y and is_fluid differ in length: {x.shape}, {y.shape}, {fluid.shape}")
    near_floor = fluid & (y <= 2.0 * dx)
    if not near_floor.any():
        raise ValueError("no fluid particle within 2*dx of the floor (y = 0): no front to measure")
    x_front = np.percentile(x[near_floor], 99.5) + 0.5 * dx
    return float((x_front - x_left) / a)


def front_rms(T_sim, Z_sim, shift: float = 0.0, t_range=T_RANGE, data=None) -> float:
    """Relative RMS distance of a simulated front history from Martin & Moyce.

    ``sqrt(mean_k ((Zs(T_k - shift) - Z_k) / Z_k)^2)`` over the experimental points ``(T_k, Z_k)``
    with ``t_range[0] <= T_k <= t_range[1]``; ``Zs`` is the simulated history linearly interpolated.

    ``shift`` shifts *simulated* time by ``+shift`` (simulated time ``T_sim`` is plotted at
    ``T_sim + shift``), which accounts for the experiment's gate taking time to open: the simulated
    front at ``T_k - shift`` is compared with the measured one at ``T_k``. A positive shift therefore
    lowers the figure of a simulation whose front runs ahead of the experiment.

    Why this definition: the peer table (docs/benchmarks.md) quotes 0.118-0.129
    unshifted and 0.035-0.043 with T + 0.175 for codes running about 12 % ahead. The relative
    RMS with the shift applied this way is the reading that lands on those figures: a front
    uniformly 12 % ahead (capped at the far wall, Z = 4) scores 0.118 / 0.040, and the jax-sph run of
    experiments/peers/jaxsph (a/40) scores 0.125 / 0.042 against the table's 0.118 / 0.035 for the
    same code. The alternatives miss by far more: an absolute RMS in Z units gives 0.29 / 0.09
    (Z ~ 1-3.7 on the compared points), and shifting the other way (Zs(T + shift)) 0.21.
    tests/sphjax/test_martin_moyce.py pins the behaviour.

    ``data`` = ``(T, Z)`` overrides the CSV (default: :func:`load_martin_moyce`). Raises
    ``ValueError`` if the simulation does not cover every time the comparison needs (no
    extrapolation) or if ``T_sim`` is not increasing.
    """
    T_sim = np.asarray(T_sim, dtype=np.float64).ravel()
    Z_sim = np.asarray(Z_sim, dtype=np.float64).ravel()
    if T_sim.shape != Z_sim.shape or T_sim.size < 2:
        raise ValueError("T_sim and Z_sim must be equally long, with at least two samples")
    if not np.all(np.diff(T_sim) > 0):
        raise ValueError("T_sim must be strictly increasing")
    if not (np.all(np.isfinite(T_sim)) and np.all(np.isfinite(Z_sim))):
        raise ValueError("T_sim and Z_sim must be finite")
    T_exp, Z_exp = load_martin_moyce() if data is None else (np.asarray(d, np.float64) for d in data)
    lo, hi = t_range
    sel = (T_exp >= lo) & (T_exp <= hi)
    if not sel.any():
        raise ValueError(f"no experimental point with {lo} <= T <= {hi}")
    T_need = T_exp[sel] - shift
    eps = 1e-9 * max(1.0, float(np.abs(T_sim).max()))
    if T_need.min() < T_sim[0] - eps or T_need.max() > T_sim[-1] + eps:
        raise ValueError(
            f"simulated front covers T in [{T_sim[0]:.4g}, {T_sim[-1]:.4g}] but the comparison "
            f"with shift {shift} needs [{T_need.min():.4g}, {T_need.max():.4g}]"
        )
    Zs = np.interp(T_need, T_sim, Z_sim)
    rel = (Zs - Z_exp[sel]) / Z_exp[sel]
    return float(np.sqrt(np.mean(rel**2)))


def front_rms_pair(T_sim, Z_sim, shift: float = GATE_SHIFT, t_range=T_RANGE, data=None):
    """``(front_rms(..., shift=0), front_rms(..., shift=shift))``: the two figures reported."""
    return (
        front_rms(T_sim, Z_sim, 0.0, t_range, data),
        front_rms(T_sim, Z_sim, shift, t_range, data),
    )


def front_figures(T_sim, Z_sim) -> tuple[dict, dict]:
    """:func:`front_rms` without and with :data:`GATE_SHIFT`, as ``{"unshifted": ..., "shifted": ...}``; a figure
    the history is too short for is None, and the second dict gives its reason (``front_rms``'s message)."""
    values, problems = {}, {}
    for key, shift in (("unshifted", 0.0), ("shifted", GATE_SHIFT)):
        try:
            values[key] = front_rms(T_sim, Z_sim, shift=shift)
        except ValueError as error:
            values[key], problems[key] = None, str(error)
    return values, problems
