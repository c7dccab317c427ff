"""``run_calibrate(options)``: one checked options record in, a result of named fields out.

The library's errors name the fields (``alpha``, ``read.columns``); ``egocp calibrate`` shows
the same errors with its flags (``--alpha``, ``--columns``), through one table.
"""

from __future__ import annotations

import dataclasses
import inspect
import json

import pytest

from egocp.calibrate import CalibrateOptions, CalibrationResult, ReadOptions, run_calibrate
from egocp.cli import build_parser, main
from egocp.cli.calibrate import FLAGS, calibrate_options, flag_message

from helpers import TUM_EST, TUM_GT, need


def _files():
    return {"cal_est": need(TUM_EST), "cal_gt": need(TUM_GT)}


def test_run_calibrate_takes_one_options_record():
    params = list(inspect.signature(run_calibrate).parameters.values())
    assert [p.name for p in params] == ["options"] and params[0].default is inspect.Parameter.empty
    with pytest.raises(TypeError):
        run_calibrate(cal_est=TUM_EST, cal_gt=TUM_GT)
    with pytest.raises(TypeError, match="options: expected a CalibrateOptions, got PosixPath"):
        run_calibrate(TUM_EST)


def test_options_are_frozen_and_default_to_the_command_lines_defaults(tmp_path):
    opts = CalibrateOptions(cal_est="e.txt", cal_gt="g.txt")
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.alpha = 0.2
    args = build_parser().parse_args(["calibrate", "--cal-est", "e.txt", "--cal-gt", "g.txt"])
    assert calibrate_options(args) == opts
    args = build_parser().parse_args(["calibrate", "--cal-est", "e.txt", "--cal-gt", "g.txt", "--align", "sim3",
                                      "--score", "chordal", "--format", "tum", "--gt-format", "aria"])
    assert calibrate_options(args) == dataclasses.replace(opts, alignment="sim3", kind="chordal",
                                                          read=ReadOptions(fmt="tum", gt_format="aria"))


def test_every_field_has_one_flag_and_every_flag_exists(capsys):
    from egocp.calibrate.options import FIELDS

    assert set(FLAGS) == set(FIELDS)
    assert len(set(FLAGS.values())) == len(FLAGS)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["calibrate", "--help"])
    shown = capsys.readouterr().out
    assert all(f"{flag} " in shown for flag in FLAGS.values())


# (options, what the library says, the same on the command line, what the command line says)
BAD = [
    ({"alpha": 2.0}, "alpha: must be in the open interval (0, 1), got 2.0",
     ["--alpha", "2"], "--alpha: must be in the open interval (0, 1), got 2.0"),
    ({"w_rot": 0.0, "w_trans": 0.0}, "w_rot and w_trans: both are 0",
     ["--w-rot", "0", "--w-trans", "0"], "--w-rot and --w-trans: both are 0"),
    ({"w_rot": "balanced", "w_trans": 0.0}, "w_rot balanced: balances rotation against w_trans, which is 0",
     ["--w-rot", "balanced", "--w-trans", "0"], "--w-rot balanced: balances rotation against --w-trans, which is 0"),
    ({"n_to_align": 10}, "n_to_align: only with alignment origin, se3 or sim3",
     ["--n-to-align", "10"], "--n-to-align: only with --align origin, se3 or sim3"),
    ({"split": "sequence", "segments": 1}, "segments: must be an integer >= 2",
     ["--split", "sequence", "--segments", "1"], "--segments: must be an integer >= 2"),
    ({"read": {"fmt": "tum", "columns": "x=a"}}, "read.columns: only for files read as csv (read.fmt or",
     ["--format", "tum", "--columns", "x=a"], "--columns: only for files read as csv (--format or"),
    ({"read": {"fmt": "kitti", "time_unit": "ms"}}, "read.time_unit: only for csv or tum files",
     ["--format", "kitti", "--time-unit", "ms"], "--time-unit: only for csv or tum files"),
    ({"cal_gt": None}, "cal_gt: required, unless read.gt_columns names",
     None, "--cal-gt: required, unless --gt-columns names"),
]


@pytest.mark.parametrize("fields, said, argv, flagged", BAD)
def test_a_bad_field_is_named_by_the_library_and_its_flag_by_the_command_line(capsys, fields, said, argv, flagged):
    with pytest.raises(ValueError) as exc:       # a ReadOptions field: refused by ReadOptions itself
        CalibrateOptions(**{**_files(), **{k: ReadOptions(**v) if k == "read" else v for k, v in fields.items()}})
    assert str(exc.value).startswith(said) and "--" not in str(exc.value)
    base = ["calibrate", "--cal-est", str(need(TUM_EST))]
    assert main(base + (["--cal-gt", str(TUM_GT)] + argv if argv is not None else [])) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"egocp calibrate: error: {flagged}"), err


@pytest.mark.parametrize("fields, said, argv, flagged", [
    ({"cal_fraction": 0.0001}, "cal_fraction 0.0001: the random split of 786 pairs leaves 0 calibration",
     ["--cal-gt", str(TUM_GT), "--cal-fraction", "0.0001"],
     "--cal-fraction 0.0001: the random split of 786 pairs leaves 0 calibration"),
    ({"split": "sequence", "segments": 5000}, "segments: the sequence split needs 2 to 786 blocks",
     ["--cal-gt", str(TUM_GT), "--split", "sequence", "--segments", "5000"],
     "--segments: the sequence split needs 2 to 786 blocks"),
    ({"cal_gt": "/no/such/cal_gt.txt"}, "cal_gt /no/such/cal_gt.txt: no such file",
     ["--cal-gt", "/no/such/cal_gt.txt"], "--cal-gt /no/such/cal_gt.txt: no such file"),
    ({"cal_gt": TUM_EST}, "cal_est and cal_gt: both read",
     ["--cal-gt", str(TUM_EST)], "--cal-est and --cal-gt: both read"),
])
def test_what_only_the_data_can_refuse_is_named_alike(capsys, fields, said, argv, flagged):
    with pytest.raises(ValueError) as exc:
        run_calibrate(CalibrateOptions(**{**_files(), **fields}))
    assert str(exc.value).startswith(said) and "--" not in str(exc.value)
    assert main(["calibrate", "--cal-est", str(need(TUM_EST)), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"egocp calibrate: error: {flagged}"), err


def test_flag_messages_leave_paths_and_prose_alone():
    assert flag_message("cal_gt cal_gt.txt: no such file") == "--cal-gt cal_gt.txt: no such file"
    assert flag_message("cal_est /data/split/kind_est: no such file") == "--cal-est /data/split/kind_est: no such file"
    assert (flag_message("cal_fraction 0.4: the time split of 10 pairs; alpha and kind, with seed")
            == "--cal-fraction 0.4: the time split of 10 pairs; alpha and --score, with --seed")
    assert flag_message("read.gt_time_unit ns") == "--gt-time-unit ns"


def test_the_result_has_named_fields_and_its_json_is_what_the_command_line_writes(tmp_path, capsys):
    from egocp.calibrate import summary_json

    opts = CalibrateOptions(**_files(), alignment="se3", w_rot="balanced", seed=4)
    result = run_calibrate(opts)
    assert isinstance(result, CalibrationResult)
    assert result.n_cal + result.n_test == result.n_pairs == 786 and result.split.seed == 4
    assert result.w_rot_method == "balanced" and result.w_rot == pytest.approx(result.balanced_length_scale ** 2)
    assert 0.8 < result.test_coverage <= 1.0 and result.threshold > 0 and not result.threshold_infinite
    assert result.alignment["method"] == "se3" and len(result.frames) == 786
    assert result.summary == result.to_json()
    assert json.loads(summary_json(result.to_json()))["test_coverage"] == result.test_coverage

    out = tmp_path / "cli.json"
    assert main(["calibrate", "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT), "--align", "se3",
                 "--w-rot", "balanced", "--seed", "4", "--json", str(out)]) == 0
    capsys.readouterr()
    assert out.read_text() == summary_json(result.to_json(outputs={}))


def test_to_json_round_trips_through_egocp_compare(tmp_path, capsys):
    from egocp.calibrate import read_summary, summary_json

    paths = []
    for name, alpha in (("a", 0.1), ("b", 0.2)):
        result = run_calibrate(CalibrateOptions(**_files(), alpha=alpha))
        path = tmp_path / f"{name}.json"
        path.write_text(summary_json(result.to_json()), encoding="utf-8")
        assert read_summary(path) == json.loads(summary_json(result.to_json()))
        paths.append((path, result))
    assert main(["compare", *(str(p) for p, _ in paths), "--csv", str(tmp_path / "c.csv")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("threshold"))
    assert row.split()[1:] == [f"{r.threshold:.4g}" for _, r in paths]
    cov = next(line for line in out.splitlines() if line.startswith("test coverage"))
    assert cov.split()[2:] == [f"{r.test_coverage:.4g}" for _, r in paths]


def test_an_infinite_threshold_is_a_field_and_json_null(tmp_path):
    from egocp.calibrate import summary_json

    few = tmp_path / "few.txt"
    few.write_text("".join(line + "\n" for line in need(TUM_GT).read_text().splitlines()[3:15]))
    result = run_calibrate(CalibrateOptions(cal_est=few, cal_gt=TUM_GT, split="none", alpha=0.05))
    assert result.threshold_infinite and result.n_cal == 12 < result.n_cal_min == 19
    assert any("too few for alpha = 0.05" in w for w in result.warnings)
    data = json.loads(summary_json(result.to_json()))
    assert data["threshold"] is None and data["threshold_infinite"] is True and data["n_cal_unmatched"] == 0
