"""What a bridge deck's time series say: whether it was lost, whether it left its bearings, the smoothed force."""

from __future__ import annotations

import numpy as np

FORCE_WINDOW = 0.05
"""Width (s) of the running mean of the water's force on the deck in the summaries and plots."""


def running_mean(values: np.ndarray, width: int) -> np.ndarray:
    """The running mean over ``width`` samples of each column of ``values`` (time first), same length
    (zero-padded at the ends); ``values`` itself for ``width <= 1``."""
    if width <= 1:
        return values
    kernel = np.ones(width) / width
    return np.stack([np.convolve(values[:, k], kernel, mode="same") for k in range(values.shape[1])], axis=1)


def washed_away(span, displacement: np.ndarray, rotation_deg: np.ndarray, left: bool = False) -> bool:
    """The deck is lost when at the end its centre has left the pier cap (moved more than half the
    cap's width) or dropped by more than its depth (it fell off its bearings), when it turned past
    90° at any time, or when it was carried out of the stage (``left``): it can no longer rest on its
    bearings. ``displacement`` (m; landward, up) and ``rotation_deg`` are the deck's series (time first)."""
    off = abs(displacement[-1, 0]) > 0.5 * span.pier_cap_width
    fallen = displacement[-1, 1] < -span.deck_depth
    return bool(left or off or fallen or np.max(np.abs(rotation_deg)) > 90.0)


def dislodged(span, displacement: np.ndarray, rotation_deg: np.ndarray) -> bool:
    """Whether the deck has left its bearings at some time: slid by more than half a bearing pad
    (the pads are one girder flange wide) along x, lifted by more than the shear keys reach above
    the girder bottoms (``shear_key_height - bearing_height``), or tilted by more than
    atan(that reach / girder extent), the most it can tilt with its outer girders on the cap.
    ``displacement`` (m) and ``rotation_deg`` are the deck's series (time first)."""
    reach = max(span.shear_key_height - span.bearing_height, 0.0)
    rocking = np.degrees(np.arctan(reach / span.girder_extent))
    return bool(
        np.max(np.abs(displacement[:, 0])) > 0.5 * span.flange_width
        or np.max(displacement[:, 1]) > reach
        or np.max(np.abs(rotation_deg)) > rocking
    )
