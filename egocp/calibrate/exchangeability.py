"""How far a random split's guarantee reaches: the block-split check of ``egocp calibrate``.

A random split of one trajectory makes calibration and test frames exchangeable, so split
CP's marginal guarantee holds, but only for a new frame drawn from the same frames:
neighbouring frames share their errors, so the test frames have near-twins among the
calibration frames. Where the user's claim is about a new stretch of video, a new sequence
or a new recording, the random split's coverage says little. Each run of the random split
therefore also reruns the whole calibration (the alignment fitted on its own calibration
pairs, the scores and split CP, exactly as the run itself) on block splits (``--split
sequence``: contiguous blocks held out) over seeds 0..19, and reports the mean and range of
their test coverage; a mean below ``1 - alpha - 0.03`` is a warning naming ``--split
sequence`` and ``--split group``.

Standard library and numpy only.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from egocp.calibrate.splits import cal_blocks

__all__ = ["SEEDS", "TOLERANCE", "block_split_coverage", "exchangeability_warning", "describe"]

#: Seeds of the block splits.
SEEDS = tuple(range(20))
#: How far below ``1 - alpha`` the mean block-split coverage may fall before a warning.
TOLERANCE = 0.03


def block_split_coverage(test_coverage: Callable[[int], float | None], segments: int, cal_fraction: float,
                         seeds=SEEDS) -> dict:
    """Test coverage of the block split over ``seeds``.

    Parameters
    ----------
    test_coverage : callable
        ``test_coverage(seed)``: the test coverage of the whole calibration rerun on the
        ``sequence`` split of that seed (``ValueError`` where that split cannot run).
    segments : int
        Blocks of the sequence split.
    cal_fraction : float
        Share of the blocks that calibrates (:func:`~egocp.calibrate.splits.cal_blocks`).
    seeds : sequence of int

    Returns
    -------
    dict
        The JSON summary's ``"block_split_coverage"``: ``seeds`` (how many), ``segments``,
        ``cal_blocks``, ``mean``, ``min``, ``max`` and ``coverages`` (one per seed, in seed
        order); or ``seeds``, ``segments`` and ``skipped`` (the reason) where the block split
        cannot run (fewer pairs than blocks, an alignment that cannot be fitted on a block).
    """
    out = {"seeds": len(seeds), "segments": int(segments), "cal_blocks": cal_blocks(cal_fraction, segments)}
    try:
        values = [test_coverage(int(s)) for s in seeds]
    except ValueError as exc:
        return {**out, "skipped": str(exc)}
    c = np.asarray(values, dtype=np.float64)
    return {**out, "mean": float(c.mean()), "min": float(c.min()), "max": float(c.max()), "coverages": c.tolist()}


def exchangeability_warning(block: dict | None, alpha: float, tolerance: float = TOLERANCE) -> str | None:
    """A warning where the mean block-split coverage falls below ``1 - alpha - tolerance``."""
    if block is None or "mean" not in block or not block["mean"] < 1.0 - alpha - tolerance:
        return None
    return (f"--split random: the guarantee holds for a new frame exchangeable with these frames, not for a new "
            f"stretch of video: held out as whole blocks (--split sequence --segments {block['segments']}, "
            f"{block['seeds']} seeds) the test coverage is {block['mean']:.3f} on average ({block['min']:.3f} to "
            f"{block['max']:.3f}) against the target {1 - alpha:.3g}; for a claim about new stretches or new "
            "sequences report --split sequence, or --split group with --groups naming a sequence column")


def describe(block: dict | None) -> str | None:
    """The summary's line for the check (None where it did not run)."""
    if block is None:
        return None
    what = f"block-split check (--split sequence --segments {block['segments']}, seeds 0-{block['seeds'] - 1})"
    if "skipped" in block:
        return f"{what}: not run ({block['skipped']})"
    return (f"{what}: test coverage mean {block['mean']:.4f}, range {block['min']:.4f} to {block['max']:.4f} "
            "(what a new stretch of this video sees; the random split's guarantee is for exchangeable frames)")
