"""Helpers shared by several test modules: the real trajectory files, stored notebooks, kitchen views."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

#: The real TUM/KITTI files in ../shared (present only in the project workspace).
REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
TUM_GT = REAL / "tum_fr1_xyz_groundtruth.txt"
TUM_EST = REAL / "tum_fr1_xyz_rgbdslam_estimate.txt"
KITTI_GT = REAL / "kitti_00_groundtruth.txt"
TUM_FR2_GT = REAL / "tum_fr2_desk_groundtruth.txt"
TUM_FR2_EST = REAL / "tum_fr2_desk_orbslam_estimate.txt"


def need(path: Path) -> Path:
    """Return ``path``, skipping the calling test where that real trajectory file is absent.

    Parameters
    ----------
    path : Path
        One of the real trajectory files, e.g. ``TUM_GT``.

    Returns
    -------
    Path
        ``path`` itself.
    """
    if not path.is_file():
        pytest.skip(f"real trajectory {path.name} not found under {REAL} "
                    "(the shared test data is not on this machine)")
    return path


def stored_parameters_source(path: Path) -> str:
    """Check that a stored notebook is clean and return the source of its one parameters cell.

    Clean: valid nbformat 4, the ``python3`` kernel, and no code cell with outputs or an
    execution count; exactly one code cell is tagged ``parameters``.

    Parameters
    ----------
    path : Path
        The ``.ipynb`` file as committed.

    Returns
    -------
    str
        The source of the ``parameters`` cell.
    """
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.kernelspec.name == "python3"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in code)
    params = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1
    return params[0].source


def notebook_errors(nb) -> list:
    """The error outputs of an executed notebook's code cells.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook, as read by ``nbformat.read``.

    Returns
    -------
    list
        Every output of type ``error``; empty where all cells ran.
    """
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]


def static_view(station_name: str, blur: bool = False):
    """A noise-free renderer of the default kitchen and a still camera facing one station.

    The camera (228x128) stands at the station's ``stand`` point, 1.6 m up, looking at its
    ``target``.

    Parameters
    ----------
    station_name : str
        The name of a station of ``default_kitchen()``, e.g. ``"blank_wall"``.
    blur : bool
        Whether the renderer applies motion blur.

    Returns
    -------
    renderer : KitchenRenderer
    R : ndarray, shape (3, 3)
        The camera-to-world rotation.
    c : ndarray, shape (3,)
        The camera centre in millimetres.
    """
    from egocp.data.synthetic import KitchenRenderer, RenderSettings, default_kitchen, look_rotation
    from egocp.data.synthetic.generate import _camera

    kitchen = default_kitchen()
    cam = _camera((228, 128))
    r = KitchenRenderer(kitchen, cam.width, cam.height, cam.K, RenderSettings(noise=0.0, blur=blur))
    st = next(s for s in kitchen.stations if s.name == station_name)
    c = np.array([st.stand[0], st.stand[1], 1600.0])
    d = np.asarray(st.target) - c
    yaw, pitch = np.arctan2(d[1], d[0]), np.arctan2(d[2], np.hypot(d[0], d[1]))
    R = look_rotation(np.array([yaw]), np.array([pitch]), np.zeros(1))[0]
    return r, R, c
