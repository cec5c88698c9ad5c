"""HDF5 output of a particle run, with an XDMF sidecar so that ParaView opens the snapshots.

One file per run (schema in docs/output.md, "Particle runs")::

    /                       attributes  format, format_version, config.<field>, params.<field>, scene
    /snapshots/NNNNNN       datasets    position (n x d), velocity (n x d), pressure (n), kind (n), index (n)
                            attributes  time (s), step
    /diagnostics            datasets    one per StepDiagnostics field, over all steps, plus step and time (s)

Only active particles are written; ``index`` is each particle's slot in the fixed-capacity arrays.
``RunWriter.close`` writes ``<name>.xdmf`` next to ``<name>.h5``: a temporal collection of Polyvertex
grids whose data items point at the snapshot datasets.

    with RunWriter("run.h5", config, params, {"name": "dam_break"}, interval=0.02) as writer:
        writer.snapshot(state)
        state, config, history = sphjax.simulate(state, params, config, steps=500, callback=writer.snapshot)
        writer.diagnostics(history, config=config)
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np

from .isph import ISPHConfig, ISPHParams, ISPHState, StepDiagnostics

FORMAT = "sphjax-isph-run"
FORMAT_VERSION = 1
PARAMS_FIELDS = tuple(f.name for f in dataclasses.fields(ISPHParams))
DIAGNOSTIC_FIELDS = tuple(f.name for f in dataclasses.fields(StepDiagnostics))
SNAPSHOT_FIELDS = ("position", "velocity", "pressure", "kind", "index")


class Snapshot(NamedTuple):
    """One stored snapshot: time (s), step, and per active particle position (m), velocity (m/s),
    pressure (Pa), kind (sphjax.FLUID / WALL / BODY) and slot index."""

    name: str
    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    kind: np.ndarray
    index: np.ndarray


def _attribute_value(value):
    """A value h5py stores as an attribute: tuples become arrays, None the string 'none'."""
    if value is None:
        return "none"
    if isinstance(value, (tuple, list)):
        return np.asarray(value)
    return value


def _python(value):
    """An attribute read back as a plain Python value (arrays of length d as tuples)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return tuple(v.item() for v in value) if value.ndim == 1 else value
    if isinstance(value, np.generic):
        return value.item()
    return value


class RunWriter:
    """Write one particle run to ``path`` (an ``.h5`` file, overwritten) and its XDMF sidecar.

    ``config`` and ``params`` are stored as root attributes ``config.<field>`` and
    ``params.<field>``; ``description`` (a JSON-serialisable dict describing the scene) as the JSON
    string attribute ``scene``. With ``interval`` (s), :meth:`snapshot` writes a state only when its
    time has reached the next point of the grid ``t_first + k * interval`` (within half a step;
    ``t_first`` is the time of the first snapshot, which is always written), so ``writer.snapshot``
    can be passed as ``sphjax.simulate``'s ``callback`` and called after every chunk.
    """

    def __init__(
        self,
        path: str | Path,
        config: ISPHConfig,
        params: ISPHParams,
        description: dict | None = None,
        *,
        interval: float | None = None,
    ):
        if not isinstance(config, ISPHConfig):
            raise TypeError(f"config: must be an ISPHConfig, got {type(config).__name__}")
        if not isinstance(params, ISPHParams):
            raise TypeError(f"params: must be an ISPHParams, got {type(params).__name__}")
        if interval is not None and not (math.isfinite(interval) and interval > 0):
            raise ValueError(f"interval: must be a finite number of seconds > 0 or None, got {interval!r}")
        description = {} if description is None else dict(description)
        try:
            scene = json.dumps(description, sort_keys=True)
        except TypeError as error:
            raise ValueError(f"description: must be JSON-serialisable ({error})") from None
        self.path = Path(path)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        if self.path == self.xdmf_path:
            raise ValueError(f"path: must not end in .xdmf (the sidecar's name), got {self.path}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.interval = interval
        self.config = config
        self._file = h5py.File(self.path, "w")
        self._file.attrs["format"] = FORMAT
        self._file.attrs["format_version"] = FORMAT_VERSION
        self._file.attrs["scene"] = scene
        self.write_config(config)
        for name in PARAMS_FIELDS:
            self._file.attrs[f"params.{name}"] = np.asarray(getattr(params, name))
        self._snapshots = self._file.create_group("snapshots")
        self._diagnostics = self._file.create_group("diagnostics")
        self._entries: list[tuple[str, float, int, int]] = []  # (name, time, step, particle count)
        self._last_step: int | None = None
        self._due: float | None = None  # with interval: the time of the next snapshot (s)
        self._closed = False

    # -- writing ----------------------------------------------------------------------------

    def write_config(self, config: ISPHConfig) -> None:
        """(Re)write the ``config.<field>`` attributes, e.g. with the config ``sphjax.simulate`` returned
        after enlarging capacities on a neighbour-list overflow."""
        if not isinstance(config, ISPHConfig):
            raise TypeError(f"config: must be an ISPHConfig, got {type(config).__name__}")
        self._check_open()
        self.config = config
        for field in dataclasses.fields(config):
            self._file.attrs[f"config.{field.name}"] = _attribute_value(getattr(config, field.name))
        neighbors, cells = config.capacities
        self._file.attrs["config.capacities_in_use"] = np.asarray([neighbors, cells])

    def snapshot(self, state: ISPHState, diagnostics=None, *, force: bool = False) -> bool:
        """Write the active particles of ``state`` as the next ``/snapshots/NNNNNN`` group.

        ``diagnostics`` is accepted (and ignored) so that the method can serve as the
        ``callback(state, diagnostics)`` of ``sphjax.simulate``. A state whose step was already
        written, or (with ``interval``) one before the next time due, is skipped unless ``force``
        (after any snapshot the next due time lies at least an interval, less half a step, ahead). Returns whether a snapshot was written.
        """
        del diagnostics
        self._check_open()
        if not isinstance(state, ISPHState):
            raise TypeError(f"state: must be an ISPHState, got {type(state).__name__}")
        step = int(state.step)
        time = float(state.time)
        if step == self._last_step:
            return False
        tolerance = 0.5 * self.config.dt
        if not force and self._due is not None and time < self._due - tolerance:
            return False
        particles = state.particles
        if particles.dim != self.config.dim:
            raise ValueError(f"state.particles.position: has {particles.dim} columns, config.dim is {self.config.dim}")
        active = np.asarray(particles.active)
        name = f"{len(self._entries):06d}"
        group = self._snapshots.create_group(name)
        group.attrs["time"] = time
        group.attrs["step"] = step
        group.create_dataset("position", data=np.asarray(particles.position)[active])
        group.create_dataset("velocity", data=np.asarray(particles.velocity)[active])
        group.create_dataset("pressure", data=np.asarray(particles.pressure)[active])
        group.create_dataset("kind", data=np.asarray(particles.kind)[active].astype(np.int32))
        group.create_dataset("index", data=np.flatnonzero(active).astype(np.int64))
        self._entries.append((name, time, step, int(active.sum())))
        self._last_step = step
        if self.interval is not None:
            # the next time due on the grid first + k * interval, at least one interval ahead of this one
            self._due = time + self.interval if self._due is None else self._due
            while self._due < time + self.interval - tolerance:
                self._due += self.interval
        self._file.flush()
        return True

    def diagnostics(self, history: dict, *, config: ISPHConfig | None = None, first_step: int | None = None) -> None:
        """Append the per-step ``history`` that ``sphjax.simulate`` returned to ``/diagnostics``.

        ``history`` must hold every StepDiagnostics field, all of one length. ``step`` and ``time``
        (the time at the step's end, s: step * dt, or the sum of the steps' ``dt`` with
        ``config.adaptive_dt``) are written beside them; ``first_step`` is the step number of the first
        entry (default: one past the last appended, starting at 1). Called again, it appends, so a
        run split into several ``simulate`` calls keeps one series. ``config``, if given, rewrites
        the config attributes (``simulate`` may have enlarged its capacities).
        """
        self._check_open()
        if config is not None:
            self.write_config(config)
        missing = [name for name in DIAGNOSTIC_FIELDS if name not in history]
        if missing:
            raise ValueError(f"history.{missing[0]}: missing (every StepDiagnostics field is required)")
        unknown = sorted(set(history) - set(DIAGNOSTIC_FIELDS))
        if unknown:
            raise ValueError(f"history.{unknown[0]}: not a StepDiagnostics field")
        arrays = {name: np.asarray(history[name]) for name in DIAGNOSTIC_FIELDS}
        lengths = {name: a.shape[0] if a.ndim else -1 for name, a in arrays.items()}
        length = lengths[DIAGNOSTIC_FIELDS[0]]
        for name, n in lengths.items():
            if n != length or arrays[name].ndim != 1:
                raise ValueError(
                    f"history.{name}: must be a 1-D series of {length} steps, got shape {arrays[name].shape}"
                )
        existing = self._diagnostics["step"].shape[0] if "step" in self._diagnostics else 0
        if first_step is None:
            first_step = int(self._diagnostics["step"][-1]) + 1 if existing else 1
        steps = first_step + np.arange(length, dtype=np.int64)
        arrays["step"] = steps
        if self.config.adaptive_dt:
            before = float(self._diagnostics["time"][-1]) if existing else 0.0
            arrays["time"] = before + np.cumsum(arrays["dt"].astype(np.float64))
        else:
            arrays["time"] = steps * float(self.config.dt)
        for name, values in arrays.items():
            if name not in self._diagnostics:
                self._diagnostics.create_dataset(name, data=values, maxshape=(None,), chunks=True)
            else:
                dataset = self._diagnostics[name]
                dataset.resize((existing + length,))
                dataset[existing:] = values.astype(dataset.dtype)
        self._file.flush()

    def close(self) -> None:
        """Write the XDMF sidecar and close the HDF5 file (idempotent)."""
        if self._closed:
            return
        try:
            self._write_xdmf()
        finally:
            self._file.close()
            self._closed = True

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def snapshot_count(self) -> int:
        return len(self._entries)

    def _check_open(self) -> None:
        if getattr(self, "_closed", False):
            raise RuntimeError(f"RunWriter for {self.path} is closed")

    # -- XDMF -------------------------------------------------------------------------------

    def _data_item(self, parent, dataset: h5py.Dataset) -> ET.Element:
        number_type = "Float" if dataset.dtype.kind == "f" else "Int"
        item = ET.SubElement(
            parent,
            "DataItem",
            Dimensions=" ".join(str(n) for n in dataset.shape),
            NumberType=number_type,
            Precision=str(dataset.dtype.itemsize),
            Format="HDF",
        )
        item.text = f"{self.path.name}:{dataset.name}"
        return item

    def _write_xdmf(self) -> None:
        dim = self.config.dim
        root = ET.Element("Xdmf", Version="3.0")
        domain = ET.SubElement(root, "Domain")
        collection = ET.SubElement(domain, "Grid", Name="particles", GridType="Collection", CollectionType="Temporal")
        for name, time, _, count in self._entries:
            group = self._snapshots[name]
            grid = ET.SubElement(collection, "Grid", Name=f"snapshot_{name}", GridType="Uniform")
            ET.SubElement(grid, "Time", Value=repr(time))
            ET.SubElement(grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(count), NodesPerElement="1")
            geometry = ET.SubElement(grid, "Geometry", GeometryType="XY" if dim == 2 else "XYZ")
            self._data_item(geometry, group["position"])
            for scalar in ("pressure", "kind", "index"):
                attribute = ET.SubElement(grid, "Attribute", Name=scalar, AttributeType="Scalar", Center="Node")
                self._data_item(attribute, group[scalar])
            velocity = group["velocity"]
            if dim == 3:
                attribute = ET.SubElement(grid, "Attribute", Name="velocity", AttributeType="Vector", Center="Node")
                self._data_item(attribute, velocity)
            else:
                # a 2-component vector is not an XDMF Vector: expose the components as scalars
                for component, axis in enumerate(("x", "z")):
                    attribute = ET.SubElement(
                        grid, "Attribute", Name=f"velocity_{axis}", AttributeType="Scalar", Center="Node"
                    )
                    slab = ET.SubElement(
                        attribute, "DataItem", ItemType="HyperSlab", Dimensions=f"{count} 1", Type="HyperSlab"
                    )
                    selection = ET.SubElement(slab, "DataItem", Dimensions="3 2", NumberType="Int", Format="XML")
                    selection.text = f"0 {component} 1 1 {count} 1"
                    self._data_item(slab, velocity)
        ET.indent(root)
        text = '<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n' + ET.tostring(root, encoding="unicode")
        self.xdmf_path.write_text(text + "\n")


# -- reading --------------------------------------------------------------------------------


def read_snapshots(path: str | Path) -> list[Snapshot]:
    """All snapshots of a run file, in the order written."""
    with h5py.File(path, "r") as file:
        if "snapshots" not in file:
            raise ValueError(f"{path}: no /snapshots group (not a sphjax run file?)")
        out = []
        for name in sorted(file["snapshots"]):
            group = file["snapshots"][name]
            out.append(
                Snapshot(
                    name=name,
                    time=float(group.attrs["time"]),
                    step=int(group.attrs["step"]),
                    **{field: group[field][()] for field in SNAPSHOT_FIELDS},
                )
            )
        return out


def read_diagnostics(path: str | Path) -> dict[str, np.ndarray]:
    """The ``/diagnostics`` series of a run file (StepDiagnostics fields, ``step``, ``time``)."""
    with h5py.File(path, "r") as file:
        return {name: dataset[()] for name, dataset in file["diagnostics"].items()}


def read_metadata(path: str | Path) -> dict:
    """Root attributes of a run file: ``{"config": ISPHConfig, "params": {field: array}, "scene": dict,
    "format_version": int}``."""
    with h5py.File(path, "r") as file:
        attrs = dict(file.attrs)
    if attrs.get("format") != FORMAT:
        raise ValueError(f"{path}: attribute format is {attrs.get('format')!r}, expected {FORMAT!r}")
    known = {f.name for f in dataclasses.fields(ISPHConfig)}
    config = {
        key.removeprefix("config."): _python(value)
        for key, value in attrs.items()
        if key.startswith("config.") and key.removeprefix("config.") in known
    }
    params = {
        key.removeprefix("params."): np.asarray(value) for key, value in attrs.items() if key.startswith("params.")
    }
    return {
        "config": ISPHConfig.from_dict(config),
        "params": params,
        "scene": json.loads(attrs["scene"]),
        "format_version": int(attrs["format_version"]),
    }
