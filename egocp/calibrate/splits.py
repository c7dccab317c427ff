"""Step 3 of ``egocp calibrate``: split one set of pairs into calibration and test pairs.

:func:`split_pairs` makes the sets, :func:`split_mask` says which pair goes where (for steps
that work on the whole trajectory first, such as relative pose pairs), :class:`Split` records
which split ran. numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SPLITS", "Split", "cal_blocks", "split_pairs", "split_mask"]

#: ``split`` choices (``files`` is what runs when test files are given; ``group`` needs a group
#: column, ``CalibrateOptions.groups``).
SPLITS = ("random", "time", "sequence", "group", "none")


@dataclass(frozen=True)
class Split:
    """Which calibration/test split ran.

    ``method`` is one of :data:`SPLITS` or ``"files"`` (separate test files). A ``group`` split
    also names its groups: ``groups`` every group in order of first appearance in time,
    ``cal_groups`` those that calibrate, ``group_sizes`` the pairs of each, ``group_column``
    the CSV column they come from.
    """

    method: str
    cal_fraction: float | None = None
    seed: int | None = None
    segments: int | None = None
    groups: tuple | None = None
    cal_groups: tuple | None = None
    group_sizes: tuple | None = None
    group_column: str | None = None

    def describe(self) -> str:
        """One line for the printed summary."""
        if self.method == "files":
            return "the files (calibration from --cal-est/--cal-gt, test from --test-est/--test-gt)"
        if self.method == "none":
            return "none (every pair calibrates; no test set, so no test coverage)"
        if self.method == "random":
            return f"random (exchangeable; seed {self.seed}; {self.cal_fraction:g} of the pairs calibrate)"
        if self.method == "time":
            return (f"time (the first {self.cal_fraction:g} of the pairs in time calibrate, the rest test; "
                    "not exchangeable: may under-cover)")
        if self.method == "group":
            test = [g for g in self.groups if g not in self.cal_groups]
            return (f"group (whole groups of column {self.group_column!r}: {len(self.cal_groups)} of "
                    f"{len(self.groups)} chosen at random calibrate ({_names(self.cal_groups)}), the others test "
                    f"({_names(test)}); seed {self.seed}; the coverage is that of a new group)")
        return (f"sequence ({self.segments} contiguous blocks, {cal_blocks(self.cal_fraction, self.segments)} of "
                f"them chosen at random calibrate; seed {self.seed}; whole stretches are left out; not exchangeable "
                "pair by pair: may under-cover)")

    def to_json(self) -> dict:
        """The JSON summary's ``"split"`` object: the method, its parameters and a description
        (a ``group`` split: ``"groups"``, each group's name, pairs and set, and ``"cal_groups"``)."""
        out = {"method": self.method}
        for key in ("cal_fraction", "seed", "segments", "group_column"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.groups is not None:
            out["groups"] = [{"name": g, "n_pairs": int(n), "set": "cal" if g in self.cal_groups else "test"}
                             for g, n in zip(self.groups, self.group_sizes)]
            out["cal_groups"] = list(self.cal_groups)
        out["description"] = self.describe()
        return out


def _names(groups, most: int = 6) -> str:
    shown = ", ".join(map(str, groups[:most]))
    return shown + (f", ... ({len(groups)} in all)" if len(groups) > most else "")


def cal_blocks(cal_fraction: float, segments: int) -> int:
    """Blocks of the sequence split that calibrate: ``cal_fraction * segments`` rounded half up
    (2.5 -> 3, not Python's round-half-even 2)."""
    return int(math.floor(float(cal_fraction) * int(segments) + 0.5))


def split_pairs(pairs: PosePairs, split: str = "random", cal_fraction: float = 0.5, seed: int = 0,
                segments: int = 10) -> tuple[PosePairs, PosePairs | None, Split]:
    """Split one set of pairs into calibration and test pairs.

    Parameters
    ----------
    pairs : PosePairs
    split : {"random", "time", "sequence", "group", "none"}
        ``random``: a seeded random permutation (exchangeable: split CP's guarantee holds);
        ``time``: the first ``cal_fraction`` of the pairs in time calibrates, the rest tests
        (can under-cover where the errors drift along the trajectory); ``sequence``: the
        time-ordered pairs cut into ``segments`` contiguous blocks, :func:`cal_blocks` of them
        chosen at random calibrate (leaves whole stretches out); ``group``: whole groups of
        ``pairs.columns["group"]`` (a CSV's group column), :func:`cal_blocks` of the groups
        chosen at random calibrate (at least one group on each side): the coverage is that
        of a new group (sequence, scene); ``none``: every pair calibrates and there is no test set.
    cal_fraction : float
        Share of the pairs (``random``, ``time``), blocks (``sequence``) or groups (``group``)
        that calibrates, in (0, 1).
    seed : int
        Seed of ``random``, ``sequence`` and ``group``.
    segments : int
        Number of blocks of ``sequence`` (>= 2, at most the number of pairs).

    Returns
    -------
    cal, test, how : PosePairs, PosePairs or None, Split
        Each set in time order; ``test`` is None for ``none``.

    Raises
    ------
    ValueError
        Naming ``cal_fraction`` (or ``segments``, ``groups``) where a set would be empty.
    """
    order, in_cal, how = split_mask(pairs, split, cal_fraction, seed, segments)
    if how.method == "none":
        return pairs.take(order), None, how
    return pairs.take(order[in_cal[order]]), pairs.take(order[~in_cal[order]]), how


def split_mask(pairs: PosePairs, split: str = "random", cal_fraction: float = 0.5, seed: int = 0,
               segments: int = 10) -> tuple[np.ndarray, np.ndarray, Split]:
    """Which pairs :func:`split_pairs` puts in the calibration set, without making the sets.

    Returns
    -------
    order, in_cal, how : numpy.ndarray of int (N,), numpy.ndarray of bool (N,), Split
        ``order`` the pairs' indices in time order (stable), ``in_cal[i]`` whether pair ``i``
        calibrates (all True for ``none``). Parameters and errors as :func:`split_pairs`.
    """
    n = len(pairs)
    order = np.argsort(pairs.timestamps, kind="stable")
    method = split
    if method == "none":
        return order, np.ones(n, dtype=bool), Split("none")
    if method not in SPLITS:
        raise ValueError(f"split: expected one of {', '.join(SPLITS)}, got {method!r}")
    f = float(cal_fraction)
    if not 0.0 < f < 1.0:
        raise ValueError(f"cal_fraction: must be in the open interval (0, 1), got {cal_fraction}")
    in_cal = np.zeros(n, dtype=bool)
    if method == "group":
        return order, *_group_mask(pairs, order, f, seed)
    if method == "sequence":
        segments = int(segments)
        if not 2 <= segments <= n:
            raise ValueError(f"segments: the sequence split needs 2 to {n} blocks (the number of pairs), "
                             f"got {segments}")
        n_blocks = cal_blocks(f, segments)
        if not 1 <= n_blocks < segments:
            raise ValueError(f"cal_fraction {cal_fraction} with segments {segments}: {n_blocks} of "
                             f"{segments} blocks would calibrate; calibration and test need at least one each")
        blocks = np.array_split(order, segments)
        for b in np.random.default_rng(seed).permutation(segments)[:n_blocks]:
            in_cal[blocks[b]] = True
        how = Split("sequence", f, int(seed), segments)
    else:
        n_cal = int(round(f * n))
        if not 1 <= n_cal < n:
            raise ValueError(f"cal_fraction {cal_fraction}: the {method} split of {n} pairs leaves {n_cal} "
                             f"calibration and {n - n_cal} test pairs; each needs at least one")
        if method == "random":
            # positions in time order, so that the split does not depend on the files' row order
            in_cal[order[np.random.default_rng(seed).permutation(n)[:n_cal]]] = True
            how = Split("random", f, int(seed))
        else:
            in_cal[order[:n_cal]] = True
            how = Split("time", f)
    return order, in_cal, how


def _group_mask(pairs: PosePairs, order: np.ndarray, f: float, seed: int) -> tuple[np.ndarray, Split]:
    """The ``group`` split: :func:`cal_blocks` of the groups (in order of first appearance in time),
    chosen by a seeded permutation, calibrate."""
    if "group" not in pairs.columns:
        raise ValueError("split group: needs a group column, given with groups (a CSV column naming each pair's group)")
    labels = np.asarray(pairs.columns["group"]).astype(str)
    names, first, sizes = np.unique(labels[order], return_index=True, return_counts=True)
    by_time = np.argsort(first, kind="stable")
    names, sizes = names[by_time], sizes[by_time]
    if len(names) < 2:
        raise ValueError(f"groups: the group column holds a single group ({str(names[0])!r}) among the {len(labels)} "
                         "pairs; the group split needs at least two")
    n_cal = cal_blocks(f, len(names))
    if not 1 <= n_cal < len(names):
        raise ValueError(f"cal_fraction {f:g} with {len(names)} groups: {n_cal} would calibrate; calibration and "
                         "test need at least one group each")
    chosen = set(np.random.default_rng(seed).permutation(len(names))[:n_cal].tolist())
    cal_names = tuple(str(g) for i, g in enumerate(names) if i in chosen)
    in_cal = np.isin(labels, cal_names)
    return in_cal, Split("group", f, int(seed), groups=tuple(map(str, names)), cal_groups=cal_names,
                         group_sizes=tuple(int(k) for k in sizes))
