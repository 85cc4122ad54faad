"""Figures and a paper-vs-diskpile report of one run (``diskpile report``).

:func:`~diskpile.report.report.write_report` analyses a run and writes ``figures/``
(Figs. 1-8 of the paper as PNG and PDF), ``results.json``, ``report.md`` and a
self-contained ``report.html``.
"""

from .figures import FIGURES, make_figures
from .report import PAPER, write_report

__all__ = ["FIGURES", "PAPER", "make_figures", "write_report"]
