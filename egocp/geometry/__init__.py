"""SO(3)/SE(3) geometry in numpy float64: pose conventions, exp/log maps and scores.

Torch twins of the same functions (differentiable, any device) live in
:mod:`egocp.geometry.torch`.
"""

from egocp.geometry.align import ALIGN_METHODS, Alignment, align, alignment_hint
from egocp.geometry.scores import SCORE_KINDS, balanced_rotation_weight, euclidean_score, geodesic_score, radius_to_extent, score
from egocp.geometry.se3 import Poses, compose, relative_pose, se3_exp, se3_log, se3_power
from egocp.geometry.so3 import (
    canonical_quat_wxyz,
    hat,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
    rotation_angle,
    so3_exp,
    so3_log,
    vee,
)
from egocp.geometry.validation import ORTHONORMAL_TOL, QUAT_NORM_TOL

__all__ = [
    "Poses",
    "quat_wxyz_to_matrix",
    "matrix_to_quat_wxyz",
    "canonical_quat_wxyz",
    "hat",
    "vee",
    "so3_exp",
    "so3_log",
    "rotation_angle",
    "geodesic_score",
    "euclidean_score",
    "score",
    "radius_to_extent",
    "balanced_rotation_weight",
    "SCORE_KINDS",
    "relative_pose",
    "compose",
    "se3_log",
    "se3_exp",
    "se3_power",
    "align",
    "alignment_hint",
    "Alignment",
    "ALIGN_METHODS",
    "ORTHONORMAL_TOL",
    "QUAT_NORM_TOL",
]
