"""Self-contained HTML calibration reports (`handeye report`)."""

from handeye.report.html import render_report, write_report

__all__ = ["render_report", "write_report"]
