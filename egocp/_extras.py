"""Optional dependencies: a clear one-line error naming the extra to install.

``pip install egocp`` brings numpy and scipy only. Everything else is an extra, grouped by
need (``pyproject.toml``):

===========  ==============================================================================
extra        what it enables
===========  ==============================================================================
``plot``     matplotlib: ``egocp calibrate --plot`` and every figure
``learn``    scikit-learn: weighted CP's likelihood-ratio classifier
``vision``   torch, kornia, OpenCV, numba, transformers, safetensors, tqdm: predictors,
             backbones, sigma models, the synthetic renderer, JPEG frames
``cluster``  distributed: predictions on a Dask cluster
``study``    all of the above plus pandas, pyarrow, papermill, Jupyter: the study and its site
``dev``      pytest, hypothesis: the test suite
===========  ==============================================================================
"""

from __future__ import annotations

import importlib

__all__ = ["MissingExtraError", "EXTRA_OF", "require", "needs", "missing_extra_message"]

#: The extra that installs each optional top-level module.
EXTRA_OF = {
    "matplotlib": "plot", "sklearn": "learn", "torch": "vision", "kornia": "vision", "cv2": "vision",
    "numba": "vision", "transformers": "vision", "safetensors": "vision", "tqdm": "vision",
    "distributed": "cluster", "pandas": "study", "pyarrow": "study", "papermill": "study", "yaml": "study",
    "nbformat": "study", "mistune": "study",
}

#: pip names of modules whose import name differs.
_PIP_NAME = {"cv2": "opencv-python-headless", "sklearn": "scikit-learn", "yaml": "pyyaml"}


class MissingExtraError(ModuleNotFoundError):
    """An optional dependency is absent; the message names the extra that installs it.

    A :class:`ModuleNotFoundError` (so an ``except ImportError`` or ``except
    ModuleNotFoundError`` still catches it), whose message is one line ending in ``pip install
    'egocp[<extra>]'``.
    """


def missing_extra_message(module: str, extra: str | None = None, what: str | None = None) -> str:
    """The one-line message of an absent optional module (``module`` its import name).

    >>> missing_extra_message("numba", what="egocp.predictors")
    "egocp.predictors needs numba, which is not installed: pip install 'egocp[vision]'"
    """
    top = module.split(".")[0]
    extra = extra or EXTRA_OF.get(top, "study")
    return f"{what or module} needs {_PIP_NAME.get(top, top)}, which is not installed: pip install 'egocp[{extra}]'"


def require(module: str, extra: str | None = None, what: str | None = None):
    """Import ``module`` or raise :class:`MissingExtraError` in one line.

    Parameters
    ----------
    module : str
        Top-level import name (``"pandas"``, ``"cv2"``).
    extra : str, optional
        The egocp extra that installs it (default: :data:`EXTRA_OF`).
    what : str, optional
        What needs it, for the message (``"egocp calibrate --plot"``).

    Returns
    -------
    module
        The imported module.

    Examples
    --------
    >>> require("numpy").__name__
    'numpy'
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name not in (module, module.split(".")[0]):
            raise                                   # installed, but broken inside: show that
        raise MissingExtraError(missing_extra_message(module, extra, what), name=module.split(".")[0]) from None


def needs(*modules: str, extra: str | None = None, what: str | None = None) -> None:
    """Raise :class:`MissingExtraError` in one line where any of ``modules`` is not installed.

    A module that imports optional packages at its top calls this first, so that importing it
    without them says which extra to install instead of a bare ``ModuleNotFoundError``. It
    looks the modules up without importing them (:func:`importlib.util.find_spec`), so a
    package-level check costs nothing where they are present.

    >>> needs("numpy", "scipy")
    """
    import importlib.util

    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            raise MissingExtraError(missing_extra_message(module, extra, what), name=module.split(".")[0])
