"""A method is one class: a method registered in a module of its own, after everything was
imported, is in Table 3, the sigma-rank tables and the LaTeX Table 3 without any other edit;
and the method table of docs/study.md is the registry's."""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from egocp.study.methods import METHODS, method_names, unregister

STUDY_DOC = Path(__file__).resolve().parents[1] / "docs" / "study.md"

#: A new method, as a user would write it in a module of their own.
NEW_METHOD = '''
import numpy as np

from egocp.study.methods import NormalizedCP, register


@register
class RotationSpeedCP(NormalizedCP):
    """Normalized CP with the last step's rotation speed as sigma (floored), untrained."""

    name, inputs = "rotation-speed", "one causal feature: the last step's rotation speed"
    label = "normalized CP, sigma = the camera's rotation speed over the last step"
    tex = r"Rotation speed $\\sigma$"
    causal, learned = True, False

    def sigma(self, rows):
        from egocp.difficulty import FEATURE_NAMES

        return np.maximum(rows.feat[:, FEATURE_NAMES.index("rot_vel")], 1e-6)
'''


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from egocp.data import load_epic_fields, make_synthetic
    from egocp.difficulty import TrainConfig, fit_difficulty_models, get_backbone
    from egocp.predictors import predict_dataset

    root = tmp_path_factory.mktemp("registry")
    make_synthetic(root, participants=["P01", "P06", "P07"], frames=600, render=False, progress=False)
    data = load_epic_fields(root)
    preds = {"const-vel": predict_dataset(data, "const-vel", ks=[10], cache_dir=None, workers=1, progress=False)}
    backbone = get_backbone("image-stats", progress=False)
    fast = TrainConfig(hidden=(8,), max_epochs=5, patience=2, batch_size=512)
    models = fit_difficulty_models(data["P01"], backbone, stage1_stride=10, stage1_config=fast, bridge_config=fast,
                                   leaky_ks=(10,), quantile_level=None)
    return data, preds, backbone, models


@pytest.fixture
def new_method(tmp_path):
    """The module of :data:`NEW_METHOD`, imported from a temporary folder; unregistered after."""
    (tmp_path / "egocp_new_method.py").write_text(NEW_METHOD, encoding="utf-8")
    sys.path.insert(0, str(tmp_path))
    try:
        yield importlib.import_module("egocp_new_method").RotationSpeedCP
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("egocp_new_method", None)
        if "rotation-speed" in METHODS:
            unregister("rotation-speed")


def test_a_method_registered_in_its_own_module_is_in_table3_the_ranks_and_the_latex(study, new_method, tmp_path):
    from egocp.study import methods
    from egocp.study.pages.adaptive_summary import sigma_ranks
    from egocp.study.report.paper_tables import table3_latex
    from egocp.study.tables.adaptive import adaptive_study
    from egocp.study.uncertainty import sigma_rank_table

    data, preds, backbone, models = study
    assert "rotation-speed" in methods.ADAPTIVE_METHODS and "rotation-speed" in methods.CAUSAL_METHODS
    splits = {"cal-P06": ("P06", ("P07",))}
    table, regions = adaptive_study(data, preds, models, backbone, splits=splits, ks=[10], stage1_stride=10,
                                    progress=False)
    assert list(table.method) == [m for m in method_names() if m not in ("pooled", "quantile")]   # no pooled rows
    assert list(table.method)[-1] == "rotation-speed"
    row = table.set_index("method").loc["rotation-speed"]
    assert 0 <= row.coverage <= 1 and row.n_test > 0 and row.note == ""
    ranks = sigma_rank_table(regions, n_resamples=50)
    assert "rotation-speed" in set(ranks.method)
    shown = sigma_ranks(ranks, ("cal-P06", "const-vel", 10))
    assert list(shown["sigma from"])[-1] == "rotation-speed"      # last in rank order too
    tex = table3_latex(table, tmp_path / "t3.tex", "Adaptive.", "tab:t3", splits, ["const-vel"], [10]).read_text()
    assert r"Rotation speed $\sigma$" in tex


def documented_methods() -> list:
    """The rows of docs/study.md's method table: ``(name, label, kind, causal, learned, ranked)``."""
    lines = STUDY_DOC.read_text(encoding="utf-8").splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("| method | what it is |"))
    rows = []
    for ln in lines[head + 2:]:
        if not ln.startswith("|"):
            break
        cells = [c.strip() for c in ln.strip("|").split("|")]
        name = re.fullmatch(r"`([^`]+)`", cells[0])
        assert name, f"docs/study.md method table: {ln!r} does not start with a `name`"
        rows.append((name.group(1), cells[1], cells[2], *(c == "yes" for c in cells[3:6])))
    return rows


def test_the_documented_method_table_is_the_registry():
    rows = documented_methods()
    assert [r[0] for r in rows] == list(method_names())
    for name, label, kind, causal, learned, ranked in rows:
        cls = METHODS[name]
        assert (label, kind, causal, learned, ranked) == (cls.label, cls.kind, cls.causal, cls.learned, cls.ranked), name


def test_the_displacement_mondrian_has_rows_within_and_across_participants(study):
    """A causal method with no sigma: a row of Table 3 (across participants), of the transfer
    checks and of the second halves (within participants, against the oracle calibration), its
    quartile edges those of the calibration frames' displacement."""
    from egocp.conformal import fit_bin_edges
    from egocp.study.halves import second_half_table
    from egocp.study.tables.adaptive import adaptive_study
    from egocp.study.transfer import transfer_table

    data, preds, backbone, models = study
    assert "mondrian-displacement" in method_names(causal=True, learned=False, ranked=False)
    methods = ("std-cp", "mondrian", "mondrian-displacement", "oracle-calibration")
    splits = {"cal-P06": ("P06", ("P07",))}
    table, regions = adaptive_study(data, preds, models, backbone, splits=splits, ks=[10], methods=methods,
                                    progress=False)
    row = table.set_index("method").loc["mondrian-displacement"]
    assert 0 < row.coverage <= 1 and row.mondrian_bins == 4 and row.note == ""
    mine = regions[regions.method == "mondrian-displacement"]
    cal = mine[mine.role == "calibration"]
    assert len(cal) == row.n_cal and cal.sigma.isna().all()
    edges = fit_bin_edges(cal.displacement.to_numpy(), 4)
    test = mine[mine.role == "test"]
    radius = test.groupby(np.searchsorted(edges, test.displacement.to_numpy()))["radius"].nunique()
    assert (radius == 1).all() and len(radius) == 4                  # one threshold per calibration-edged quartile
    checks = transfer_table(regions.assign(split="cal-P06", predictor="const-vel", k=10))
    assert "mondrian-displacement" in set(checks.method)
    assert np.isfinite(checks.set_index("method").loc["mondrian-displacement", ["q1", "q4"]].astype(float)).all()
    halves = second_half_table(regions.assign(split="cal-P06", predictor="const-vel", k=10))
    assert "mondrian-displacement" in set(halves.method)
