"""The synthetic world's motion checks from the generator's poses alone (no rendering).

``python benchmarks/world_motion.py [--profile quick default] [--seed 0]`` generates every
participant at the profile's length as ``egocp reproduce`` does (poses only), and prints per
participant the p50/p90 angular and linear speed, rho(displacement, const-vel score) at k = 10,
the median const-vel calibration score at k = 10 (:func:`egocp.study.protocol.motion_groups`),
and every motion, head-worn and ordering check of :mod:`egocp.study.world` that fails. A
profile takes seconds, so the motion knobs of :mod:`egocp.data.synthetic.motion` can be tuned
without a full run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path


def world_motion(profile: str, seed: int = 0):
    """Participant statistics and the world checks that need no predictor, for one profile.

    Returns
    -------
    motion, rule, checks : pandas.DataFrame
        :func:`egocp.study.world.participant_motion`, :func:`egocp.study.protocol.motion_groups`
        and :func:`egocp.study.world.world_checks` of the two.
    """
    from egocp.data import load_epic_fields
    from egocp.data.synthetic import read_metadata
    from egocp.study import world
    from egocp.study.protocol import motion_groups
    from egocp.study.run.pipeline import ensure_synthetic
    from egocp.study.run.profiles import get_profile

    prof = get_profile(profile)
    from egocp.data.synthetic.generate import PARTICIPANTS

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        ensure_synthetic(root, PARTICIPANTS, prof.frames_of, seed, log=lambda m: None, progress=False)
        data, meta = load_epic_fields(root), read_metadata(root)
    groups = {p: i["group"] for p, i in meta["participants"].items()}
    motion = world.participant_motion(data, groups, length_unit_mm=meta["score_unit_mm"])
    rule = motion_groups(data)
    return motion, rule, world.world_checks(motion, rule)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", nargs="+", default=["quick", "default"])
    ap.add_argument("--seed", type=int, nargs="+", default=[0])
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    bad = 0
    for seed in args.seed:
        for profile in args.profile:
            t0 = time.perf_counter()
            motion, rule, checks = world_motion(profile, seed)
            med = rule.set_index("participant").median_calibration_score
            print(f"== {profile} (seed {seed}, {time.perf_counter() - t0:.0f} s)")
            cols = ["source", "group", "angular_median", "angular_p90", "linear_median", "linear_p90",
                    "rho_displacement_score_10"]
            table = motion[cols].set_index("source").assign(median_score_10=med)
            print(table.round(2).to_string())
            failed = checks[checks.ok == False]  # noqa: E712
            bad += len(failed)
            print(f"{len(checks) - len(failed)} of {len(checks)} checks pass")
            if len(failed):
                print(failed.to_string())
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
