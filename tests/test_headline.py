"""The recommended method (one calibration-only rule), the headline's three methods on four
calibration-edged displacement quartiles plus overall, and the transfer checks' same pick."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.conformal import SplitCP, assign_bins, fit_bin_edges
from egocp.study.headline import ACROSS, HEADLINE_COLUMNS, MONDRIAN, ROLES, WITHIN, headline_table, quartile_edges
from egocp.study.methods import (METHODS, AdaptiveMethod, candidate_methods, method_names, recommended_method,
                                 recommended_methods, register, unregister)


def _rows(rng, pid, m, fast=1.0):
    step = rng.lognormal(0.0, 0.5, m) * fast
    return pd.DataFrame({"participant": pid, "video": [f"{pid}_v{i // 500}" for i in range(m)],
                         "anchor": np.arange(m) % 500 * 2, "displacement": step,
                         "score_value": step * rng.exponential(size=m)})


def _cell(rng, split, k, n, sigmas):
    """One cell's regions: std-cp, normalized methods with sigma ``sigmas[m](rows)`` and the
    displacement Mondrian, each calibrated with split CP on the calibration rows."""
    cal, test = _rows(rng, "P", n), _rows(rng, "Q", n, fast=1.3)
    cell = {"split": split, "predictor": "const-vel", "k": k, "score": "geodesic"}
    parts = []

    def add(method, cal_sigma, radius):
        parts.append(cal.assign(**cell, method=method, role="calibration", sigma=cal_sigma, radius=np.nan,
                                radius_deg=np.nan, radius_trans=np.nan, covered=pd.NA))
        sig = np.nan if cal_sigma is np.nan else sigmas[method](test)
        parts.append(test.assign(**cell, method=method, role="test", sigma=sig, radius=radius,
                                 radius_deg=np.minimum(radius, 180.0), radius_trans=radius,
                                 covered=test.score_value.to_numpy() <= radius))

    add("std-cp", np.nan, SplitCP(0.1).calibrate(cal.score_value.to_numpy()).threshold(n=len(test)))
    for method, of in sigmas.items():
        cp = SplitCP(0.1).calibrate(cal.score_value.to_numpy(), sigma=of(cal))
        add(method, of(cal), cp.threshold(sigma=of(test)))
    edges = fit_bin_edges(cal.displacement.to_numpy(), 4)
    cp = SplitCP(0.1).calibrate(cal.score_value.to_numpy(), bins=assign_bins(cal.displacement.to_numpy(), edges))
    add(MONDRIAN, np.nan, cp.threshold(bins=assign_bins(test.displacement.to_numpy(), edges)))
    return pd.concat(parts, ignore_index=True), cal


def _regions(seed: int = 0, n: int = 2000):
    """Two cells: in cal-P ``loglinear``'s sigma is the step (ranks the calibration scores
    best), ``speed``'s a noisy step; in cal-R the other way round."""
    rng = np.random.default_rng(seed)
    noisy = rng.lognormal(0.0, 1.0, n)

    def good(rows):
        return rows.displacement.to_numpy()

    def bad(rows):
        return rows.displacement.to_numpy() * noisy[: len(rows)]

    a, cal = _cell(rng, "cal-P", 10, n, {"speed": bad, "loglinear": good})
    b, _ = _cell(rng, "cal-R", 10, n, {"speed": good, "loglinear": bad})
    return pd.concat([a, b], ignore_index=True), cal


@pytest.fixture(scope="module")
def regions():
    return _regions()[0]


@pytest.fixture(scope="module")
def headline(regions):
    return headline_table(regions, n_resamples=60)


def test_the_rule_picks_the_best_calibration_rank_with_ties_to_the_rank_order():
    assert recommended_method({"speed": 0.4, "loglinear": 0.6, "knn": 0.5}) == "loglinear"
    assert recommended_method({"loglinear": 0.5, "speed": 0.5}) == "speed"            # a tie: speed ranks first
    assert recommended_method({"loglinear": np.nan, "speed": 0.1}) == "speed"
    assert recommended_method({"std-cp": 0.9, "leaky-loglinear": 0.99}) is None     # no causal sigma among them


def test_the_rule_picks_only_causal_sigmas_by_the_registry_flags():
    flagged = [m for m in method_names(causal=True, ranked=True) if not METHODS[m].sigma_from_calibration]
    assert set(candidate_methods()) == set(flagged) and "speed" in flagged
    assert not {"leaky", "leaky-loglinear", "oracle", "stage1", "conditional"} & set(candidate_methods())
    every = {m: 0.1 for m in METHODS}
    assert recommended_method({**every, "oracle": 1.0, "leaky": 0.99, "conditional": 0.98}) == "speed"

    @register
    class _Clairvoyant(AdaptiveMethod):
        name, label, tex, kind, causal, ranked = "test-clairvoyant", "sees the outcome", "C", "ablation", False, True

    @register
    class _Causal(AdaptiveMethod):
        name, label, tex, causal, ranked = "test-causal", "a new causal sigma", "N", True, True

    try:
        assert recommended_method({**every, "test-clairvoyant": 1.0}) == "speed"     # not causal: never picked
        assert recommended_method({**every, "test-causal": 0.5}) == "test-causal"    # registered: a candidate
    finally:
        unregister("test-clairvoyant")
        unregister("test-causal")


def test_the_rule_reads_calibration_rows_only(regions):
    picks = recommended_methods(regions).set_index("split")["method"]
    assert picks.to_dict() == {"cal-P": "loglinear", "cal-R": "speed"}
    rng = np.random.default_rng(5)
    shuffled = regions.copy()
    test = shuffled.role == "test"
    shuffled.loc[test, "score_value"] = rng.permutation(shuffled.loc[test, "score_value"].to_numpy()) * 7.0
    assert recommended_methods(shuffled).set_index("split")["method"].equals(picks)
    swapped = regions.copy()                          # calibration sigmas swapped: the pick follows them
    cal = (swapped.role == "calibration") & (swapped.split == "cal-P")
    sp, ll = cal & (swapped.method == "speed"), cal & (swapped.method == "loglinear")
    swapped.loc[sp, "sigma"], swapped.loc[ll, "sigma"] = (swapped.loc[ll, "sigma"].to_numpy(),
                                                          swapped.loc[sp, "sigma"].to_numpy())
    assert recommended_methods(swapped).set_index("split")["method"]["cal-P"] == "speed"


def test_the_headline_has_four_quartiles_and_overall_for_each_of_three_methods_in_every_cell(regions, headline):
    assert list(headline.columns) == list(HEADLINE_COLUMNS)
    assert set(headline.calibration) == {ACROSS, WITHIN}
    for (split, calibration), d in headline.groupby(["split", "calibration"]):
        assert len(d) == 12 and set(d.role) == set(ROLES)                 # three methods x four quartiles
    across = headline[headline.calibration == ACROSS]
    for split, chosen in (("cal-P", "loglinear"), ("cal-R", "speed")):
        d = across[across.split == split]
        assert dict(zip(d.method, d.role)) == dict(zip(("std-cp", chosen, MONDRIAN), ROLES))
        assert all(sorted(g.quartile) == [1, 2, 3, 4] for _, g in d.groupby("method"))
        assert d.groupby("method").overall.nunique().eq(1).all() and d.overall.notna().all()
        assert d.groupby("method").n.sum().eq(d.groupby("method").n_test.first()).all()
    assert headline.interval.str.startswith("calibration and test resampled").all()
    assert ((headline.coverage_lo <= headline.coverage + 1e-12) & (headline.coverage <= headline.coverage_hi + 1e-12)).all()
    assert ((headline.overall_lo <= headline.overall) & (headline.overall <= headline.overall_hi)).all()
    assert (headline.radius > 0).all() and (headline.overall_radius_deg <= 180).all()
    # the numbers are the stored regions' own: coverage per calibration-edged quartile and overall
    cell = regions[(regions.split == "cal-P") & (regions.role == "test")]
    cal = regions[(regions.split == "cal-P") & (regions.role == "calibration") & (regions.method == "std-cp")]
    edges = quartile_edges(cal.displacement)
    for method, g in cell.groupby("method"):
        q = 1 + np.searchsorted(edges, g.displacement.to_numpy(), side="left")
        mine = across[(across.split == "cal-P") & (across.method == method)].set_index("quartile")
        if method == "speed":                   # not picked in this cell: not in its headline
            assert mine.empty
            continue
        assert mine.overall.iloc[0] == pytest.approx(g.covered.astype(bool).mean())
        for i in range(1, 5):
            assert mine.loc[i, "coverage"] == pytest.approx(g.covered.astype(bool)[q == i].mean())
            assert mine.loc[i, "n"] == (q == i).sum()
    # the slow quartile of one threshold over-covers, the fast one under-covers: the table shows both
    std = across[(across.split == "cal-P") & (across.method == "std-cp")].set_index("quartile")
    assert std.loc[1, "coverage"] > 0.95 > 0.85 > std.loc[4, "coverage"]
    # within participants: the test participant's own first half calibrates its second half
    within = headline[(headline.calibration == WITHIN) & (headline.split == "cal-P")]
    test = regions[(regions.split == "cal-P") & (regions.role == "test") & (regions.method == "std-cp")]
    assert (within.n_test < len(test) / 2 + 1).all() and within.overall.between(0.8, 1.0).all()


def test_the_transfer_checks_use_the_headline_pick(regions, headline):
    from egocp.study.transfer import best_causal, transfer_table

    checks = transfer_table(regions)
    best = best_causal(checks).set_index("split")["method"]
    picked = headline[(headline.role == "recommended causal sigma")
                      & (headline.calibration == ACROSS)].groupby("split").method.first()
    assert best.to_dict() == picked.to_dict() == {"cal-P": "loglinear", "cal-R": "speed"}
    # the transfer quartiles are the calibration-edged displacement quartiles of the headline
    for r in checks[checks.split == "cal-P"].itertuples():
        mine = headline[(headline.split == "cal-P") & (headline.method == r.method)
                        & (headline.calibration == ACROSS)].set_index("quartile")
        if len(mine):
            assert [r.q1, r.q2, r.q3, r.q4] == pytest.approx(mine.coverage.tolist())


def test_the_front_page_shows_every_cell_quartile_and_the_overall_coverage(headline, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from egocp.study.pages import overview, overview_text

    fig = overview.headline_figure(headline, 0.1, "test data")
    assert len(fig.axes) == 4 and f"cal-P, k = 10, {WITHIN}" in {a.get_title() for a in fig.axes}
    md = overview_text.headline_markdown(headline, tmp_path / "paper" / "figures" / "index_headline.png", 0.1, tmp_path)
    assert md.startswith("![") and "](paper/figures/index_headline.png)" in md
    assert f"cal-P k = 10 ({ACROSS}): `loglinear`" in md and f"cal-R k = 10 ({ACROSS}): `speed`" in md
    frame = overview.headline_frame(headline)
    assert len(frame) == 12 and all(f"| {r.Q4} | {r.all} |" in md for r in frame.itertuples())
    assert overview_text.headline_markdown(headline.iloc[:0], "x.png", 0.1) == ""


def test_the_paper_headline_table_has_every_row(headline, tmp_path):
    from egocp.study.report.headline_latex import headline_latex, headline_latex_frame

    frame = headline_latex_frame(headline)
    assert len(frame) == 12 and list(frame.columns) == ["Q1", "Q2", "Q3", "Q4", "All", "Radius"]
    text = headline_latex(headline, tmp_path / "t.tex").read_text()
    assert "tab:headline" in text and "recommended: loglinear" in text
    assert "not computed" in headline_latex(None, tmp_path / "n.tex").read_text()


def test_the_static_site_embeds_the_images_the_front_page_links(tmp_path):
    import base64

    from egocp.study.run.static_site import build_static_site

    (tmp_path / "results" / "notebooks").mkdir(parents=True)
    (tmp_path / "paper" / "figures").mkdir(parents=True)
    (tmp_path / "paper" / "figures" / "index_headline.png").write_bytes(b"\x89PNG fake")
    (tmp_path / "results" / "site_headline.md").write_text("![the headline](paper/figures/index_headline.png)\n")
    (tmp_path / "index.qmd").write_text("---\ntitle: t\n---\n\n{{< include results/site_headline.md >}}\n")
    (tmp_path / "_quarto.yml").write_text("project:\n  type: website\n  render: [index.qmd]\n"
                                          "website:\n  title: t\n  navbar:\n    left: []\n")
    pages = build_static_site(tmp_path, tmp_path / "_site")
    text = pages[0].read_text()
    data = text.split('src="data:image/png;base64,', 1)[1].split('"', 1)[0]
    assert base64.b64decode(data) == b"\x89PNG fake" and "paper/figures/index_headline.png" not in text
