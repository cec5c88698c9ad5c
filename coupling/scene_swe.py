"""The long-wave section of a scene file, ``[swe]`` with its ``[swe.fault]`` and ``[swe.interface]``
(docs/scenes.md); read by :mod:`coupling.scene_config`."""

from __future__ import annotations

import dataclasses

from swe.bathymetry import SyntheticCoast

from .scene_keys import SceneError, check_fields, key, section


@dataclasses.dataclass(frozen=True, kw_only=True)
class FaultConfig:
    """One rectangular fault (the fields of ``swe.Fault``), in the long-wave grid's frame; build the
    pytree with ``swe.Fault(**dataclasses.asdict(fault))``."""

    x: float = key("number", unit="m")
    y: float = key("number", unit="m")
    depth: float = key("number", low=0.0, high=700_000.0, open_low=True, unit="m")
    strike: float = key("number", low=0.0, high=360.0, unit="deg")
    dip: float = key("number", low=0.0, high=90.0, open_low=True, unit="deg")
    rake: float = key("number", low=-180.0, high=180.0, unit="deg")
    slip: float = key("number", low=0.0, high=100.0, unit="m")
    length: float = key("number", low=0.0, high=2_000_000.0, open_low=True, unit="m")
    width: float = key("number", low=0.0, high=1_000_000.0, open_low=True, unit="m")
    opening: float = key("number", 0.0, low=0.0, high=100.0, unit="m")

    def __post_init__(self):
        check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class InterfaceConfig:
    """Where the first particle stage starts, in the long-wave grid's frame: the face at ``(x, y)``, water
    entering along ``normal``; ``z_bed`` the particle frame's bed height at the face (particle z = z_bed + h + eta
    at the surface; filled in from the stage's bed when absent); ``start`` the long-wave time (s) that is particle
    time 0."""

    x: float = key("number", unit="m")
    y: float = key("number", unit="m")
    z_bed: float | None = key("number", None, low=-1000.0, high=1000.0, unit="m")
    start: float = key("number", low=0.0, high=86_400.0, unit="s")
    normal: str = key("choice", "-x", choices=("-x", "+x", "-y", "+y"))

    def __post_init__(self):
        check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SWEStageConfig:
    """The long-wave stage on the built-in synthetic coast with an Okada fault. ``extent`` is
    ``(x_min, x_max, y_min, y_max)`` (m); ``duration`` (s) is filled in by :class:`SceneConfig` when absent."""

    cell_size: float = key("number", low=10.0, high=5000.0, unit="m")
    manning: float = key("number", 0.025, low=0.0, high=0.2, unit="s/m^(1/3)")
    duration: float | None = key("number", None, low=0.0, high=86_400.0, open_low=True, unit="s")
    courant: float = key("number", 0.8, low=0.0, high=1.0, open_low=True)
    extent: tuple[float, float, float, float] = key(
        "numbers", (0.0, 60_000.0, -15_000.0, 15_000.0), count=4, unit="m"
    )
    transect: bool = key("flag", False)
    coast: SyntheticCoast = key("coast", SyntheticCoast())
    fault: FaultConfig = section(FaultConfig)
    interface: InterfaceConfig | None = section(InterfaceConfig, None)

    def __post_init__(self):
        check_fields(self)
        x_min, x_max, y_min, y_max = self.extent
        if (x_max - x_min) < 3 * self.cell_size or (not self.transect and (y_max - y_min) < 3 * self.cell_size):
            raise SceneError(
                "extent", f"must span at least 3 cells of {self.cell_size:g} m each way, got {list(self.extent)}"
            )
        for section, (x, y) in (("fault", (self.fault.x, self.fault.y)),) + (
            (("interface", (self.interface.x, self.interface.y)),) if self.interface else ()
        ):
            if not x_min <= x <= x_max:
                raise SceneError(f"{section}.x", f"must lie in the grid's [{x_min:g}, {x_max:g}] m, got {x:g}")
            if not self.transect and not y_min <= y <= y_max:
                raise SceneError(f"{section}.y", f"must lie in the grid's [{y_min:g}, {y_max:g}] m, got {y:g}")
        if self.interface and self.duration is not None and not self.interface.start < self.duration:
            raise SceneError(
                "interface.start",
                f"must lie before the end of the run ({self.duration:g} s), got {self.interface.start:g}",
            )
