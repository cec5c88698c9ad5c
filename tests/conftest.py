"""Shared test set-up: float32 by default, float64 on request, loud numerical mistakes."""

import jax
import pytest

jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture
def x64():
    """Run the test body with float64 enabled (gradient and finite-difference checks)."""
    with jax.enable_x64(True):
        yield
