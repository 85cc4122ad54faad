"""Reproduce the paper over an ensemble of piles: one per seed, with mean +- std.

  diskpile reproduce [CONFIG] --out DIR [--seeds 8] [--first-seed S] [--dt DT] [--jobs J]
                     [--slice-dmax 1.5] [--no-pile-reports] [--elastic]
                     [--unload [step|ramp]] [--backend lammps [--np N]]

Runs the protocol for seeds S, S+1, ..., S+N-1 (S defaults to CONFIG's seed) in DIR/seed_<s>/
(resumable: started again, it resumes unfinished piles and reuses finished ones), writes each
pile's report into DIR/seed_<s>/report/ (not with --no-pile-reports) and the ensemble's
DIR/results.json, DIR/slices.csv, the profile figures with +-1 std bands in DIR/figures/,
DIR/report.md and DIR/report.html.
Without CONFIG it uses the built-in defaults (the paper's Table 1). With --elastic, each
pile's full elastic tensor is measured too (``diskpile elastic``: the shear and lateral
load cases in DIR/seed_<s>/elastic/, native engine), and DIR/elastic.json and
DIR/elastic.md hold its mean +- sem over the piles whose three cases are elastic; then
the response to a point force (``diskpile point-load``, 4 positions a pile, in
DIR/seed_<s>/point_load/), with the ensemble's profiles in DIR/point_load.json and
DIR/point_load.png. With --unload, each pile's unloading-reloading cycles (``diskpile
unload`` at the factors 0.99 ... 0.5, in DIR/seed_<s>/unload/), summarised in
DIR/unload.json, DIR/unload.png and DIR/unload_contacts.png; with --unload ramp, each
change of gravity a ramp (``[perturb] ramp_time``) instead of a step, in
DIR/seed_<s>/unload_ramp/ and DIR/unload_ramp.*. Exit
status 0 when every pile came to rest, 1 when one did not, 2 on bad input, 130 when
interrupted.

Room: the ``diskpile reproduce`` subcommand (arguments and one library call). Imports
``analysis``, ``anisotropy``, ``cli.main``, ``cli.run``, ``config``, ``ensemble``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.run import add_backend, backend_options

__all__ = ["add_arguments", "check_counts", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG, --out, --seeds, --first-seed, --dt, --jobs, --slice-dmax, --elastic, the
    backend."""
    parser.add_argument("config", nargs="?", default=None,
                        help="TOML run configuration (default: the built-in paper's Table 1)")
    parser.add_argument("--out", required=True, help="ensemble folder (created)")
    parser.add_argument("--seeds", type=int, default=8, help="number of piles (default 8)")
    parser.add_argument("--first-seed", type=int, default=None,
                        help="first seed (default: the configuration's seed)")
    parser.add_argument("--dt", type=float, default=None,
                        help="time step [s] (overrides integration.dt)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--slice-dmax", type=float, default=1.5,
                        help="slice width and fit margins in largest diameters (default 1.5)")
    parser.add_argument("--no-pile-reports", action="store_true",
                        help="skip the per-pile reports (a third of an ensemble's time; "
                             "diskpile report makes one later)")
    parser.add_argument("--elastic", action="store_true",
                        help="also measure each pile's full elastic tensor (diskpile elastic)")
    parser.add_argument("--unload", nargs="?", const="step", choices=("step", "ramp"),
                        default=None,
                        help="also run each pile's unloading-reloading cycles (diskpile "
                             "unload), each change of gravity a step (default) or a ramp")
    add_backend(parser)


def check_counts(args: argparse.Namespace, flag: str, workers: int) -> None:
    """--seeds, the worker count ``workers`` of option ``flag``, --dt and --slice-dmax of an
    ensemble command (CLIError naming the option)."""
    from diskpile.cli.main import CLIError

    if args.seeds < 1:
        raise CLIError(f"--seeds must be >= 1, got {args.seeds}")
    if workers < 1:
        raise CLIError(f"{flag} must be >= 1, got {workers}")
    if args.dt is not None and not args.dt > 0:
        raise CLIError(f"--dt must be positive, got {args.dt}")
    if not args.slice_dmax > 0:
        raise CLIError(f"--slice-dmax must be positive, got {args.slice_dmax}")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile reproduce``."""
    from pathlib import Path

    from diskpile.analysis import Options
    from diskpile.config import RunConfig, load
    from diskpile.ensemble import run_ensemble, table

    check_counts(args, "--jobs", args.jobs)
    cfg = RunConfig() if args.config is None else load(args.config)
    first = cfg.seed if args.first_seed is None else args.first_seed
    seeds = range(first, first + args.seeds)
    out = Path(args.out)

    def progress(seed, status):
        print(f"seed {seed}: {status} ({out / f'seed_{seed}'})", flush=True)

    opts = Options(args.slice_dmax, args.slice_dmax, args.slice_dmax)
    summary = run_ensemble(cfg, out, seeds, jobs=args.jobs, dt=args.dt, options=opts,
                           progress=progress, lammps=backend_options(args),
                           report=not args.no_pile_reports,
                           elastic=args.elastic, unload=args.unload)
    rows = [("quantity", "paper", "mean +- sem (n)", "std")] + table(summary)
    w0, w1, w2 = (max(len(r[i]) for r in rows) for i in range(3))
    for q, p, m, sd in rows:
        print(f"  {q:<{w0}}  {p:>{w1}}  {m:<{w2}}  {sd}")
    if "elastic" in summary:
        import json

        from diskpile import anisotropy

        print(anisotropy.markdown(json.loads((out / anisotropy.FILE).read_text())), end="")
        print(f"wrote {out / 'elastic.json'}, {out / 'point_load.json'} and "
              f"{out / 'point_load.png'} ({summary['elastic']['tensor_piles']} and "
              f"{summary['elastic']['point_load_piles']} elastic piles)")
    if "unload" in summary:
        u = summary["unload"]
        for key, what in (("onset_dissipation", "onset of dissipation"),
                          ("incremental_breakdown", "the quasi-static path's breakdown")):
            on = u[key]
            print(f"unloading ({u['mode']}): {what} {100 * on['mean']:.3g} % (sem "
                  f"{100 * (on['sem'] or float('nan')):.2g} %, {on['n']} piles, "
                  f"{on['never']} never)")
        print(f"wrote {out / u['file']} and its figures")
    print(f"wrote {out / 'report.md'}, {out / 'results.json'}, {out / 'slices.csv'} and "
          f"the figures in {out / 'figures'}" + ("" if args.no_pile_reports else
                                                  f"; per-pile reports in {out}/seed_<s>/report/"))
    print(f"report: {out / 'report.html'}")
    return 0 if all(s == "complete" for s in summary["status"].values()) else 1
