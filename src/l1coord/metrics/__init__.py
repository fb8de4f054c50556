"""Metrics of tracking and coordination; each documents its formula and source."""

from .tracking import (control_effort, control_range, error_after, high_frequency_content,
                       max_abs_error, peak_abs, signal_range)

__all__ = ["control_effort", "control_range", "error_after", "high_frequency_content",
           "max_abs_error", "peak_abs", "signal_range"]
