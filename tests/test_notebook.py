"""examples/tour.ipynb runs headless (nbclient, an ipykernel) and shows its images."""

from __future__ import annotations

import base64
import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

import lic3d

TOUR = Path(__file__).parent.parent / "examples" / "tour.ipynb"


def test_the_tour_is_stored_without_outputs():
    nb = nbformat.read(TOUR, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def test_the_tour_runs_and_shows_its_images(tmp_path):
    nb = nbformat.read(TOUR, as_version=4)
    # the kernel's lic3d must be the one under test, whatever PYTHONPATH says (relative paths
    # such as PYTHONPATH=src mean nothing in the kernel's tmp_path)
    nb.cells.append(nbformat.v4.new_code_cell("import lic3d\nprint(lic3d.__file__)"))
    env = dict(os.environ)
    here = str(Path(lic3d.__file__).resolve().parents[1])  # the directory holding lic3d/
    env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute(env=env)  # raises CellExecutionError on the first failing cell
    images = []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out.output_type != "error"
            data = out.get("data", {})
            if "image/png" in data:
                images.append(base64.b64decode(data["image/png"]))
    # the render, the orbit, the lights, the cut, the two animations and the viewer's frame
    assert len(images) >= 7
    assert all(img[:8] == b"\x89PNG\r\n\x1a\n" and len(img) > 1000 for img in images)
    animated = [img for img in images if b"acTL" in img]
    assert len(animated) == 2
    assert nb.cells[-1].outputs[0]["text"].strip() == str(Path(lic3d.__file__).resolve())
