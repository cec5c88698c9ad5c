"""The user notebooks in notebooks/ run from top to bottom without an error, and say what they claim.

Each stored ``.ipynb`` is executed with nbclient in a kernel of this interpreter (the venv's ``sys.executable``,
through a kernelspec written into the test's temporary directory, so no user-level kernelspec is needed or
used), in a temporary working directory. A notebook kept as a jupytext ``.py`` must match its ``.ipynb`` cell
for cell, and the stored ``.ipynb`` carries no outputs.
"""

import json
import sys
import time
from pathlib import Path

import jupytext
import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
KERNEL = "tsunami-bridge-tests"
CELL_TIMEOUT_S = 1200


def stored_notebooks():
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def kernel_manager(directory: Path) -> KernelManager:
    """A kernel manager that starts ipykernel in this interpreter, from a kernelspec under ``directory``."""
    spec = directory / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": f"Python ({sys.executable})",
                "language": "python",
            }
        )
    )
    return KernelManager(kernel_name=KERNEL, kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(spec.parent)]))


def last_json_line(notebook) -> dict:
    """The last line printed by the notebook's last code cell, parsed as JSON."""
    cell = [c for c in notebook.cells if c.cell_type == "code"][-1]
    text = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream" and o.name == "stdout")
    lines = text.strip().splitlines()
    assert lines, "the last code cell printed nothing"
    return json.loads(lines[-1])


def check_bridge_washaway(figures: dict) -> None:
    # The forward-mode derivative through the particle stage (float64) against central differences of the same
    # displacement, run as separate forward passes at v ± h: the total along (1, 1), and each of the two partial
    # derivatives (face inflow, water body) against its own central difference. (The notebook's jvp total is
    # the sum of the two jvp partials by definition, so comparing those is no check.) Measured at 1 m, T = 0.8 s,
    # h = 1e-4 m/s: relative differences 2.7e-5 (total), 1.0e-5 (face, 0.0266 m per m/s), 3.6e-5 (body,
    # 0.418 m per m/s). Bound 1e-3 each, tighter than issue 5's 1e-2 (the notebook notes that at the seed's own
    # solver tolerances the derivative is off by about 2 %, which this bound would catch).
    assert figures["finite_difference"] != 0.0
    assert figures["jvp"] == pytest.approx(figures["finite_difference"], rel=1e-3)
    assert figures["relative_error"] <= 1e-3
    for part in ("face", "body"):
        jvp, difference = figures[f"jvp_{part}"], figures[f"finite_difference_{part}"]
        assert difference != 0.0, part
        assert jvp == pytest.approx(difference, rel=1e-3), part
    # the impact has moved the deck landward; a faster inflow moves it further
    assert figures["displacement_m"] > 0.0
    assert figures["jvp"] > 0.0


CHECKS = {"bridge_washaway": check_bridge_washaway}


def test_there_are_notebooks():
    assert (NOTEBOOKS / "bridge_washaway.ipynb").is_file()


@pytest.mark.parametrize("path", stored_notebooks(), ids=lambda p: p.stem)
def test_stored_notebook_has_no_outputs_and_matches_its_jupytext_source(path):
    stored = nbformat.read(path, as_version=4)
    nbformat.validate(stored)
    for index, cell in enumerate(stored.cells):
        if cell.cell_type == "code":
            assert not cell.outputs, f"{path.name}: cell {index} is stored with outputs"
            assert cell.execution_count is None, f"{path.name}: cell {index} is stored with an execution count"
    source = path.with_suffix(".py")
    if source.is_file():
        expected = jupytext.read(source)
        assert [(c.cell_type, c.source) for c in stored.cells] == [(c.cell_type, c.source) for c in expected.cells], (
            f"{path.name} differs from {source.name}: run `jupytext --to ipynb {source.relative_to(NOTEBOOKS.parent)}`"
        )


@pytest.mark.validate
@pytest.mark.parametrize("path", stored_notebooks(), ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("BRIDGE_WASHAWAY_OUT", str(tmp_path / "output"))
    notebook = nbformat.read(path, as_version=4)
    work = tmp_path / "work"
    work.mkdir()
    client = NotebookClient(
        notebook,
        km=kernel_manager(tmp_path),
        timeout=CELL_TIMEOUT_S,
        allow_errors=False,
        resources={"metadata": {"path": str(work)}},
    )
    began = time.perf_counter()
    client.execute()  # raises CellExecutionError naming the cell on any error
    print(f"{path.name}: executed in {time.perf_counter() - began:.0f} s")
    if path.stem in CHECKS:
        figures = last_json_line(notebook)
        print(f"{path.name}: {json.dumps(figures)}")
        CHECKS[path.stem](figures)
