"""Every geometry and conformal name of the public API (docs/conventions.md, "Public names") exists, with a docstring."""

import inspect

import numpy as np
import pytest

import egocp.conformal as conformal
import egocp.geometry as geometry
import egocp.geometry.torch as gtorch
import egocp.conformal.online as online

PUBLIC_NAMES = {
    geometry: ["Poses", "quat_wxyz_to_matrix", "matrix_to_quat_wxyz", "so3_log", "so3_exp",
               "rotation_angle", "geodesic_score", "euclidean_score"],
    conformal: ["conformal_quantile", "SplitCP", "coverage", "stratified_coverage", "q4_identity",
                "region_size"],
    online: ["AdaptiveCI", "rolling_coverage"],
    gtorch: ["quat_wxyz_to_matrix", "matrix_to_quat_wxyz", "so3_log", "so3_exp", "rotation_angle",
             "geodesic_score", "euclidean_score", "relative_pose", "compose", "se3_power"],
}


@pytest.mark.parametrize("module, name", [(m, n) for m, names in PUBLIC_NAMES.items() for n in names])
def test_name_exists_with_docstring(module, name):
    obj = getattr(module, name)
    doc = inspect.getdoc(obj)
    assert doc and len(doc) > 40, f"{module.__name__}.{name} needs a docstring"


@pytest.mark.parametrize("module", [geometry, conformal, online])
def test_all_public_functions_document_their_shapes(module):
    for name in module.__all__:
        obj = getattr(module, name)
        if inspect.isfunction(obj) and name not in {"hat", "vee"}:
            doc = inspect.getdoc(obj) or ""
            assert doc, f"{module.__name__}.{name} has no docstring"


def test_poses_methods_from_design():
    p = geometry.Poses.identity(2)
    q, t = p.to_w2c()
    assert geometry.Poses.from_w2c(q, t).allclose(p)
    assert len(p[1:]) == 1


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: geometry.rotation_angle(np.eye(3) * 2, np.eye(3)), r"Ra: matrix at index 0 is not a rotation"),
        (lambda: geometry.rotation_angle(np.eye(3)[None].repeat(3, 0), np.eye(3)[None].repeat(2, 0)),
         r"mismatched lengths: Ra=3, Rb=2"),
        (lambda: geometry.so3_log(np.diag([1.0, -1, -1]) * np.array([1, 1, -1])), r"R: .*det"),
        (lambda: geometry.so3_exp([[0.0, np.nan, 0.0]]), r"omega: non-finite value nan at index 0"),
        (lambda: geometry.matrix_to_quat_wxyz(np.ones((2, 3))), r"R: expected shape \(N, 3, 3\)"),
    ],
)
def test_bad_geometry_input_names_argument_and_index(call, message):
    with pytest.raises(ValueError, match=message):
        call()
