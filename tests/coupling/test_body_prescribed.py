"""The coupled force sum on a prescribed motion: a square moved through still water on SPHERIC test 6's velocity law.

Extends the towed-block check of `tests/sphjax/test_sph_boundary_force.py` (boundary particles of a plain fluid
step, impulsive start, C_d ≈ 3 near the surface) to the coupled step itself (`coupling.make_coupled_step`, body
particles placed from the rigid state), with the benchmark's smooth start, Re = 100 and its geometry scaled to
D = 0.2 m at D/dx = 8 (`coupling.prescribed_motion`, `coupling.scenes.moving_square`), to t* = t U / D = 4.

Reference: SPHERIC test 6 gives C_d ≈ 1.5–2 after start-up at Re = 100 (total drag, closed box). Measured here
(pressure drag only, free surface under gravity): mean 2.13 over 1.5 ≤ t* ≤ 4 (2.17 to t* = 5; 2.2 at D/dx = 10;
2.23 with the surface 5.5 D above the square instead of 2 D, so it is not the free surface). The reference band is
therefore **not met** (≈ 10 % above its upper end); the test holds the mean to what the method gives, 2.13, with
a margin that covers its own spread over run length, depth and resolution (2.13–2.28): [2.0, 2.3], so a drag 6 %
lower or 8 % higher than measured fails (a wrong sign, area or volume factor, a factor of 2 or more, by far).
"""

import numpy as np
import pytest

from coupling.prescribed_motion import SPEED, STARTED, run_moving_square

pytestmark = pytest.mark.validate


@pytest.fixture(scope="module")
def square():
    return run_moving_square(duration=4.0, spacing=0.025, reynolds=100.0)


def test_the_prescribed_motion_is_followed_and_the_run_is_clean(square):
    metrics, series = square
    assert metrics["failure"] is None
    assert metrics["pressure_solves_missed"] == 0
    assert metrics["final_speed_m_s"] == pytest.approx(SPEED, rel=1e-3)
    speed = series["velocity"][:, 0]
    assert np.all(np.diff(speed) >= -1e-6)
    assert np.abs(series["velocity"][:, 1]).max() < 1e-6


def test_drag_opposes_the_motion_at_every_step_after_start_up(square):
    metrics, series = square
    assert metrics["steps_not_opposing_motion"] == 0
    moving = series["t_star"] >= 0.25
    assert np.all(series["force"][moving, 0] < 0.0)


def test_force_history_is_smooth(square):
    metrics, _ = square
    # measured 0.32 and 0.09: no single step changes the drag by half its mean
    assert metrics["max_step_change_over_mean_drag"] < 0.5
    assert metrics["rms_step_change_over_mean_drag"] < 0.15


def test_drag_coefficient_is_the_measured_one_near_the_reference(square):
    metrics, series = square
    # measured 2.13 (docs/accuracy.md, "t* ≤ 4 — the test"); SPHERIC 1.5–2 is not met, see the module docstring
    assert 2.0 <= metrics["mean_drag_coefficient"] <= 2.3
    late = series["t_star"] >= STARTED
    assert np.all(series["drag_coefficient"][late] > 0.0)


def test_lift_on_the_moving_square_is_its_buoyancy(square):
    metrics, _ = square
    # measured 1.028 (docs/accuracy.md); bound 5 %
    assert metrics["mean_lift_over_buoyancy"] == pytest.approx(1.0, abs=0.05)
