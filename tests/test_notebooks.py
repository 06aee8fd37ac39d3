"""The notebooks execute (nbclient, python3 kernel) and are committed without outputs."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers_tools import trained_checkpoint

nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (pip install nbformat)")
nbclient = pytest.importorskip(
    "nbclient", reason="nbclient is not installed (pip install nbclient ipykernel)"
)

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def execute(name: str, timeout: int = 300):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    )
    client.execute()  # the client's per-cell timeout bounds a hung notebook; no wall-clock assert
    return nb


def outputs(nb, kind: str) -> list:
    found = []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if kind == "text" and out.get("output_type") == "stream":
                found.append(out["text"])
            elif kind == "text" and "text/plain" in out.get("data", {}):
                found.append(out["data"]["text/plain"])
            elif kind == "image" and "image/png" in out.get("data", {}):
                found.append(out["data"]["image/png"])
    return found


@pytest.mark.parametrize("name", ["camera_model.ipynb", "results.ipynb"])
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.outputs == [] and c.execution_count is None for c in code)


def test_camera_model_notebook_executes():
    nb = execute("camera_model.ipynb")
    text = "".join(outputs(nb, "text"))
    assert "equidistant 180°" in text and "OpenCV gives" in text and "fails on" in text
    assert len(outputs(nb, "image")) >= 2  # surfaces / ray-angle curves, the network's start


def test_results_notebook_executes_on_a_checkpoint(tmp_path_factory, sim_cache, monkeypatch, tmp_path):
    trained = trained_checkpoint(tmp_path_factory, sim_cache)
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the notebook's work folder (mkdtemp), removed after
    monkeypatch.setenv("DEPTH360_CKPT", str(trained.ckpt))
    monkeypatch.setenv("DEPTH360_CACHE", str(sim_cache))
    nb = execute("results.ipynb")
    text = "".join(outputs(nb, "text"))
    assert str(trained.ckpt) in text and '"frames": 4' in text and "from the front lens" in text
    assert len(outputs(nb, "image")) >= 3  # depth panels, point cloud, camera curves


@pytest.mark.slow
def test_results_notebook_trains_its_own_checkpoint_by_default(sim_cache, monkeypatch, tmp_path):
    monkeypatch.delenv("DEPTH360_CKPT", raising=False)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setenv("DEPTH360_CACHE", str(sim_cache))
    nb = execute("results.ipynb")
    text = "".join(outputs(nb, "text"))
    assert f"{tmp_path}/depth360_results_" in text and "last.ckpt" in text and "from the front lens" in text
