"""Run profiles of the study: how much data and how many predictions each one computes.

``egocp reproduce --profile NAME`` and the notebooks' ``profile`` parameter read the same
table, so a notebook run by hand with the profile of the last ``make reproduce`` reuses its
data and its cached predictions.

The image-based predictors set the budget on a CPU: LightGlue as the profiles run it
(:data:`FAST_LIGHTGLUE`: ALIKED features + a four-layer LightGlue; the quick profile's
:data:`QUICK_LIGHTGLUE` has three) needs about 0.25 s per
anchor and core at 228x128 for the three horizons where the targets are anchors too (DISK with
1024 keypoints about 0.8 s), MonoDepth2-style depth + PnP about 40 ms. Profiles
below ``full`` therefore evaluate them on every ``anchor_stride``-th frame (frame numbers
divisible by the stride, see :func:`egocp.predictors.base.thin_anchors`; MonoDepth2 also pools
its causal scale over every ``scale_stride``-th frame), while const-vel always sees every
anchor. Every table cell is computed in every profile; the captions state the frame counts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Profile", "PROFILES", "get_profile", "FAST_LIGHTGLUE", "QUICK_LIGHTGLUE"]


@dataclass(frozen=True)
class Profile:
    """One run profile.

    Attributes
    ----------
    name : str
    frames : int
        Synthetic frames per participant (before registration gaps).
    frames_overrides : dict of str to int
        Participants with another length (``full``: P01 as long as in EPIC-Fields).
    predictor_configs : dict of str to dict
        Predictors to run, in order, with their keyword arguments.
    horizons : tuple of int
        Horizons k in frames.
    stage1_stride, stage1_eval_stride : int
        Every n-th source anchor trains Stage 1 / the Bridge; the calibration/test anchors at
        every n-th frame number are embedded for the ``stage1`` row of the adaptive table.
    real_motion_horizons : tuple of int
        The const-vel horizons of the real-motion arm (``results/real_motion_coverage.csv``).
    real_motion_resamples : int
        Bootstrap resamples of each of its intervals.
    participant_pages : tuple of str or None
        The participants that get a ``01_gap`` page of their own (None: every participant of
        the data); the tables cover every participant either way.
    budget : str
        What the profile is for and how long it takes on 2 CPU cores.
    """

    name: str
    frames: int
    predictor_configs: dict
    frames_overrides: dict = field(default_factory=dict)
    horizons: tuple = (10, 20, 30)
    stage1_stride: int = 4
    stage1_eval_stride: int = 8
    participant_pages: tuple | None = None
    budget: str = ""
    real_motion_horizons: tuple = (10, 20, 30)
    real_motion_resamples: int = 1000

    @property
    def predictors(self) -> list:
        return list(self.predictor_configs)

    def frames_of(self, participant: str) -> int:
        """Synthetic frames of one participant."""
        return int(self.frames_overrides.get(participant, self.frames))

    def notebook_parameters(self) -> dict:
        """The papermill parameters this profile fixes (JSON-serialisable)."""
        return {"profile": self.name, "frames": self.frames,
                "predictors": self.predictors,
                "predictor_configs": {k: dict(v) for k, v in self.predictor_configs.items()},
                "horizons": list(self.horizons)}


#: LightGlue as the default profile runs it: ALIKED with its 192 strongest keypoints and the first four
#: of LightGlue's nine layers, without early stopping (``benchmarks/bench_predictors.py --only
#: lightglue-configs``: about 3x the anchors per second of DISK with 1024 keypoints on 2 cores at
#: 228x128, with the same median rotation error and fallback rate on a High-motion video), and an
#: essential matrix from 20 inliers instead of 30: on P01, P03 and P07 of the default world (every
#: 10th anchor) the fallbacks fall from 6.1% to 4.0% at k = 10 and from 26.4% to 21.2% at k = 30,
#: the median rotation error where it did not fall back from 0.77 to 0.79 deg (k = 10) and from
#: 1.14 to 1.22 deg (k = 30).
FAST_LIGHTGLUE = {"features": "aliked", "max_keypoints": 192, "detection_threshold": 0.0, "n_layers": 4,
                  "depth_confidence": -1, "min_inliers": 20}

#: The quick profile's LightGlue: :data:`FAST_LIGHTGLUE` with three layers instead of four. On
#: 150-frame videos of P02 and P07 (``bench_lightglue_configs`` of ``benchmarks/bench_predictors.py``
#: with ``{"n_layers": 3}``, "aliked-192 top-k L3 no-adapt" in its full set; 2026-12-24) it took
#: 0.225 and 0.184 CPU-s per anchor against 0.256 and 0.257 with four, with the same fallbacks
#: (0.0% and 3.6% against 0.0% and 3.4%) and median
#: rotation errors (0.0050 / 0.0219 deg against 0.0045 / 0.0219 at k = 10). The default keeps
#: four layers: its tables are the reference results, and the choice of four was measured at
#: its scale (see above).
QUICK_LIGHTGLUE = {**FAST_LIGHTGLUE, "n_layers": 3}

PROFILES = {
    "quick": Profile(
        "quick", frames=600,
        predictor_configs={"const-vel": {}, "lightglue": {**QUICK_LIGHTGLUE, "anchor_stride": 10},
                           "monodepth2": {"depth": "auto", "anchor_stride": 10, "scale_stride": 10}},
        stage1_eval_stride=16,
        participant_pages=("P05", "P07"),
        real_motion_horizons=(10,), real_motion_resamples=200,
        budget="continuous integration: 600 frames per participant, LightGlue (three layers) and MonoDepth2 on "
               "every 10th frame (about 20 calibration anchors in every within-participant cell), Stage 1 evaluated on "
               "every 16th test anchor as in the default profile; a page of its own for one Low and one High "
               "participant (P05, P07); about 6 minutes on 2 cores (docs/benchmarks.md has the measured stages)"),
    "default": Profile(
        "default", frames=3000,
        predictor_configs={"const-vel": {}, "lightglue": {**FAST_LIGHTGLUE, "anchor_stride": 20},
                           "monodepth2": {"depth": "auto", "anchor_stride": 20, "scale_stride": 20}},
        stage1_eval_stride=16,
        budget="`make reproduce`: 3000 frames per participant, LightGlue and MonoDepth2 on every 20th frame "
               "(the same anchors, so the two are compared on the same frames; 150 per participant and "
               "horizon), Stage 1 evaluated on every 16th test anchor; within 15 minutes on 2 cores from a "
               "fresh clone (docs/benchmarks.md has the measured stages)"),
    "full": Profile(
        "full", frames=20000, frames_overrides={"P01": 56000},
        predictor_configs={"const-vel": {}, "lightglue": {}, "monodepth2": {"depth": "auto"}},
        stage1_stride=2, stage1_eval_stride=4,
        budget="paper scale: 20000 frames per participant (P01: 56000), every anchor of every predictor; "
               "hours on a CPU, use a GPU or a Dask cluster (--scheduler)"),
}


def get_profile(name: str) -> Profile:
    """A profile by name, or a ``ValueError`` listing the names."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"profile: expected one of {sorted(PROFILES)}, got {name!r}") from None
