"""Where each finding holds: sentences regenerated from small hand-made tables, and the pick rule."""

import math

import numpy as np
import pandas as pd

import egocp.conformal.verdicts  # noqa: F401  (scipy.stats imported at collection, not inside the first test)
from egocp.study.findings import interval_se, shift_sentence
from egocp.study.pages.where_it_holds import meets_aim, pick_method, where_it_holds, where_it_holds_from


def real_rows(sequence, task, k, method, quartiles, overall, radius, half=0.01):
    """Five rows of ``results/real_motion_coverage.csv``: quartiles 1-4 then ``all``, each interval ± half."""
    out = []
    for q, c in zip(("1", "2", "3", "4", "all"), [*quartiles, overall]):
        out.append({"sequence": sequence, "task": task, "k": k, "method": method, "quartile": q, "coverage": c,
                    "lo": c - half, "hi": c + half, "radius_deg": radius, "radius_m": radius / 50, "block": 4,
                    "capped": False, "n_cal": 100, "n_test": 100, "note": ""})
    return out


GOOD, SHORT = [0.9, 0.9, 0.9, 0.9], [0.95, 0.95, 0.9, 0.8]


def head_table(speed_q=GOOD, speed_overall=0.9, mondrian_q=GOOD, mondrian_overall=0.9):
    rows = []
    for k in (10, 20):
        rows += real_rows("quest_traj1", "forecast", k, "std-cp", [0.97, 0.95, 0.9, 0.6], 0.86, 6.0)
        rows += real_rows("quest_traj1", "forecast", k, "calibrate-speed", speed_q, speed_overall, 5.0)
        rows += real_rows("quest_traj1", "forecast", k, "mondrian-displacement", mondrian_q if k == 10 else SHORT,
                          mondrian_overall, 4.0)
    rows += real_rows("quest_traj1", "tracking", 0, "std-cp", [0.9, 0.9, 0.9, 0.9], 0.9, 0.6)
    rows += real_rows("quest_traj1", "tracking", 0, "calibrate-speed", [0.86, 0.9, 0.9, 0.9], 0.9, 0.7)
    rows += real_rows("kitti_00", "forecast", 10, "std-cp", [0.9, 0.9, 0.9, 0.9], 0.9, 60.0)
    rows += real_rows("kitti_00", "forecast", 10, "calibrate-speed", [0.9, 0.9, 0.9, 0.9], 0.9, 50.0)
    return pd.DataFrame(rows)


def test_the_aim_needs_the_overall_band_every_quartile_and_no_larger_radius():
    assert meets_aim(0.9, [0.86, 0.9, 0.95, 0.85], 1.0, 1.0)
    assert not meets_aim(0.93, GOOD, 1.0, 2.0)                 # overall above the band
    assert not meets_aim(0.9, [0.9, 0.9, 0.9, 0.84], 1.0, 2.0)  # one quartile short
    assert not meets_aim(0.9, GOOD, 2.1, 2.0)                  # larger than standard CP
    assert not meets_aim(0.9, [0.9, np.nan, 0.9, 0.9], 1.0, 2.0)


def test_the_pick_is_the_method_meeting_the_aim_in_the_most_head_worn_cells():
    table = head_table()
    pick = pick_method(table, "forecast")
    # speed meets the aim at k = 10 and 20; the displacement-Mondrian only at k = 10 (smaller radius, no matter)
    assert (pick.method, pick.meets, pick.cells, pick.basis) == ("calibrate-speed", 2, 2, "head-worn")
    assert math.isclose(pick.radius_ratio, 5.0 / 6.0) and math.isclose(pick.worst, 0.9)
    # KITTI, the non-head control, is not read: its cells would not change the counts above
    assert pick_method(table[table["sequence"] != "kitti_00"], "forecast") == pick
    # tracking: the std-cp meets the aim, speed's radius is larger than standard CP's
    assert pick_method(table, "tracking").method == "std-cp"


def test_ties_go_to_the_higher_worst_quartile_then_the_smaller_radius():
    table = head_table(mondrian_q=GOOD)
    table.loc[(table["method"] == "mondrian-displacement") & (table["k"] == 20), "coverage"] = \
        table.loc[(table["method"] == "calibrate-speed") & (table["k"] == 20), "coverage"].to_numpy()
    assert pick_method(table, "forecast").method == "mondrian-displacement"     # same counts and worst: radius 4 < 5
    better = table.copy()
    better.loc[(better["method"] == "calibrate-speed") & (better["quartile"] == "1"), "coverage"] = 0.91
    better.loc[(better["method"] == "mondrian-displacement") & (better["quartile"] == "1"), "coverage"] = 0.9
    better.loc[(better["method"] == "calibrate-speed") & (better["quartile"].isin(["2", "3", "4"])), "coverage"] = 0.92
    better.loc[(better["method"] == "mondrian-displacement") & (better["quartile"] == "2"), "coverage"] = 0.86
    assert pick_method(better, "forecast").method == "calibrate-speed"          # worst 0.91 against 0.86


def test_where_none_meets_the_aim_the_best_worst_quartile_is_named_with_its_radius():
    table = head_table(speed_q=[0.7, 0.9, 0.9, 0.9], speed_overall=0.95, mondrian_q=[0.8, 0.9, 0.9, 0.9],
                       mondrian_overall=0.95)
    pick = pick_method(table, "forecast")
    assert (pick.method, pick.meets) == ("mondrian-displacement", 0) and math.isclose(pick.worst, 0.8)
    said = where_it_holds(real=table)["pick"]
    assert said.startswith("For forecasting no method meets the aim in any of the 2 head-worn forecasting cells")
    assert "Mondrian (displacement)'s (0.800), at mean radius 0.67 times standard CP's (4.00 deg)" in said
    assert "for tracking pick standard CP: it meets the aim in 1 of the 1 head-worn tracking cell" in said


def test_without_head_worn_sequences_the_rule_reads_every_sequence_but_the_control():
    rows = real_rows("tum_fr1_xyz", "forecast", 10, "std-cp", GOOD, 0.9, 6.0)
    rows += real_rows("tum_fr1_xyz", "forecast", 10, "calibrate-model", [0.8, 0.9, 0.9, 0.9], 0.9, 5.0)
    rows += real_rows("kitti_00", "forecast", 10, "calibrate-model", GOOD, 0.9, 5.0)
    rows += real_rows("kitti_00", "forecast", 10, "std-cp", GOOD, 0.9, 6.0)
    pick = pick_method(pd.DataFrame(rows), "forecast")
    assert (pick.method, pick.basis, pick.cells) == ("std-cp", "non-control", 1)
    assert pick_method(pd.DataFrame(rows), "tracking").method is None


def test_the_real_sentences_count_standard_cps_fastest_quartile_from_the_intervals():
    table = head_table()
    said = where_it_holds(real=table)
    # quest forecast: Q4 0.6 ± 0.01 lies below 0.85 (holds, twice); tracking 0.9 ± 0.01 is equivalent to 0.9
    assert ("on real head motion (quest_traj1: forecast k=10, forecast k=20, tracking) it holds in 2 of 3 cells "
            "(equivalent in 1, cannot tell in 0), that quartile covered at 0.600-0.900") in said["gap"]
    assert "on the non-head control (kitti_00: forecast k=10) it holds in 0 of 1 cells (equivalent in 1" in said["gap"]
    assert "on real head motion" in said["methods"] and "cells meeting the aim (of 3): standard CP 1, speed sigma 2" \
        in said["methods"]
    assert "geodesic score only" in said["geo"] and "needs images" in said["adaptive"]
    assert math.isclose(float(interval_se(0.59, 0.61)), 0.01 / 1.959964, rel_tol=1e-5)


def test_the_synthetic_sentences_follow_the_tables_and_an_absent_arm_is_said_not_to_have_run():
    gap = pd.DataFrame({"participant": ["P01", "P02"], "predictor": "const-vel", "k": 10,
                        "q4c_displacement": [0.5, 0.9], "q4c_displacement_se": [0.02, 0.01],
                        "q4c_displacement_lo": [0.46, 0.88], "q4c_displacement_hi": [0.54, 0.92]})
    headline = []
    for method, role, q, overall, radius in [("std-cp", "one threshold", [0.95, 0.95, 0.9, 0.6], 0.85, 10.0),
                                             ("speed", "recommended causal sigma", GOOD, 0.9, 8.0),
                                             ("mondrian-displacement", "Mondrian on displacement", GOOD, 0.9, 12.0)]:
        for i, c in enumerate(q, 1):
            headline.append({"split": "cal-P06", "calibration": "across participants", "predictor": "const-vel",
                             "k": 10, "method": method, "role": role, "quartile": i, "coverage": c,
                             "coverage_lo": c - 0.01, "coverage_hi": c + 0.01, "overall": overall,
                             "overall_radius": radius})
    said = where_it_holds(gap=gap, headline=pd.DataFrame(headline), real=None, real_why="no real-data folder")
    assert ("on the synthetic world it holds in 1 of 2 within-participant cells (Holm, level 0.05); equivalent "
            "within ±0.05 in 1; cannot tell in none, that quartile covered at 0.500-0.900") in said["gap"]
    assert "on real motion it is untested: the real-motion arm did not run (no real-data folder)" in said["gap"]
    assert ("cells meeting the aim (of 1): standard CP 0, recommended causal sigma 1, Mondrian on displacement 0"
            in said["methods"])                                       # Mondrian's radius is larger than std-cp's
    assert "the mean radius over standard CP's: recommended causal sigma 0.80, Mondrian on displacement 1.20" \
        in said["methods"]
    assert said["pick"] == "Which method to pick on real motion cannot be said: the real-motion arm did not run (no real-data folder)."
    assert "untested: the run has no Table 2" in said["geo"]


def test_an_empty_results_folder_gives_sentences_not_errors(tmp_path):
    pd.DataFrame(columns=["sequence", "task", "k", "method", "quartile", "coverage", "lo", "hi", "radius_deg",
                          "radius_m", "note"]).to_csv(tmp_path / "real_motion_coverage.csv", index=False)
    said = where_it_holds_from(tmp_path)
    assert set(said) == {"gap", "geo", "adaptive", "methods", "pick"}
    assert all(text.endswith(".") for text in said.values())
    assert "did not run" in said["pick"]


def test_the_shift_sentence_has_three_outcomes():
    shift = pd.DataFrame({"split": "cal-P", "predictor": "const-vel", "k": 10, "role": ["calibration", "test", "test",
                                                                                         "test", "test"],
                          "participant": ["P", "Q", "R", "S", "T"], "threshold": [1.0, 2.0, 0.5, 1.0, 1.0],
                          "displacement_median": [1.0, 2.0, 0.5, 1.0, 1.0],
                          "std_coverage": [np.nan, 0.6, 0.99, 0.9, 0.88],
                          "std_coverage_lo": [np.nan, 0.55, 0.98, 0.89, 0.7],
                          "std_coverage_hi": [np.nan, 0.65, 1.0, 0.91, 0.99],
                          "oracle_coverage": np.nan, "oracle_coverage_lo": np.nan, "oracle_coverage_hi": np.nan})
    text = shift_sentence(shift, "cal-P")
    assert ("standard CP over-covers 1 of them and under-covers 1, is equivalent to 0.9 within ±0.05 for 1 and "
            "cannot tell for 1") in text
