"""egocp: conformal prediction regions for egocentric camera poses on SE(3).

The package turns any camera-pose estimator into one that reports a region with a
finite-sample coverage guarantee. Sub-packages follow the one-way import arrow
``geometry <- conformal <- data <- predictors <- difficulty <- experiments``.
"""

__version__ = "0.1.0"
