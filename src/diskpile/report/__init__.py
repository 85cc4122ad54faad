"""Figures and a paper-vs-diskpile report of one run (``diskpile report``).

:func:`~diskpile.report.report.write_report` analyses a run (or reuses the analysis a
previous report of the same run file stored) and writes ``figures/`` (Figs. 1-8 of the
paper and a Fig. 9 of the density profile, as PNG and PDF), ``results.json``,
``slices.csv``, ``report.md`` and a self-contained ``report.html``. The ensemble's report
(:mod:`diskpile.ensemble`) draws the profile figures with the same functions, with +-1 std
bands.

Room: the one-pile report and its figures. Imports ``report.figures``, ``report.report``.
"""

from .figures import FIGURES, PROFILE_FIGURES, make_figures
from .report import PAPER, cached_analysis, run_results, write_report

__all__ = ["FIGURES", "PAPER", "PROFILE_FIGURES", "cached_analysis", "make_figures",
           "run_results", "write_report"]
