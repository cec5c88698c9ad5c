"""Long-wave stage: nonlinear shallow water on a staggered grid, Okada sources, wet/dry, gauges."""

from swe.bathymetry import SyntheticCoast, load_esri_ascii, load_gebco_netcdf, synthetic_coast
from swe.boundary import Boundaries
from swe.gauges import GaugeFile, GaugeRecord, Gauges, interpolate, sample
from swe.grid import Grid
from swe.leapfrog import (
    SWEConfig,
    SWEParams,
    SWEState,
    cell_velocity,
    check_inputs,
    initial_state,
    loop_params,
    make_step,
    stable_time_step,
    water_volume,
)
from swe.okada import Fault, fault_displacement, initial_elevation, okada_local, validate_faults
from swe.rollout import NumericalFailure, NumericalInstabilityError, RunResult, run, simulate

__all__ = [
    "Boundaries",
    "Fault",
    "GaugeFile",
    "GaugeRecord",
    "Gauges",
    "Grid",
    "NumericalFailure",
    "NumericalInstabilityError",
    "RunResult",
    "SWEConfig",
    "SWEParams",
    "SWEState",
    "SyntheticCoast",
    "cell_velocity",
    "check_inputs",
    "fault_displacement",
    "initial_elevation",
    "initial_state",
    "interpolate",
    "load_esri_ascii",
    "load_gebco_netcdf",
    "loop_params",
    "make_step",
    "okada_local",
    "run",
    "sample",
    "simulate",
    "stable_time_step",
    "synthetic_coast",
    "validate_faults",
    "water_volume",
]
