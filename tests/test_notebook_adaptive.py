"""notebooks/03_adaptive.ipynb: stored clean and parametrised, runs under papermill on a small
synthetic set and shows Table 3, which the adaptive and table3 stages wrote (CSV + LaTeX), with the
paper's figures the figures stage drew."""

from pathlib import Path

import nbformat
import pandas as pd
import pytest

from egocp.study.methods import ADAPTIVE_METHODS
from egocp.study.protocol import ADAPTIVE_SPLITS

from helpers import notebook_errors, stored_parameters_source

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "03_adaptive.ipynb"
HORIZONS = [10, 20, 30]
PREDICTORS = ["const-vel", "lightglue", "monodepth2"]
PARAMETERS = ("data", "synthetic_root", "frames", "predictors", "predictor_configs", "horizons", "alpha", "seed",
              "profile", "backbone", "dinov2", "stage1_stride", "stage1_eval_stride", "results_dir")
#: The columns of egocp.study.tables.adaptive.adaptive_table.
COLUMNS = ["split", "predictor", "backend", "k", "method", "score", "n_cal", "n_test", "coverage", "q4_own",
           "q4_identity", "q4_sigma", "q4_displacement", "radius_median", "radius_deg_median", "radius_trans_median",
           "note", "w_rot", "sigma_from", "mondrian_bins", "fallback_rate", "coverage_no_fallback", "unbounded_fraction"]
#: The page's figures the paper includes (the figures stage writes them; the page shows every figure inline).
FIGURES = ("adaptive_sigma_quartiles", "adaptive_sigma_ranks", "adaptive_aci_stream", "adaptive_shift")
#: The figures the page shows inline: training, sigma quartiles, ranks, shift, region sizes, ACI stream, tube,
#: reported vs reproduced.
PAGE_FIGURES = 8


def test_stored_notebook_is_clean_and_parametrised():
    source = "\n" + stored_parameters_source(NOTEBOOK)
    for name in PARAMETERS:
        assert f"\n{name} =" in source, name
    assert "predictors = None" in source                            # the profile's
    assert 'backbone = "auto"' in source and 'profile = "default"' in source


def test_papermill_reads_every_parameter():
    papermill = pytest.importorskip("papermill")
    found = set(papermill.inspect_notebook(str(NOTEBOOK)))
    assert set(PARAMETERS) <= found, sorted(set(PARAMETERS) - found)


@pytest.mark.slow
def test_notebook_ran_and_showed_table3(quick_study):
    dirs = {"results": quick_study["results"], "tables": quick_study["tables"], "figures": quick_study["figures"]}
    nb = nbformat.read(quick_study["pages"] / "03_adaptive.ipynb", as_version=4)
    assert not notebook_errors(nb)

    table = pd.read_csv(dirs["results"] / "adaptive.csv")
    assert list(table.columns)[:len(COLUMNS)] == COLUMNS        # then the intervals and paired differences
    rest = list(table.columns)[len(COLUMNS):]
    assert {"coverage_lo", "coverage_hi", "q4_own_lo", "q4c_displacement", "vs_std_q4_own_hi", "block_frames"} <= set(rest)
    assert len(table) == len(ADAPTIVE_SPLITS) * len(PREDICTORS) * len(HORIZONS) * len(ADAPTIVE_METHODS)
    assert set(table.split) == set(ADAPTIVE_SPLITS)
    assert sorted(table.k.unique()) == HORIZONS and sorted(table.predictor.unique()) == PREDICTORS
    for (split, pred, k), d in table.groupby(["split", "predictor", "k"]):
        assert sorted(d.method) == sorted(ADAPTIVE_METHODS), (split, pred, k)
    assert table.coverage.between(0, 1).all() and table.q4_sigma.between(0, 1).all()
    oracle = table[table.method == "oracle"]
    assert (oracle.coverage == 1.0).all()                          # sigma = the true score covers every frame
    std = table[(table.method == "std-cp") & (table.predictor == "const-vel")]   # every anchor
    assert (std.q4_own - std.q4_identity).abs().max() < 0.02       # the identity, up to quartile rounding
    assert (table.radius_deg_median == 180.0).all()                 # translation in mm dominates the score
    assert (table.score == "geodesic").all() and (table.sigma_from == table.predictor).all()   # own-score sigma
    # the balanced score bounds rotation (const-vel, the paper's Table 3 predictor)
    balanced = pd.read_csv(dirs["results"] / "adaptive_balanced.csv")
    assert set(balanced.predictor) == {"const-vel"} and (balanced.score == "balanced").all()
    std_b = balanced[balanced.method == "std-cp"]
    assert (std_b.radius_deg_median < 180.0).all() and (std_b.w_rot > 1).all()
    assert (dirs["tables"] / "table3_adaptive_balanced.tex").is_file()
    # Stage 1's quality for every backbone this machine has, on participants it never saw
    quality = pd.read_csv(dirs["results"] / "stage1_quality.csv")
    assert "image-stats" in set(quality.backbone) and quality.rho_score.between(-1, 1).all()
    assert "small-cnn" in set(quality.backbone) and (quality.rho_score_lo <= quality.rho_score).all()
    # the linear probe of every backbone for the activity label, against chance
    from egocp.study.probe import PROBE_COLUMNS

    probe = pd.read_csv(dirs["results"] / "stage1_probe.csv")
    assert tuple(probe.columns) == PROBE_COLUMNS and {"small-cnn", "thumbnail"} <= set(probe.backbone)
    assert probe.accuracy.between(0, 1).all() and (probe.chance_uniform == 1 / probe.n_classes).all()
    # the transfer targets, checked per split and horizon, and said on the page
    transfer = pd.read_csv(dirs["results"] / "adaptive_transfer.csv")
    assert set(transfer.split) == set(ADAPTIVE_SPLITS) and "pooled" in set(transfer.method)
    said = "".join("".join(o.get("data", {}).get("text/markdown", "")) for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert "Transfer targets" in said and "Stage 1 per backbone" in said

    tex = (dirs["tables"] / "table3_adaptive.tex").read_text()
    assert r"\toprule" in tex and r"\bottomrule" in tex and r"\caption{" in tex
    assert "upper bound" in tex and "ablation" in tex
    assert "image-stats" in tex or "DINOv2" in tex or "DISK" in tex   # the caption names the backbone that ran
    body = tex[tex.index(r"\midrule"): tex.index(r"\bottomrule")]
    assert body.count(r"Oracle $\sigma=s$") == len(ADAPTIVE_SPLITS) and body.count("Kinematic, leaky") == len(ADAPTIVE_SPLITS)
    assert body.count("Oracle calibration") == len(ADAPTIVE_SPLITS)      # the reference on second halves
    assert body.count("Log-linear, leaky") == body.count("Speed $") == len(ADAPTIVE_SPLITS)   # the baselines too

    for name in FIGURES:
        assert (dirs["figures"] / f"{name}.png").is_file(), name
    assert not (dirs["figures"] / "adaptive_tube.png").exists()          # a page figure: inline only
    if (NOTEBOOK.parents[1] / "data" / "paper_reported.csv").is_file():
        reported = pd.read_csv(dirs["results"] / "adaptive_vs_reported.csv")
        assert set(reported.method) == {"std-cp", "bridge"} and reported.here_coverage.notna().all()
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
    assert len(images) >= PAGE_FIGURES


def test_every_number_of_table3_and_the_sigma_quartiles_is_a_group_by_over_the_stored_regions(quick_study):
    from egocp.study.quartiles import quartile_coverage
    from egocp.study.tables.adaptive import summarise_regions

    results = quick_study["results"]
    regions = pd.read_parquet(results / "regions.parquet")
    table = pd.read_csv(results / "adaptive.csv")
    for col in ("split", "predictor", "k", "score", "method", "role", "participant", "video", "anchor", "block",
                "sigma", "radius", "covered", "unbounded", "n_cal", "provenance"):
        assert col in regions.columns, col
    assert set(regions.role) == {"test", "calibration"}
    test_rows = regions[regions.role == "test"]
    assert (test_rows.covered[test_rows.unbounded]).all()                   # the whole space covers
    assert test_rows.covered.notna().all() and test_rows.radius.notna().all()
    # the calibration rows each method used: its sigma, no region
    cal_rows = regions[regions.role == "calibration"]
    assert cal_rows.radius.isna().all() and cal_rows.covered.isna().all() and not cal_rows.unbounded.any()
    assert cal_rows[cal_rows.method.isin(["bridge", "kinematic", "weighted"])].sigma.notna().all()
    assert cal_rows[cal_rows.method == "std-cp"].sigma.isna().all()
    one = cal_rows[(cal_rows.split == "cal-P06") & (cal_rows.predictor == "const-vel") & (cal_rows.k == 10)]
    assert set(one.participant) == {"P06"}
    assert (one.groupby("method").size().drop("stage1") == len(one[one.method == "std-cp"])).all()
    geodesic = test_rows[test_rows.score == "geodesic"]
    # a Table 3 cell of each method, recomputed from the parquet rows alone
    for method in ADAPTIVE_METHODS:
        row = table[(table.split == "cal-P06") & (table.predictor == "const-vel") & (table.k == 10)
                    & (table.method == method)].iloc[0]
        cell = regions[(regions.score == "geodesic") & (regions.split == "cal-P06")
                       & (regions.predictor == "const-vel") & (regions.k == 10) & (regions.method == method)]
        again = summarise_regions(cell)     # test rows, and the calibration rows for the calibration edge
        assert again["n_cal"] == row.n_cal and again["n_test"] == row.n_test, method
        # the regions' own (calibration-fixed) intervals are the table's *_fixed_* columns; its plain
        # interval columns resample calibration too where the method allows (interval_kind)
        fixed = {"coverage_lo": "coverage_fixed_lo", "coverage_hi": "coverage_fixed_hi",
                 "q4c_displacement_hi": "q4c_displacement_fixed_hi"}
        for metric in ("coverage", "q4_sigma", "q4_displacement", "radius_median", "fallback_rate", "coverage_lo",
                       "coverage_hi", "q4_own_lo", "q4_own_hi", "q4c_displacement", "q4c_displacement_hi"):
            assert again[metric] == pytest.approx(row[fixed.get(metric, metric)], rel=1e-9, nan_ok=True), \
                (method, metric)
    # the sigma ranks with their intervals: one group-by over the same rows
    from scipy.stats import spearmanr

    from egocp.study.uncertainty import SIGMA_RANK_COLUMNS, sigma_rank_table

    ranks = pd.read_csv(results / "adaptive_sigma_ranks.csv")
    assert list(ranks.columns) == SIGMA_RANK_COLUMNS
    pd.testing.assert_frame_equal(ranks, sigma_rank_table(regions).astype(ranks.dtypes.to_dict()), rtol=1e-9)
    assert {"speed", "bridge", "kinematic", "leaky", "oracle"} <= set(ranks.method) and "std-cp" not in set(ranks.method)
    one = ranks[(ranks.split == "cal-P06") & (ranks.predictor == "const-vel") & (ranks.k == 10)
                & (ranks.method == "speed")].iloc[0]
    cell = geodesic[(geodesic.split == "cal-P06") & (geodesic.predictor == "const-vel") & (geodesic.k == 10)
                    & (geodesic.method == "speed")]
    assert one.spearman == pytest.approx(spearmanr(cell.sigma, cell.score_value).statistic, rel=1e-9)
    assert one.spearman_lo < one.spearman < one.spearman_hi and one.n == len(cell)
    assert len(geodesic.groupby(["split", "predictor", "k", "method"])) == len(table)
    # the page's sigma-quartile coverages, from the same rows
    quart = pd.read_csv(results / "adaptive_sigma_quartiles.csv")
    split, pred, k = quart.split.iloc[0], quart.predictor.iloc[0], int(quart.k.iloc[0])
    cell = geodesic[(geodesic.split == split) & (geodesic.predictor == pred) & (geodesic.k == k)]
    again = quartile_coverage(cell, {"bridge sigma": "bridge_sigma"}, by=("method",))
    merged = quart.merge(again, on=["method", "quartile"], suffixes=("", "_again"))
    assert len(merged) == len(quart)
    assert merged.coverage.to_numpy() == pytest.approx(merged.coverage_again.to_numpy())
    # the page read the stored stage: it trained, embedded and predicted nothing
    nb = nbformat.read(quick_study["pages"] / "03_adaptive.ipynb", as_version=4)
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "stored adaptive stage:" in printed and "no stored adaptive results" not in printed
    prov = regions[regions.method == "pooled"].provenance.iloc[0]
    assert '"trained_on": ["P01"' in prov and "training_rows" in prov
