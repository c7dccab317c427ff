"""Hypothesis strategies for rotations and poses."""

import numpy as np
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

unit_axes = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: 1e-3 < np.linalg.norm(v))


@st.composite
def rotations(draw):
    """Uniform random rotations, plus rotations very close to 0 and to pi."""
    kind = draw(st.sampled_from(["uniform", "near0", "nearpi", "exactpi"]))
    if kind == "uniform":
        seed = draw(st.integers(0, 2**32 - 1))
        return Rotation.random(random_state=seed).as_matrix()
    axis = np.array(draw(unit_axes))
    axis /= np.linalg.norm(axis)
    if kind == "near0":
        angle = 10.0 ** draw(st.floats(-12, -2))
    elif kind == "nearpi":
        angle = np.pi - 10.0 ** draw(st.floats(-12, -2))
    else:
        angle = np.pi
    return Rotation.from_rotvec(angle * axis).as_matrix()
