"""The hertz_drop experiment runs end to end (2D, small) and its outputs hold what docs/output.md promises."""

import json

import h5py
import numpy as np
import pytest

from experiments import hertz_drop


@pytest.fixture(scope="module")
def drop(tmp_path_factory):
    out = tmp_path_factory.mktemp("hertz_drop")
    hertz_drop.main(["--dimension", "2", "--height", "0.005", "--out", str(out), "--json", str(out / "summary.json")])
    return out


def test_drop_matches_hertz_within_three_percent_and_the_gravity_reference_closely(drop):
    summary = json.loads((drop / "summary.json").read_text())
    error = summary["relative_error"]
    for key in ("max_indentation", "peak_force", "contact_time"):
        assert abs(error[key]) < 0.03
        assert abs(error[f"gravity_{key}"]) < 1e-3
    assert abs(error["restitution"]) < 1e-3
    assert abs(error["contact_impulse"]) < 1e-3


def test_drop_writes_the_documented_hdf5_schema_and_the_plot(drop):
    assert (drop / "hertz_drop.png").stat().st_size > 10_000
    with h5py.File(drop / "hertz_drop.h5") as handle:
        config = json.loads(handle.attrs["config"])
        assert config["dimension"] == 2 and config["plane_count"] == 1
        assert float(handle.attrs["params.density"][0]) == 2450.0
        steps = len(handle["time"])
        assert handle["position"].shape == (steps, 1, 2)
        assert handle["orientation"].shape == (steps, 1)
        assert handle["contact_force"].shape == (steps, 1, 2)
        assert handle["contact_impulse"].shape == (steps, 1, 2)
        assert handle["indentation"].shape == (steps, 1)
        indentation = handle["indentation"][:, 0]
        np.testing.assert_allclose(indentation.max(), handle.attrs["analytic.gravity_max_indentation"], rtol=1e-3)
        assert np.all(np.diff(handle["time"][:]) > 0)
