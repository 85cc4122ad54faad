"""Print the theory ladder for a run beside its measured moduli.

  diskpile theory RUN.h5 [--slice-dmax 1.5]

Rows, stiffest first (docs/theory.md): mean strain (Voigt) isotropic and anisotropic,
particle fluctuation, pair fluctuation, the frozen contact network (exact linear
response, measured with the DEM's code), the unilateral network, uniform stress, the
paper's printed Voigt formula (a factor 2 low), and the DEM; columns nu, E', C22', C12' in
the paper's units with their jackknife errors, and the DEM's E' over each prediction's,
paired by column where the prediction has columns.

Room: the ``diskpile theory`` subcommand (arguments and one library call). Imports
``analysis``, ``cli.analyse``, ``results``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.analyse import add_options, options
from diskpile.results import LADDER as RESULTS_LADDER

__all__ = ["add_arguments", "run", "table"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5 and the slice and margin options."""
    add_options(parser)


#: the table's rows: (label, key tail of the results' E', nu, C22, C12): the ladder
#: (:data:`diskpile.results.LADDER`), the paper's Voigt formula and the DEM
LADDER = (*RESULTS_LADDER, ("Voigt, paper's formula", "_voigt_paper_formula"),
          ("measured (DEM)", ""))


def _pm(r: dict, key: str, fmt: str) -> str:
    v, e = r.get(key, float("nan")), r.get(f"{key}_err")
    return f"{v:{fmt}}" + (f" +- {e:{fmt}}" if e is not None and e == e else "")


def _ratio(r: dict, tail: str) -> str:
    """DEM E' / the prediction's, with its paired error where it has one."""
    key = f"ratio_measured_to{tail}"
    if key in r:
        return _pm(r, key, ".3f")
    if tail == "":
        return "1"
    if tail == "_voigt":          # paired as Voigt / DEM
        v, e = r["ratio_voigt_to_measured"], r["ratio_voigt_to_measured_err"]
        return f"{1 / v:.3f} +- {e / v**2:.3f}"
    return f"{r['youngs_modulus'] / r[f'youngs_modulus{tail}']:.3f}"


def table(r: dict) -> list[str]:
    """The ladder table of an analysis result dict."""
    th = r["theory"]
    iso = {"_voigt": th["voigt"], "_uniform_stress": th["uniform_stress"],
           "_voigt_paper_formula": th["voigt_paper_formula"]}
    out = [f"{'':24}{'nu':>16}{'E':>20}{'C22':>10}{'C12':>10}{'E_DEM/E':>18}"]
    for label, tail in LADDER:
        c22, c12 = (iso[tail]["M"], iso[tail]["lambda"]) if tail in iso \
            else (r[f"C22{tail}"], r[f"C12{tail}"])
        out.append(f"{label:<24}{_pm(r, f'poisson_ratio{tail}', '.3f'):>16}"
                   f"{_pm(r, f'youngs_modulus{tail}', '.4g'):>20}{c22:>10.4g}{c12:>10.4g}"
                   f"{_ratio(r, tail):>18}")
    out.append(f"moduli in {r['units']['stress']}; errors: jackknife over "
               f"{r['jackknife_columns']} columns (ratios paired by column)")
    return out


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile theory``."""
    from diskpile.analysis import analyse

    results, _ = analyse(args.run_file, options(args))
    print("\n".join(table(results)))
    return 0
