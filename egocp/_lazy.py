"""Lazy package exports (PEP 562): a package's names are imported on first use.

``from egocp import PoseCP`` should cost about an import of numpy, so a package ``__init__``
names what it exports and where each name lives, and imports that module only when the
name is asked for. Errors for unknown names read like Python's own; a name whose module needs an
absent extra (``numba``, ``torch``, ``cv2``, ...) raises :class:`egocp._extras.MissingExtraError`
naming the extra to install.
"""

from __future__ import annotations

import importlib
import importlib.util

__all__ = ["lazy_exports"]


def _import(module: str, what: str):
    """``importlib.import_module(module)``, where an absent optional package is re-raised as
    :class:`egocp._extras.MissingExtraError` naming the extra that installs it (one line)."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        from egocp._extras import EXTRA_OF, MissingExtraError, missing_extra_message

        top = (exc.name or "").split(".")[0]
        if isinstance(exc, MissingExtraError) or top not in EXTRA_OF:
            raise
        raise MissingExtraError(missing_extra_message(top, None, what), name=top) from None


def lazy_exports(package: str, exports: dict[str, str]):
    """Build a package's ``__getattr__``, ``__dir__`` and ``__all__``.

    Parameters
    ----------
    package : str
        The package's dotted name (its ``__name__``).
    exports : dict[str, str]
        ``{public name: dotted module that defines it}``.

    Any submodule of the package is reachable as an attribute too (``package.name``), imported
    on first use like the names; submodules are not part of ``__all__``.

    Returns
    -------
    (getattr, dir, all)
        Assign them to the package's ``__getattr__``, ``__dir__`` and ``__all__``.
    """

    def __getattr__(name: str):
        if name in exports:
            value = getattr(_import(exports[name], f"{package}.{name}"), name)
        elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            value = _import(f"{package}.{name}", f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        globals_of_package = importlib.import_module(package).__dict__
        globals_of_package[name] = value          # later lookups skip __getattr__
        return value

    def __dir__():
        return sorted(set(exports) | set(importlib.import_module(package).__dict__))

    return __getattr__, __dir__, list(exports)
