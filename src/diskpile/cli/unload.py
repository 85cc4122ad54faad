"""Unloading-reloading cycles of growing amplitude: the onset of irreversibility.

  diskpile unload RUN.h5 --factors 0.99,0.98,0.95,0.9 --out DIR [--cycle]
                  [--mode step|ramp] [--ramp-time S] [--threshold 0.05]
                  [--dissipation-threshold 0.1] [--slice-dmax 1.5] [--margin-dmax M]
                  [--quiet]

From RUN.h5's "before" state, for each gravity factor (strictly decreasing, in (0, 1)):
gravity times the factor, relaxed to rest (DIR/f_<factor>/unload/run.h5), and with
--cycle back to g and relaxed again (DIR/f_<factor>/reload/run.h5); each resumable and
reused like ``diskpile run``; each change of gravity at once (--mode step, the paper's)
or linearly over --ramp-time seconds (--mode ramp; default: the run's [perturb]).
Writes DIR/unload.json: per factor the secant modulus E' (DEM, frozen network and the
incremental quasi-static path), the elastic strain, with --cycle the residual strain and its
fraction of the elastic one, contacts opened, closed and sliding, the dissipated energy;
and the ``onset``, the unloading where the residual fraction first exceeds --threshold,
and ``onset_dissipation``, where the cycle's dissipation first exceeds its two steps' by
--dissipation-threshold (docs/unloading.md: the robust one); the figures DIR/unload.png
and DIR/unload_contacts.png.

Room: the ``diskpile unload`` subcommand (arguments and one library call). Imports
``cli.analyse``, ``cli.main``, ``unload``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.analyse import add_options, options

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --factors, --out, --cycle, --threshold, the analysis options, --quiet."""
    add_options(parser)
    parser.add_argument("--factors", required=True,
                        help="gravity factors, comma-separated, strictly decreasing in (0, 1)")
    parser.add_argument("--out", required=True, help="folder of the cycles and unload.json")
    parser.add_argument("--cycle", action="store_true",
                        help="reload to g after each unloading (residual strain, dissipation)")
    parser.add_argument("--mode", choices=("step", "ramp"), default=None,
                        help="change gravity at once or over --ramp-time (default: the "
                             "run's [perturb] mode)")
    parser.add_argument("--ramp-time", type=float, default=None,
                        help="duration of each ramp [s] (default: the run's [perturb])")
    parser.add_argument("--threshold", type=float, default=0.05,
                        help="residual fraction of the elastic strain that marks the onset "
                             "(default 0.05)")
    parser.add_argument("--dissipation-threshold", type=float, default=0.1,
                        help="excess of the cycle's dissipation over its steps' that marks "
                             "the onset_dissipation (default 0.1)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile unload``."""
    from diskpile import unload
    from diskpile.cli.main import CLIError

    try:
        factors = [float(f) for f in args.factors.split(",") if f.strip()]
    except ValueError:
        raise CLIError(f"--factors {args.factors!r}: expected comma-separated numbers") \
            from None
    for name in ("threshold", "dissipation_threshold"):
        if not getattr(args, name) > 0:
            raise CLIError(f"--{name.replace('_', '-')} must be positive, got "
                           f"{getattr(args, name)}")
    if args.ramp_time is not None and not args.ramp_time >= 0:
        raise CLIError(f"--ramp-time must be >= 0, got {args.ramp_time}")
    r = unload.sweep(args.run_file, args.out, factors, cycle=args.cycle,
                     options=options(args), threshold=args.threshold,
                     dissipation_threshold=args.dissipation_threshold, mode=args.mode,
                     ramp_time=args.ramp_time, quiet=args.quiet)
    nan = float("nan")
    print(f"  {'factor':>7} {'E_secant':>10} {'E_frozen':>10} {'E_increm':>10} {'opened':>6} "
          f"{'closed':>6} {'sliding':>7} {'residual':>9} {'dissipated':>11}")
    for s in r["steps"]:
        res = s.get("residual_fraction", nan)
        print(f"  {s['factor']:>7.4g} {s.get('secant_modulus', nan):>10.4g} "
              f"{s.get('secant_modulus_frozen_network', nan):>10.4g} "
              f"{s.get('secant_modulus_incremental', nan):>10.4g} "
              f"{s.get('opened', 0):>6} {s.get('closed', 0):>6} {s.get('sliding', 0):>7} "
              f"{res:>9.3g} {s.get('dissipated_energy', nan):>11.3g}")
    for key, what in (("onset", f"residual > {args.threshold:g} of the elastic one"),
                      ("onset_dissipation", f"dissipation > {r['dissipation_baseline']:g} + "
                       f"{args.dissipation_threshold:g} x the increment's elastic energy")):
        v = r[key]
        print(f"{key} ({what}): {'none in the range' if v is None else format(v, '.3g')}")
    b = r["incremental"]["breakdown"]
    print("incremental path: " + ("no mechanism in the range" if b is None else
                                  f"meets a mechanism at {100 * b:.3g} % unloading"))
    print(f"wrote {args.out}/unload.json")
    return 0
