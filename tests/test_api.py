"""Every geometry and conformal name of the public API (docs/conventions.md, "Public names") exists, with a docstring."""

import inspect
import re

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


#: A dimension in a docstring: "shape (N, 3)", "(N,)", "(n, d)", "(T,)", "(3, 3)", "Poses, length N".
_SHAPE = re.compile(r"shape|length [A-Za-z]\b|\((?:[A-Za-z]|\d+)(?:, ?(?:[A-Za-z]|\d+|\*?\w+))*,?\)")
#: Words that say a parameter or result is an array.
_ARRAY = re.compile(r"array_like|ndarray|\bPoses\b|\barray\b")


def _array_entries(doc: str) -> list[str]:
    """The ``name : type`` lines of a numpydoc Parameters/Returns section whose type is an array."""
    out, section = [], None
    for line in doc.splitlines():
        if line.strip() in ("Parameters", "Returns", "Yields"):
            section = line.strip()
        elif section and re.match(r"^[A-Za-z_*][\w, *]* : ", line) and _ARRAY.search(line):
            out.append(line)
    return out


@pytest.mark.parametrize("module", [geometry, conformal, online])
def test_all_public_functions_document_their_shapes(module):
    undocumented = []
    for name in module.__all__:
        obj = getattr(module, name)
        if not inspect.isfunction(obj) or name in {"hat", "vee"}:
            continue
        doc = inspect.getdoc(obj) or ""
        assert doc, f"{module.__name__}.{name} has no docstring"
        # every array it takes or returns states its shape, on its own line or in its description
        entries = _array_entries(doc)
        if entries and not _SHAPE.search(doc):
            undocumented.append(f"{name}: {entries[0].strip()}")
    assert not undocumented, f"{module.__name__}: arrays without a shape: {undocumented}"


def test_the_shape_check_finds_an_array_without_its_shape():
    assert _array_entries("Parameters\n----------\nx : array_like\n    Values.\n") == ["x : array_like"]
    assert not _SHAPE.search("Parameters\n----------\nx : array_like\n    Values.\n")
    assert _SHAPE.search("x : array_like, shape (N,)") and _SHAPE.search("R : numpy.ndarray (N, 3, 3)")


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
