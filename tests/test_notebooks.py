"""Every notebook runs top to bottom on CPU with SMOKE = True injected after its `parameters` cell.

The kernels share the session's persistent JAX compilation cache (conftest.py), so the rollout compiled by the first
notebook is reused by the others (they all run 15-step trials in batches of 8).
"""
import os
import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

REPO = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = ("pareto_sweep", "online_switching", "robustness", "ablation")


@pytest.fixture(scope="module")
def kernel_env():
  """Environment variables the kernels inherit: the repo importable, every compile cached (the cache dir is
  conftest's JAX_COMPILATION_CACHE_DIR)."""
  saved = dict(os.environ)
  os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
  os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
  yield
  os.environ.clear()
  os.environ.update(saved)


def _inject(nb, source: str):
  """Papermill's convention: a cell tagged `injected-parameters` right after the `parameters` cell."""
  index = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
  cell = nbformat.v4.new_code_cell(source)
  cell.metadata["tags"] = ["injected-parameters"]
  nb.cells.insert(index + 1, cell)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, kernel_env, tmp_path):
  nb = nbformat.read(REPO / "notebooks" / f"{name}.ipynb", as_version=4)
  out = tmp_path / ("ablation.png" if name == "ablation" else "out")
  _inject(nb, f"SMOKE = True\nOUT = {str(out)!r}")
  NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(REPO)}}).execute()
  errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
  assert not errors
  images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
  assert images, "the notebook shows no plot"
  assert out.exists()
