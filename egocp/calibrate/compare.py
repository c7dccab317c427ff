"""Saved ``egocp calibrate --json`` summaries read back and tabulated side by side (``egocp compare``).

As evo's ``evo_res`` does for ``--save_results`` archives: each file is one run; the table
has one column per run and one row per quantity (:data:`ROWS`). Files are checked before
anything is shown: valid JSON, a calibrate summary, and the ``schema_version`` this egocp
writes (:data:`egocp.calibrate.result.SCHEMA_VERSION`); a file of another version is refused,
naming it and both versions.

Standard library only.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

__all__ = ["ROWS", "SUMMARY_FIELDS", "read_summary", "compare_rows", "compare_table", "comparability_notes", "write_compare_csv"]


def _stat(kind: str, which: str, stat: str):
    def get(s):
        entry = s.get("error_statistics", {}).get(kind, {})
        values = entry.get(which) or (entry.get("unaligned") if which == "aligned" else None)
        return None if values is None else values.get(stat)
    return get


def _bound(key: str):
    def get(s):
        if s.get(f"{key}_infinite"):
            return math.inf
        return s.get(key)
    return get


#: ``(row label, function of a summary)``, in the table's order. Error statistics "after
#: alignment" fall back to the unaligned ones for a run without an alignment.
ROWS = (
    ("score", lambda s: s.get("score")),
    ("w_rot", lambda s: s.get("w_rot") if s.get("w_rot_method", "fixed") == "fixed" else f"{s['w_rot']:.4g} (balanced)"),
    ("w_trans", lambda s: s.get("w_trans")),
    ("alpha", lambda s: s.get("alpha")),
    ("format", lambda s: s.get("format")),
    ("pairing", lambda s: (s.get("pairing") or {}).get("method")),
    ("split", lambda s: (s.get("split") or {}).get("method")),
    ("alignment", lambda s: (s.get("alignment") or {}).get("method")),
    ("n_cal", lambda s: s.get("n_cal")),
    ("n_test", lambda s: s.get("n_test")),
    ("threshold", _bound("threshold")),
    ("region rotation (deg)", _bound("region_rotation_deg")),
    ("region translation", _bound("region_translation")),
    ("test coverage", lambda s: s.get("test_coverage")),
    ("centre RMSE (after alignment)", _stat("centre_error", "aligned", "rmse")),
    ("centre median", _stat("centre_error", "aligned", "median")),
    ("centre max", _stat("centre_error", "aligned", "max")),
    ("rotation RMSE deg (after alignment)", _stat("rotation_error_deg", "aligned", "rmse")),
    ("rotation median deg", _stat("rotation_error_deg", "aligned", "median")),
    ("rotation max deg", _stat("rotation_error_deg", "aligned", "max")),
    ("warnings", lambda s: len(s.get("warnings", []))),
)


_NUMBER, _TEXT, _OBJECT, _LIST, _FLAG, _COUNT = "a number", "a string", "an object", "a list", "true or false", \
    "a whole number"

#: Fields :data:`ROWS` reads: name -> (what it must be, whether it may be absent or null).
SUMMARY_FIELDS = {
    "threshold": (_NUMBER, True), "alpha": (_NUMBER, False), "score": (_TEXT, True), "w_rot": (_NUMBER, False),
    "w_rot_method": (_TEXT, True), "w_trans": (_NUMBER, True), "format": (_TEXT, True),
    "pairing": (_OBJECT, True), "split": (_OBJECT, True), "alignment": (_OBJECT, True), "units": (_OBJECT, True),
    "n_cal": (_COUNT, True), "n_test": (_COUNT, True), "region_rotation_deg": (_NUMBER, True),
    "region_translation": (_NUMBER, True), "test_coverage": (_NUMBER, True), "error_statistics": (_OBJECT, True),
    "warnings": (_LIST, True), "threshold_infinite": (_FLAG, True), "region_rotation_deg_infinite": (_FLAG, True),
    "region_translation_infinite": (_FLAG, True),
}


def _is(value, what: str) -> bool:
    if what in (_NUMBER, _COUNT):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        return what == _NUMBER or (math.isfinite(value) and float(value).is_integer())
    return isinstance(value, {_TEXT: str, _OBJECT: dict, _LIST: list, _FLAG: bool}[what])


def _kind(value) -> str:
    return {bool: "a boolean", str: "a string", dict: "an object", list: "a list", type(None): "null"}.get(
        type(value), f"{value!r}")


def _check_fields(path: Path, data: dict) -> None:
    """Refuse a summary whose fields have the wrong JSON type, naming the file and the field."""
    for name, (what, optional) in SUMMARY_FIELDS.items():
        value = data.get(name)
        if value is None and optional:
            continue
        if value is None or not _is(value, what):
            got = "missing" if name not in data else f"got {_kind(value)}"
            raise ValueError(f"{path}: field {name!r} must be {what}, {got}")
    if not 0 < data["alpha"] < 1:
        raise ValueError(f"{path}: field 'alpha' must lie in (0, 1), got {data['alpha']!r}")
    for name in ("pairing", "split", "alignment"):
        method = (data.get(name) or {}).get("method")
        if method is not None and not isinstance(method, str):
            raise ValueError(f"{path}: field '{name}.method' must be a string, got {_kind(method)}")
    stats_of = data.get("error_statistics") or {}
    for kind in ("centre_error", "rotation_error_deg"):
        entry = stats_of.get(kind)
        if entry is None:
            continue
        if not isinstance(entry, dict):
            raise ValueError(f"{path}: field 'error_statistics.{kind}' must be an object, got {_kind(entry)}")
        for which in ("aligned", "unaligned"):
            stats = entry.get(which)
            if stats is not None and not isinstance(stats, dict):
                raise ValueError(f"{path}: field 'error_statistics.{kind}.{which}' must be an object, "
                                 f"got {_kind(stats)}")
            for stat, v in (stats or {}).items():
                if v is not None and not _is(v, _NUMBER):
                    raise ValueError(f"{path}: field 'error_statistics.{kind}.{which}.{stat}' must be a number, "
                                     f"got {_kind(v)}")


def read_summary(path, schema_version: int | None = None) -> dict:
    """One saved summary, checked.

    Parameters
    ----------
    path : str or Path
        A file written by ``egocp calibrate --json``.
    schema_version : int, optional
        The version to accept (default: the one this egocp writes).

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        Naming the file: not JSON, not a calibrate summary, no ``schema_version`` (written
        before versions were recorded) or another version than ``schema_version``.
    OSError
        Where the file cannot be read.
    """
    if schema_version is None:
        from egocp.calibrate.result import SCHEMA_VERSION as schema_version
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, so not a summary written by egocp calibrate --json") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or "threshold" not in data or "alpha" not in data:
        raise ValueError(f"{path}: not a summary written by egocp calibrate --json (no threshold and alpha)")
    version = data.get("schema_version")
    if version is None:
        raise ValueError(f"{path}: no schema_version: written by an egocp calibrate from before schema "
                         f"{schema_version}; run egocp calibrate again to compare it")
    if isinstance(version, bool) or not isinstance(version, int):
        raise ValueError(f"{path}: field 'schema_version' must be a whole number, got {_kind(version)}")
    if version != schema_version:
        raise ValueError(f"{path}: schema_version {version!r}, but this egocp reads schema {schema_version}; "
                         "compare it with the egocp that wrote it, or run egocp calibrate again")
    _check_fields(path, data)
    return data


def compare_rows(summaries: dict) -> list[tuple[str, list]]:
    """``[(row label, [value of each run])]`` for ``{run label: summary}``, in :data:`ROWS` order."""
    runs = list(summaries.values())
    return [(label, [get(s) for s in runs]) for label, get in ROWS]


def comparability_notes(summaries: dict) -> list[str]:
    """What makes the runs' thresholds incomparable: different scores, weights or units.

    Coverage and the error statistics compare across any runs; a threshold is in score units,
    which depend on the score kind, its weights and the files' translation unit.
    """
    notes = []
    for what, key in (("score kinds", lambda s: s.get("score")), ("rotation weights", lambda s: s.get("w_rot")),
                      ("translation weights", lambda s: s.get("w_trans")),
                      ("translation units", lambda s: (s.get("units") or {}).get("translation"))):
        values = {json.dumps(key(s)) for s in summaries.values()}
        if len(values) > 1:
            notes.append(f"the runs differ in their {what}: their thresholds are in different score units; compare "
                         "the coverage, the region's bounds and the error statistics instead")
    alphas = {s.get("alpha") for s in summaries.values()}
    if len(alphas) > 1:
        notes.append(f"the runs have different alpha ({', '.join(str(a) for a in sorted(alphas))}): their regions "
                     "target different coverage")
    return notes


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.4g}"
    return str(value)


def compare_table(summaries: dict) -> list[str]:
    """The printed table: one column per run (its label), one row per quantity."""
    labels = list(summaries)
    rows = [(label, [_cell(v) for v in values]) for label, values in compare_rows(summaries)]
    first = max(len(r[0]) for r in rows)
    widths = [max(len(lab), *(len(r[1][i]) for r in rows)) for i, lab in enumerate(labels)]
    lines = [" " * first + "".join(f"  {lab:>{w}}" for lab, w in zip(labels, widths))]
    lines += [f"{name:<{first}}" + "".join(f"  {c:>{w}}" for c, w in zip(cells, widths)) for name, cells in rows]
    return lines


def write_compare_csv(path, summaries: dict) -> None:
    """The comparison as a tidy CSV (one row per run, one column per quantity), written atomically."""
    from egocp._io import atomic_write

    rows = compare_rows(summaries)

    def write(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["run", *(label for label, _ in rows)])
            for i, run in enumerate(summaries):
                w.writerow([run, *("" if values[i] is None else values[i] for _, values in rows)])

    atomic_write(path, write, suffix=".csv")
