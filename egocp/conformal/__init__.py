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

Names are imported on first use, so ``import egocp.conformal`` costs numpy only.
"""

from egocp._lazy import lazy_exports

_SPLIT = ["alpha_fraction", "conformal_rank", "min_calibration_size", "conformal_quantile", "expected_coverage", "SplitCP"]
_METRICS = ["coverage", "quantile_bins", "fit_bin_edges", "assign_bins", "stratified_coverage", "q4_identity",
            "RegionSize", "region_size"]
_STRATA = ["conditional_coverage", "calibration_edges", "ConditionalCoverage", "StratumCoverage"]

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {**{n: "egocp.conformal.split" for n in _SPLIT}, **{n: "egocp.conformal.metrics" for n in _METRICS},
     **{n: "egocp.conformal.box" for n in ("BoxCP", "BoxRegion")},
     **{n: "egocp.conformal.strata" for n in _STRATA}, "automatic_block_length": "egocp.conformal.block_length"},
)
