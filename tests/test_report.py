"""egocp.study.report (files, latex, paper_tables) and egocp.study.labels: LaTeX escaping, table
layouts, atomic writes, figures, predictor labels."""

import re
import shutil
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from egocp.study.labels import predictor_label
from egocp.study.report import files, latex, paper_tables
from egocp._io import atomic_write

PIDS = [f"P{i:02d}" for i in range(1, 13)]


def _gap_df(pids=PIDS, predictors=("const-vel", "monodepth2"), ks=(10, 20, 30), seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for pid in reversed(pids):  # the table must reorder them
        for name in predictors:
            for k in ks:
                rows.append({"participant": pid, "predictor": name,
                             "backend": "monodepth2-simulated-depth" if name == "monodepth2" else name,
                             "k": k, "n_cal": 1000 + k, "n_test": 1001 + k,
                             "n_fallback": 50 if name == "monodepth2" else 0,
                             "coverage": rng.uniform(0.85, 0.95), "q4_own": rng.uniform(0.3, 0.8)})
    return pd.DataFrame(rows)


def _summary_df(predictors=("const-vel", "lightglue"), ks=(10, 20)):
    rows = []
    for name in predictors:
        for k in ks:
            for score in ("vector", "geodesic", "chordal"):
                rows.append({"predictor": name, "k": k, "score": score, "n_cal": 500, "n_test": 990,
                             "coverage": 0.9, "q4_own": 0.6,
                             "overlap_with_geodesic": 1.0 if score == "geodesic" else 0.5})
    return pd.DataFrame(rows)


def _body(tex: str) -> list[str]:
    """Rows between the header \\midrule and \\bottomrule, without rules."""
    lines = tex.splitlines()
    start = lines.index(r"\midrule") + 1
    end = lines.index(r"\bottomrule")
    return [ln for ln in lines[start:end] if ln != r"\midrule"]


# -- escaping --------------------------------------------------------------------------------

def test_escape_special_characters():
    assert latex.latex_escape("q4_own") == r"q4\_own"
    assert latex.latex_escape("50% & more") == r"50\% \& more"
    assert latex.latex_escape("#1 {a} ~ ^ \\") == (r"\#1 \{a\} \textasciitilde{} "
                                                     r"\textasciicircum{} \textbackslash{}")
    assert latex.latex_escape(10) == "10"


def test_escape_keeps_math_but_not_a_lone_dollar():
    assert latex.latex_escape("$k=10$ and n_test") == r"$k=10$ and n\_test"
    assert latex.latex_escape(r"$\alpha$ = 10%") == r"$\alpha$ = 10\%"
    assert latex.latex_escape("costs $5_a") == r"costs \$5\_a"


def test_latex_table_escapes_cells_headers_index_and_caption(tmp_path):
    df = pd.DataFrame({"q4_own": [0.61234, np.nan], "note": ["P_01 & co", "100%"], "n": [3, 4]},
                      index=pd.Index(["a_b", "c"], name="split_name"))
    path = latex.latex_table(df, tmp_path / "t.tex", caption="Q4_own at 90% & more", label="tab:x")
    tex = path.read_text()
    assert r"\caption{Q4\_own at 90\% \& more}" in tex
    assert r"\label{tab:x}" in tex
    assert r"split\_name & q4\_own & note & n \\" in tex
    assert _body(tex) == [r"a\_b & 0.612 & P\_01 \& co & 3 \\", r"c & -- & 100\% & 4 \\"]
    assert r"\begin{tabular}{lrrr}" in tex
    assert all(k in tex for k in (r"\toprule", r"\midrule", r"\bottomrule"))
    # every unescaped special character has been escaped
    bare = re.sub(r"\\[&%_#{}$]", "", tex)
    body_text = "\n".join(_body(bare))
    assert "_" not in body_text and "%" not in body_text
    assert body_text.count("&") == 2 * 3   # only the column separators remain


def test_latex_table_without_index_and_custom_format(tmp_path):
    df = pd.DataFrame({"a": [1.0, 2.5], "b": ["x", "y"]})
    tex = latex.latex_table(df, tmp_path / "t.tex", "c", "tab:c", column_format="cl",
                            float_format="%.1f").read_text()
    assert r"\begin{tabular}{cl}" in tex
    assert _body(tex) == [r"1.0 & x \\", r"2.5 & y \\"]


def test_grouped_headers_get_multicolumn_and_cmidrule(tmp_path):
    cols = pd.MultiIndex.from_tuples([("$k=10$", "A"), ("$k=10$", "B"), ("$k=20$", "A"), ("$k=20$", "B")])
    df = pd.DataFrame(np.ones((2, 4)), index=pd.Index(["P01", "P02"], name="P"), columns=cols)
    tex = latex.latex_table(df, tmp_path / "t.tex", "c", "tab:c").read_text()
    assert r" & \multicolumn{2}{c}{$k=10$} & \multicolumn{2}{c}{$k=20$} \\" in tex
    assert r"\cmidrule(lr){2-3} \cmidrule(lr){4-5}" in tex
    assert r"P & A & B & A & B \\" in tex


# -- the study tables ------------------------------------------------------------------------

def test_table1_frame_shape_order_and_mean():
    gap = _gap_df()
    t = paper_tables.table1_frame(gap)
    assert t.shape == (13, 6)
    assert list(t.index) == PIDS + ["Mean"]
    assert list(t.columns) == [(k, p) for k in (10, 20, 30) for p in ("const-vel", "monodepth2")]
    np.testing.assert_allclose(t.loc["Mean"].to_numpy(), t.loc[PIDS].mean().to_numpy())
    row = gap[(gap.participant == "P07") & (gap.predictor == "monodepth2") & (gap.k == 20)]
    assert t.loc["P07", (20, "monodepth2")] == row.q4_own.item()


def test_table1_frame_refuses_duplicates_and_missing_columns():
    gap = _gap_df()
    with pytest.raises(ValueError, match="more than one row"):
        paper_tables.table1_frame(pd.concat([gap, gap.iloc[:1]]))
    with pytest.raises(ValueError, match="missing columns"):
        paper_tables.table1_frame(gap.drop(columns="q4_own"))


def test_table1_latex_layout_and_caption(tmp_path):
    gap = _gap_df()
    tex = paper_tables.table1_latex(gap, tmp_path / "sub" / "table1.tex",
                                    caption="Own caption with q4_own.").read_text()
    body = _body(tex)
    assert len(body) == 13
    assert [ln.split(" & ")[0] for ln in body] == PIDS + ["Mean"]
    assert all(len(ln.split(" & ")) == 1 + 6 for ln in body)
    lines = tex.splitlines()
    assert lines[lines.index(r"\bottomrule") - 2] == r"\midrule"   # a rule above the Mean row
    assert r"\multicolumn{2}{c}{$k=10$}" in tex
    assert r"P & Const-vel & MonoDepth2 (simulated depth) & Const-vel" in tex   # the stand-in is named
    caption = next(ln for ln in lines if ln.startswith(r"\caption{"))
    assert caption.startswith(r"\caption{Own caption with q4\_own.")
    assert "monodepth2-simulated-depth" in caption and "Const-vel = const-vel" in caption
    assert "1010--1030 calibration" in caption and "1011--1031 test" in caption
    assert r"MonoDepth2 2.4\%" in caption   # 50 fallbacks in 2021..2061 anchors (2.45%)


def test_table1_with_a_subset_of_participants(tmp_path):
    gap = _gap_df(pids=["P01", "P07", "P10"], predictors=("const-vel",), ks=(10, 20))
    t = paper_tables.table1_frame(gap)
    assert t.shape == (4, 2)
    assert len(_body(paper_tables.table1_latex(gap, tmp_path / "t.tex").read_text())) == 4


def test_table2_frame_and_latex(tmp_path):
    summary = _summary_df()
    t = paper_tables.table2_frame(summary)
    assert t.shape == (6, 6)
    assert list(t.index) == [(p, s) for p in ("const-vel", "lightglue") for s in ("geodesic", "chordal", "vector")]
    assert list(t.columns)[:3] == [(10, "coverage"), (10, "q4_own"), (10, "overlap_with_geodesic")]
    tex = paper_tables.table2_latex(summary, tmp_path / "t2.tex").read_text()
    body = _body(tex)
    assert len(body) == 6
    assert body[0].startswith("Const-vel & Geodesic & 0.900 & 0.600 & 1.000")
    assert body[1].startswith(" & Chordal &")          # repeated predictor left blank
    assert "Raw vector" in body[2]
    assert r"Predictor & Score & Cov. & Q4 & Overlap" in tex
    assert "Calibration 500--500 and test 990--990" in tex


# -- atomic writes ---------------------------------------------------------------------------

def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    dest = tmp_path / "table.tex"
    dest.write_text("old complete table")

    def broken(tmp):
        tmp.write_text("half a tab")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(dest, broken)
    assert dest.read_text() == "old complete table"
    assert [p.name for p in tmp_path.iterdir()] == ["table.tex"]


def test_latex_table_replaces_an_existing_file_atomically(tmp_path, monkeypatch):
    dest = tmp_path / "t.tex"
    dest.write_text("old")
    calls = []
    import egocp._io as io_module

    real_replace = io_module.os.replace

    def spy(src, dst):
        calls.append((src, dst))
        assert open(src).read().endswith("\\end{table}\n")   # complete before the rename
        assert dest.read_text() == "old"
        real_replace(src, dst)

    monkeypatch.setattr(io_module.os, "replace", spy)
    latex.latex_table(pd.DataFrame({"a": [1.0]}), dest, "c", "tab:c")
    assert len(calls) == 1 and str(calls[0][1]) == str(dest)
    assert dest.read_text().startswith(r"\begin{table}")
    assert [p.name for p in tmp_path.iterdir()] == ["t.tex"]


def test_write_csv_roundtrip(tmp_path):
    df = _gap_df(pids=["P01"], predictors=("const-vel",), ks=(10,))
    path = files.write_csv(df, tmp_path / "r" / "gap.csv")
    pd.testing.assert_frame_equal(pd.read_csv(path), df)


def test_save_figure_png_and_pdf(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    out = files.save_figure(fig, tmp_path / "figs" / "line.png")
    plt.close(fig)
    assert [p.name for p in out] == ["line.png", "line.pdf"]
    assert out[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out[1].read_bytes()[:5] == b"%PDF-"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["line.pdf", "line.png"]


def test_save_figure_failure_leaves_nothing(tmp_path, monkeypatch):
    fig, _ = plt.subplots()

    def boom(*a, **k):
        raise OSError("no space")

    monkeypatch.setattr(fig, "savefig", boom)
    with pytest.raises(OSError):
        files.save_figure(fig, tmp_path / "f")
    plt.close(fig)
    assert list(tmp_path.iterdir()) == []


# -- compiling -------------------------------------------------------------------------------

def test_tables_compile_with_latex(tmp_path):
    engine = shutil.which("latexmk") or shutil.which("pdflatex")
    if engine is None:
        pytest.skip("neither latexmk nor pdflatex is on PATH: the LaTeX compile check needs a TeX installation")
    paper_tables.table1_latex(_gap_df(), tmp_path / "table1.tex")
    paper_tables.table2_latex(_summary_df(), tmp_path / "table2.tex")
    latex.latex_table(pd.DataFrame({"odd_name": ["a & b", "50%"]}), tmp_path / "table3.tex",
                      "Special # characters_ & 10%", "tab:odd")
    (tmp_path / "doc.tex").write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\usepackage{adjustbox}\n\\begin{document}\n"
        "\\input{table1}\n\\input{table2}\n\\input{table3}\n\\end{document}\n")
    if engine.endswith("latexmk"):
        cmd = [engine, "-pdf", "-interaction=nonstopmode", "-halt-on-error", "doc.tex"]
    else:
        cmd = [engine, "-interaction=nonstopmode", "-halt-on-error", "doc.tex"]
    run = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-3000:]
    assert (tmp_path / "doc.pdf").is_file()


def test_table3_lays_out_splits_predictors_and_methods_and_counts_infinite_cells(tmp_path):
    splits = {"cal-P06": ("P06", ("P07", "P08")), "cal-P10": ("P10", ("P06",))}
    rows = []
    for split in splits:
        for pred in ("const-vel", "lightglue"):
            for k in (10, 30):
                for method in ("std-cp", "bridge"):
                    inf = pred == "lightglue" and k == 30
                    rows.append({"split": split, "predictor": pred, "k": k, "method": method, "n_cal": 5 if inf else 40,
                                 "n_test": 80, "coverage": 1.0 if inf else 0.9, "q4_own": 0.6, "q4_sigma": 0.8,
                                 "fallback_rate": 0.1 if pred == "lightglue" else 0.0,
                                 "note": "infinite threshold: 5 calibration scores are too few" if inf else ""})
    df = pd.DataFrame(rows)
    frame = paper_tables.table3_frame(df, splits, ["const-vel", "lightglue"], [10, 30], ["std-cp", "bridge"])
    assert frame.shape == (2 * 2 * 2, 2 * 3)
    assert list(frame.index[:2]) == [("cal-P06", "const-vel", "std-cp"), ("cal-P06", "const-vel", "bridge")]
    path = paper_tables.table3_latex(df, tmp_path / "t3.tex", "Adaptive CP.", "tab:t3", splits,
                                     ["const-vel", "lightglue"], [10, 30], ["std-cp", "bridge"])
    tex = path.read_text()
    assert "cal P06 (test P07+P08): 5--40 calibration" in tex
    assert "the 4 of 16 cells that have an infinite threshold" in tex and "vacuous" in tex
    assert "1.000" not in tex                         # the vacuous cells print "--", the rest 0.9 etc.
    assert r"fell back to const-vel: LightGlue 10.0\%" in tex and "Const-vel 0" not in tex
    assert tex.count(r"\midrule") >= 4 and "Std CP" in tex and r"Q4 $\sigma$" in tex


def test_table1_prints_a_vacuous_cell_as_a_dash_and_says_why(tmp_path):
    rows = [{"participant": p, "predictor": "lightglue", "backend": "lightglue-aliked", "k": 10, "n_cal": 5 if p == "P02"
             else 40, "n_test": 40, "n_fallback": 2, "coverage": 1.0 if p == "P02" else 0.9,
             "q4_own": 1.0 if p == "P02" else 0.6, "q4_displacement": 0.7,
             "note": "infinite threshold: 5 calibration scores are too few" if p == "P02" else ""}
            for p in ("P01", "P02")]
    tex = paper_tables.table1_latex(pd.DataFrame(rows), tmp_path / "t1.tex").read_text()
    body = tex[tex.index(r"\midrule"): tex.index(r"\bottomrule")]
    p02 = next(line for line in body.splitlines() if line.strip().startswith("P02"))
    assert "--" in p02 and "1.000" not in p02
    assert "the 1 of 2 cells whose threshold is infinite" in tex


def test_a_stand_in_backend_is_named_in_the_predictor_label(tmp_path):
    assert predictor_label("monodepth2", ["monodepth2-simulated-depth"]) == "MonoDepth2 (simulated depth)"
    assert predictor_label("monodepth2", ["monodepth2-network"]) == "MonoDepth2"
    assert predictor_label("lightglue", ["lightglue-aliked"]) == "LightGlue"
    rows = [{"participant": "P01", "predictor": p, "backend": b, "k": 10, "n_cal": 40, "n_test": 40, "n_fallback": 0,
             "coverage": 0.9, "q4_own": 0.6, "q4_displacement": 0.7, "note": ""}
            for p, b in (("const-vel", "const-vel"), ("monodepth2", "monodepth2-simulated-depth"))]
    tex = paper_tables.table1_latex(pd.DataFrame(rows), tmp_path / "t1.tex").read_text()
    header = tex[tex.index(r"\toprule"): tex.index(r"\midrule")]
    assert "MonoDepth2 (simulated depth)" in header


def test_table3_shows_one_score_and_the_regions_bounds(tmp_path):
    splits = {"cal-P06": ("P06", ("P07",))}
    rows = [{"split": "cal-P06", "predictor": "const-vel", "k": 10, "method": m, "score": s, "n_cal": 40,
             "n_test": 80, "coverage": 0.9 if s == "geodesic" else 0.8, "q4_own": 0.6, "q4_sigma": 0.7,
             "radius_deg_median": 180.0 if s == "geodesic" else 12.5, "radius_trans_median": 100.0,
             "fallback_rate": 0.0, "note": ""} for m in ("std-cp", "bridge") for s in ("geodesic", "balanced")]
    df = pd.DataFrame(rows)
    args = (splits, ["const-vel"], [10], ["std-cp", "bridge"])
    frame = paper_tables.table3_frame(df, *args)
    assert (frame[(10, "coverage")] == 0.9).all()                       # geodesic rows only, not averaged
    assert (paper_tables.table3_frame(df, *args, score="balanced")[(10, "coverage")] == 0.8).all()
    tex = paper_tables.table3_latex(df, tmp_path / "t3.tex", "Adaptive.", "tab:t3", *args).read_text()
    assert "rotation bound is 180 deg (none) in every cell" in tex and "centre distance" in tex
    tex = paper_tables.table3_latex(df, tmp_path / "t3b.tex", "Adaptive.", "tab:t3b", *args,
                                    score="balanced").read_text()
    assert "rotation bound 12.5--12.5 deg" in tex and "0.800" in tex


def test_region_text_says_where_rotation_is_unbounded():
    df = pd.DataFrame({"radius_deg": [180.0, 20.0, np.nan], "radius_trans": [50.0, 30.0, 10.0],
                       "note": ["", "", "infinite threshold: too few"]})
    text = paper_tables.region_text(df)
    assert "rotation bound 20--180 deg" in text and "(180, i.e. none, in 1 of 2 cells)" in text
    assert "translation bound 30--50 scene units" in text                 # the vacuous row is left out
    assert paper_tables.region_text(df.drop(columns="radius_deg")) == ""


def test_table2_gives_the_bounds_and_explains_the_balanced_score(tmp_path):
    summary = _summary_df(predictors=("const-vel",), ks=(10,))
    summary["radius_deg"] = summary.score.map({"geodesic": 180.0, "chordal": 180.0, "vector": np.nan})
    summary["radius_trans"] = 250.04
    summary["w_rot"] = 1.0
    balanced = summary[summary.score == "geodesic"].assign(score="balanced", radius_deg=33.33, w_rot=4.0e4)
    summary = pd.concat([summary, balanced], ignore_index=True)
    tex = paper_tables.table2_latex(summary, tmp_path / "t2.tex").read_text()
    body = _body(tex)
    assert [r.split("&")[1].strip() for r in body] == ["Geodesic", "Geodesic, balanced", "Chordal", "Raw vector"]
    assert body[0].rstrip(" \\").endswith("180.0 & 250.0") and "33.3 & 250.0" in body[1]
    assert body[3].rstrip(" \\").endswith("-- & 250.0")                # the raw vector has no rotation bound
    assert "Rot." in tex and "Trans." in tex and r"$\ell$ = 200--200" in tex


def test_tables_1_and_3_print_each_cell_with_its_interval(tmp_path):
    splits = {"cal-P06": ("P06", ("P07",))}
    rows = [{"split": "cal-P06", "predictor": "const-vel", "k": 10, "method": m, "score": "geodesic", "n_cal": 40,
             "n_test": 800, "coverage": 0.9, "q4_own": 0.6, "q4_sigma": 0.7, "coverage_lo": 0.88, "coverage_hi": 0.92,
             "q4_own_lo": 0.5, "q4_own_hi": 0.7, "q4_sigma_lo": 0.61, "q4_sigma_hi": 0.79, "block_frames": 100,
             "radius_deg_median": 10.0, "radius_trans_median": 100.0, "fallback_rate": 0.0, "note": ""}
            for m in ("std-cp", "bridge")]
    tex = paper_tables.table3_latex(pd.DataFrame(rows), tmp_path / "t3.tex", "Adaptive.", "tab:t3", splits,
                                    ["const-vel"], [10], ["std-cp", "bridge"]).read_text()
    assert tex.count("$0.900_{0.88}^{0.92}$") == 2 and "$0.600_{0.50}^{0.70}$" in tex
    assert "95\\% intervals of a block bootstrap of the test frames (blocks of 100 video frames" in tex
    assert "the calibration fixed" in tex        # rows without interval_kind: nothing recalibrated
    gap = pd.DataFrame([{"participant": p, "predictor": "const-vel", "k": 10, "n_cal": 100, "n_test": 100,
                         "coverage": 0.9, "q4_own": q, "q4_own_lo": q - 0.1, "q4_own_hi": q + 0.1,
                         "q4_displacement": 0.8, "threshold": 1.0, "radius_trans": 1.0, "radius_deg": 5.0,
                         "fallback_rate": 0.0, "block_frames": 100, "note": "", "backend": "const-vel"}
                        for p, q in (("P01", 0.6), ("P02", 0.8))])
    t1 = paper_tables.table1_latex(gap, tmp_path / "t1.tex").read_text()
    assert "$0.600_{0.50}^{0.70}$" in t1 and "$0.800_{0.70}^{0.90}$" in t1
    # the mean's interval from the cells' (normal approximation): half-width 1.96 * sqrt(2 * se^2) / 2
    half = 1.96 * np.sqrt(2 * (0.2 / (2 * 1.96)) ** 2) / 2
    assert f"$0.700_{{{0.7 - half:.2f}}}^{{{0.7 + half:.2f}}}$" in t1
