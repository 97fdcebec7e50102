"""Every notebook in notebooks/ runs top to bottom on the installed package, with short durations.

The cell tagged ``parameters`` is replaced by the values below (papermill's convention, without papermill);
the notebooks are committed without outputs (checked too).
"""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))
SHORT = {
    "01_boom_and_modes": "COUNT = 3",
    "02_pump": "DURATION_S = 6.0\nHEAD_M = 20.0",
    "03_cosim_fig11": "DURATION_S = 12.0\nSTEADY_FROM_S = 6.0",
    "04_control": "DURATION = 20.0",
    "05_sweep": "FAMILY = 'reach:0:1:3'\nFREQUENCIES = '0.44:0.48:0.02'\nTHRESHOLD_M_S2 = 1.5\nCHECK_DURATION_S = 60.0",
    "06_fatigue": "DURATION_S = 40.0\nCONFIG = 'long-span'\nSECTION = 'link2_root'",
    "07_spatial": "DURATION_S = 20.0\nCONFIG = 'long-span'\nPOSES = ('long-span', 'm-fold')",
    "08_motion": "CONFIG = 'm-fold'\nBY_M = (5.0, 0.0)\nDURATION_S = 3.0\nSHAPERS = ('none', 'zvd', 'ei')\nN_MODES = 2",
}


def test_every_notebook_is_covered():
    assert NOTEBOOKS and {p.stem for p in NOTEBOOKS} <= set(SHORT), [p.stem for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: clear the outputs before committing"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{path.name}: needs one cell tagged 'parameters'"
    tagged[0].source = SHORT[path.stem]
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
