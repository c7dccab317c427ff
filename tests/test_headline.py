"""The site's headline figure: coverage by calibration-edged step quartile, one threshold
against the best causal sigma, with intervals; and the front page that shows it."""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.headline import HEADLINE_COLUMNS, headline_table, quartile_edges


def regions_and_ranks(seed: int = 0, n: int = 4000):
    """One cell whose scores grow with the camera step: std-cp has one threshold, ``loglinear``
    a radius proportional to the step (so it covers fast frames as well as slow ones)."""
    rng = np.random.default_rng(seed)

    def rows(pid, m, fast=1.0):
        step = rng.lognormal(0.0, 0.5, m) * fast
        return pd.DataFrame({"participant": pid, "video": [f"{pid}_v{i // 500}" for i in range(m)],
                             "anchor": np.arange(m) % 500 * 2, "displacement": step,
                             "score_value": step * rng.exponential(size=m)})

    cal, test = rows("P", n), rows("Q", n, fast=1.3)
    q = np.quantile(cal.score_value, 0.9)
    qn = np.quantile(cal.score_value / cal.displacement, 0.9)
    cell = {"split": "cal-P", "predictor": "const-vel", "k": 10, "score": "geodesic"}
    parts = [cal.assign(**cell, method="std-cp", role="calibration", radius=np.nan, covered=pd.NA)]
    for method, radius in (("std-cp", np.full(n, q)), ("loglinear", qn * test.displacement.to_numpy())):
        parts.append(test.assign(**cell, method=method, role="test", radius=radius,
                                 covered=test.score_value.to_numpy() <= radius))
    regions = pd.concat(parts, ignore_index=True)
    ranks = pd.DataFrame({"split": "cal-P", "predictor": "const-vel", "k": 10, "method": ["speed", "loglinear"],
                          "best_causal": "loglinear"})
    return regions, ranks, cal


def test_the_headline_sets_one_threshold_against_the_best_causal_sigma_by_calibration_quartile():
    regions, ranks, cal = regions_and_ranks()
    table = headline_table(regions, ranks)
    assert list(table.columns) == list(HEADLINE_COLUMNS)
    assert set(table.method) == {"std-cp", "loglinear"} and len(table) == 8
    edges = quartile_edges(cal.displacement)
    np.testing.assert_allclose(table[table.quartile > 1].lower_edge.unique(), edges)
    test = regions[(regions.role == "test") & (regions.method == "std-cp")]
    # calibration edges: the test participant moves faster, so its top quartile holds more than a quarter
    q4 = table[(table.quartile == 4) & (table.method == "std-cp")].iloc[0]
    assert q4.n == int((test.displacement > edges[2]).sum()) > len(test) / 4
    one, best = (table[(table.quartile == 4) & (table.method == m)].iloc[0] for m in ("std-cp", "loglinear"))
    assert one.coverage_hi < 0.9 < best.coverage_hi and best.coverage > one.coverage + 0.05
    assert ((table.coverage_lo <= table.coverage) & (table.coverage <= table.coverage_hi)).all()


def test_the_front_page_opens_with_the_headline_figure_and_its_numbers(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from egocp.study.pages import overview, overview_text

    regions, ranks, _ = regions_and_ranks()
    table = headline_table(regions, ranks)
    fig = overview.headline_figure(table, 0.1, "test data")
    assert len(fig.axes) == 1 and "cal-P, k = 10" in fig.axes[0].get_title()
    md = overview_text.headline_markdown(table, tmp_path / "paper" / "figures" / "index_headline.png", 0.1, tmp_path)
    assert md.startswith("![") and "](paper/figures/index_headline.png)" in md
    q4 = table[table.quartile == 4].set_index("method").coverage
    assert f"{q4['std-cp']:.3f}" in md and f"{q4['loglinear']:.3f}" in md and "`loglinear`" in md
    assert overview_text.headline_markdown(table.iloc[:0], "x.png", 0.1) == ""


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
