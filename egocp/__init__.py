"""egocp: conformal prediction regions for egocentric camera poses on SE(3).

The package turns any camera-pose estimator into one that reports a region with a
finite-sample coverage guarantee. Two layers:

- **the library** (``pip install egocp``: numpy and scipy): :mod:`egocp.geometry`,
  :mod:`egocp.conformal`, :class:`egocp.PoseCP` (and :class:`egocp.BoxCP`, joint rotation and centre bounds), trajectory formats, association and
  alignment, :mod:`egocp.calibrate`; with extras, the video data model and the synthetic
  world (:mod:`egocp.data`), :mod:`egocp.predictors` and :mod:`egocp.difficulty`;
- **the study** (:mod:`egocp.study`, ``egocp[study]``): the paper's protocols, tables,
  pages, LaTeX, site and ``egocp reproduce``. The library never imports the study.

Names are imported on first use: ``from egocp import PoseCP`` costs about an import of numpy.
"""

from egocp._lazy import lazy_exports

__version__ = "0.1.0"

__getattr__, __dir__, __all__ = lazy_exports(__name__, {"PoseCP": "egocp.pose_cp", "BoxCP": "egocp.conformal.box",
                                                      "OnlinePoseCP": "egocp.forecast.online_pose"})
__all__ = [*__all__, "__version__"]
