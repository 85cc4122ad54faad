"""Print the micromechanical predictions for a run beside its measured moduli.

  diskpile theory RUN.h5 [--slice-dmax 1.5]

Rows: the measurement, the frozen contact network (exact linear response, measured with
the same code), mean strain (Voigt: the correct form and the paper's printed formula, a
factor 2 lower), uniform stress, and the anisotropic Voigt tensor; columns nu, E', C22',
C12' in the paper's units and the ratio E_prediction / E_measured.
"""

from __future__ import annotations

import argparse

from diskpile.cli.analyse import add_options, options

__all__ = ["add_arguments", "run", "table"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5 and the slice and margin options."""
    add_options(parser)


def table(r: dict) -> list[str]:
    """The prediction table of an analysis result dict."""
    th = r["theory"]
    rows = [("measured (DEM)", r["poisson_ratio"], r["youngs_modulus"], r["C22"], r["C12"]),
            ("frozen network", r["poisson_ratio_frozen_network"],
             r["youngs_modulus_frozen_network"], r["C22_frozen_network"],
             r["C12_frozen_network"])]
    for key, label in (("voigt", "Voigt (correct)"),
                       ("voigt_paper_formula", "Voigt (paper's formula)"),
                       ("uniform_stress", "uniform stress")):
        t = th[key]
        rows.append((label, t["nu"], t["E"], t["M"], t["lambda"]))
    rows.append(("Voigt, anisotropic", float("nan"), float("nan"), r["C22_voigt_anisotropic"],
                 r["C12_voigt_anisotropic"]))
    out = [f"{'':26}{'nu':>8}{'E':>10}{'C22':>10}{'C12':>10}{'E/E_meas':>10}"]
    for label, nu, e, c22, c12 in rows:
        out.append(f"{label:<26}{nu:>8.3f}{e:>10.4g}{c22:>10.4g}{c12:>10.4g}"
                   f"{e / r['youngs_modulus']:>10.3f}")
    out.append(f"moduli in {r['units']['stress']}")
    return out


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile theory``."""
    from diskpile.analysis import analyse

    results, _ = analyse(args.run_file, options(args))
    print("\n".join(table(results)))
    return 0
