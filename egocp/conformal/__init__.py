"""Conformal prediction for pose scores: split, normalized, Mondrian, weighted and online.

- :mod:`egocp.conformal.split`: the exact conformal rank and quantile, :class:`SplitCP`
  (standard, normalized by a difficulty ``sigma``, Mondrian over bins);
- :mod:`egocp.conformal.metrics`: coverage, coverage by quantile bins of a stratifier, the
  paper's Q4 identity, region sizes in degrees and translation units;
- :mod:`egocp.conformal.weighted`: weighted split CP under covariate shift (likelihood
  ratios from a classifier; needs ``egocp[learn]``);
- :mod:`egocp.conformal.online`: adaptive conformal inference for streams;
- :mod:`egocp.conformal.box`: :class:`BoxCP`, rotation and centre bounds that hold jointly
  (one threshold on a max-normalised score).
- :mod:`egocp.conformal.strata`: test coverage per calibration-edged stratum of a difficulty
  known before the outcome, with block-bootstrap intervals in time
  (:mod:`egocp.conformal.block_length`: the blocks' length).
- :mod:`egocp.conformal.resampled`: :func:`recalibrated_coverage_interval`, coverage overall and
  per calibration-edged stratum with intervals that resample the calibration part with the test
  part (blocks in time, or whole videos / participants where a part has at least 8), the
  threshold and the stratum edges recomputed in every replicate as :class:`SplitCP` computes
  them; :func:`block_sensitivity` at fixed blocks; :func:`paired_difference` of two methods;
- :mod:`egocp.conformal.resampled_methods`: :func:`recalibrated_methods`, the same for several
  methods on the same rows, on one set of resamples (paired differences between any two);
- :mod:`egocp.conformal.calibration_block`: :func:`calibration_block_length`, the block chosen
  on the calibration part (autocorrelation of the leave-block-out miss indicator, or of the
  score where there are too few misses, capped at a quarter of the shorter part);
- :mod:`egocp.conformal.verdicts`: three-outcome verdicts over a family of cells ("holds",
  "equivalent" within a margin by two one-sided tests, "cannot tell") from estimates and
  bootstrap standard errors, Holm-corrected; :func:`verdict_sentence` for "holds in N of M".

Names are imported on first use, so ``import egocp.conformal`` costs numpy only.
"""

from egocp._lazy import lazy_exports

_SPLIT = ["alpha_fraction", "conformal_rank", "min_calibration_size", "conformal_quantile", "expected_coverage", "SplitCP"]
_METRICS = ["coverage", "quantile_bins", "fit_bin_edges", "assign_bins", "stratified_coverage", "q4_identity",
            "RegionSize", "region_size"]
_STRATA = ["conditional_coverage", "calibration_edges", "ConditionalCoverage", "StratumCoverage"]
_RESAMPLED = ["recalibrated_coverage_interval", "block_sensitivity", "paired_difference", "resample_part",
              "RecalibratedCoverage", "ResampledCoverage", "PartResampling"]
_BLOCK = ["calibration_block_length", "leave_block_out_misses", "BlockLength"]
_VERDICTS = ["family_verdicts", "one_sided_p", "tost_p", "holm", "count_verdicts", "verdict_sentence", "Verdicts",
             "VerdictCounts"]

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {**{n: "egocp.conformal.split" for n in _SPLIT}, **{n: "egocp.conformal.metrics" for n in _METRICS},
     **{n: "egocp.conformal.box" for n in ("BoxCP", "BoxRegion")},
     **{n: "egocp.conformal.strata" for n in _STRATA}, "automatic_block_length": "egocp.conformal.block_length",
     **{n: "egocp.conformal.resampled" for n in _RESAMPLED},
     **{n: "egocp.conformal.resampled_methods" for n in ("recalibrated_methods", "MethodRows")},
     **{n: "egocp.conformal.calibration_block" for n in _BLOCK},
     **{n: "egocp.conformal.verdicts" for n in _VERDICTS}},
)
