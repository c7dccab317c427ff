"""Forecasting from a lone trajectory: const-vel forecasts at a horizon and their regions.

:func:`run_forecast` takes one :class:`ForecastOptions` (checked when made, errors naming the
field) and returns a :class:`ForecastResult`: the trajectory resampled at its own rate,
constant-velocity forecasts ``k`` frames ahead, their geodesic scores, a split-CP region with
its coverage per calibration-edged quartile of a causal difficulty, and optionally an online
region (:class:`OnlinePoseCP`, delayed-feedback ACI or conformal PID) along the test forecasts,
each truth arriving ``k`` frames after its forecast. ``egocp forecast`` is its command line.

numpy and scipy only.
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "ForecastOptions": "egocp.forecast.options",
        "ForecastResult": "egocp.forecast.result",
        "OnlineSummary": "egocp.forecast.result",
        "run_forecast": "egocp.forecast.run",
        "frame_rate": "egocp.forecast.run",
        "OnlinePoseCP": "egocp.forecast.online_pose",
        "OnlineRegion": "egocp.forecast.online_pose",
        "OnlineRun": "egocp.forecast.online_pose",
        "forecast_table": "egocp.forecast.outputs",
        "forecast_figure": "egocp.forecast.outputs",
    },
)
