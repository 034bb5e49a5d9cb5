"""Reports and audits: gather every engine's results into one verdict table, figures and text."""

from __future__ import annotations

from .build import ReportResult, build_report

__all__ = ["ReportResult", "build_report"]
