"""egocp: conformal prediction regions for egocentric camera poses on SE(3).

The package turns any camera-pose estimator into one that reports a region with a
finite-sample coverage guarantee. Sub-packages follow the one-way import arrow
``geometry <- conformal <- data <- predictors <- difficulty <- experiments``.

The pose-level estimator :class:`egocp.PoseCP` (``from egocp import PoseCP``; defined in
:mod:`egocp.pose_cp`, on ``geometry`` and ``conformal`` only) is loaded on first use, so
that ``import egocp.geometry`` stays free of pandas.
"""

__version__ = "0.1.0"

__all__ = ["PoseCP", "__version__"]


def __getattr__(name):
    if name == "PoseCP":
        from .pose_cp import PoseCP

        return PoseCP
    raise AttributeError(f"module 'egocp' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | {"PoseCP"})
