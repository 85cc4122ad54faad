"""Long-run soak: 10^7 steps of a 2,000-disk pile at rest with checkpoints, watching the
memory and the diagnostics. Not part of the test suite (about 10 minutes on one core).

Run from the repository root::

    .venv/bin/python benchmarks/soak.py                               # 1e7 steps, print
    .venv/bin/python benchmarks/soak.py --write BENCHMARKS.md         # and record it
    .venv/bin/python benchmarks/soak.py --steps 200000 --samples 40 --checkpoints 8

The pile is the settled, cached 2,000-disk static pile of ``benchmarks/engine.py`` (100
D_max wide, 20 layers, Table-1 law). The engine steps it at the paper's dt = 3.16e-7 s in
``--samples`` chunks; after each, the process's resident memory (VmRSS) and the
diagnostics (energies, unbalanced force ratio, contacts, sliding) are sampled. Every
``--checkpoints``-th of the run the state is written as a run file checkpoint
(:func:`diskpile.runfile.write_run`, status "running"), read back with its checksums, checked
bit for bit against the engine's state, and the run continues from the loaded state (the
resume path). Exit status 1 when memory grows or the diagnostics drift beyond the limits
printed with the table.
"""

from __future__ import annotations

import argparse
import datetime
import resource
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from engine import DT, G, emit, machine, pile

from diskpile import config
from diskpile.diagnostics import diagnostics
from diskpile.native import Engine
from diskpile.runfile import load_run, write_run
from diskpile.law import ContactLaw

START, END = "<!-- bench:soak:start -->", "<!-- bench:soak:end -->"
N_DISKS = 2000
#: limits of the verdict: resident memory growth after the first checkpoint [MiB], and
#: the drift of the total energy relative to the elastic energy stored in the pile [-]
MAX_RSS_GROWTH_MIB = 8.0
MAX_ENERGY_DRIFT = 1e-3
FIELDS = ("kinetic", "elastic", "potential", "unbalanced", "contacts", "sliding")


def rss_mib() -> float:
    """Resident memory of this process [MiB] (VmRSS; the peak where /proc is missing)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def soak(steps: int, samples: int, checkpoints: int, threads: int, out: Path, log):
    """Step the pile; returns (sample rows, checkpoints written, steps, wall seconds)."""
    law = ContactLaw()
    st = pile(N_DISKS, log)
    cfg = config.RunConfig(
        particles=config.ParticlesConfig(n=st.n),
        box=config.BoxConfig(width_dmax=st.box.width / config.RunConfig().d_max),
        integration=config.IntegrationConfig(dt=DT, threads=threads),
        output=config.OutputConfig(checkpoint_every=max(1, steps // checkpoints)))
    toml = config.dumps(cfg)
    eng = Engine(st, law, dt=DT, gravity=G, threads=threads)
    chunk = max(1, steps // samples)
    every = max(1, samples // checkpoints)
    rows, diag, written = [], {k: [] for k in ("step",) + FIELDS}, 0
    t0 = time.perf_counter()
    for k in range(1, samples + 1):
        eng.advance(chunk)
        s = eng.state()
        d = diagnostics(s, law, G)
        for f in diag:
            diag[f].append(getattr(d, f))
        if k % every == 0 or k == samples:
            path = write_run(out / "run.h5", status="running", config=toml, seed=cfg.seed,
                             progress={"stage": "soak", "sample": k}, stages={},
                             diagnostics=diag, current=s)
            back = load_run(path).current
            for name in ("pos", "vel", "omega", "force"):
                if not np.array_equal(getattr(back, name), getattr(s, name)):
                    raise SystemExit(f"checkpoint {written + 1}: {name} did not read back")
            eng = Engine(back, law, dt=DT, gravity=G, threads=threads)
            written += 1
        rows.append({"step": d.step - st.step, "wall": time.perf_counter() - t0,
                     "rss": rss_mib(),
                     "checkpoints": written, **{f: getattr(d, f) for f in FIELDS}})
        if k % max(1, samples // 10) == 0:
            log(f"  step {rows[-1]['step']:,}: RSS {rows[-1]['rss']:.1f} MiB, "
                f"KE {d.kinetic:.3e} J, "
                f"unbalanced {d.unbalanced:.2e}, contacts {d.contacts}")
    return rows, written, chunk * samples, time.perf_counter() - t0


def verdict(rows) -> tuple[dict, bool]:
    """The figures of merit and whether they are within the limits."""
    first_ckpt = next(r for r in rows if r["checkpoints"] >= 1)
    energy = np.array([r["kinetic"] + r["elastic"] + r["potential"] for r in rows])
    rss = np.array([r["rss"] for r in rows])
    contacts = np.array([r["contacts"] for r in rows])
    figures = {
        "rss_first": rss[0], "rss_after_first_checkpoint": first_ckpt["rss"],
        "rss_last": rss[-1], "rss_max": rss.max(),
        "rss_growth": rss[-1] - first_ckpt["rss"],
        "energy_drift": (energy[-1] - energy[0]) / rows[0]["elastic"],
        "energy_span": (energy.max() - energy.min()) / rows[0]["elastic"],
        "kinetic_max": max(r["kinetic"] for r in rows),
        "unbalanced_max": max(r["unbalanced"] for r in rows),
        "contacts": (int(contacts.min()), int(contacts.max())),
        "sliding_max": max(r["sliding"] for r in rows)}
    ok = (figures["rss_growth"] <= MAX_RSS_GROWTH_MIB
          and abs(figures["energy_drift"]) <= MAX_ENERGY_DRIFT)
    return figures, ok


def report(rows, written, steps, wall, threads, command) -> tuple[str, bool]:
    fig, ok = verdict(rows)
    pick = sorted({0, len(rows) - 1, *np.linspace(0, len(rows) - 1, 9).astype(int)})
    lines = [START, "## Soak: a long run at rest (`benchmarks/soak.py`)", "",
             f"- command: `{command}`", f"- date: {datetime.date.today().isoformat()}",
             f"- machine: {machine()}; {threads} thread(s)",
             f"- {N_DISKS}-disk static pile of `benchmarks/engine.py`, dt = {DT:g} s, "
             f"{steps:,} steps in {len(rows)} samples, {written} checkpoints written, "
             f"read back bit for bit and resumed from; {wall:.0f} s wall "
             f"({N_DISKS * steps / wall / 1e6:.1f} M particle-steps/s)", "",
             "| step | wall [s] | RSS [MiB] | KE [J] | elastic [J] | potential - first [J] "
             "| unbalanced | contacts | sliding |", "|---|---|---|---|---|---|---|---|---|"]
    for k in pick:
        r = rows[k]
        lines.append(f"| {r['step']:,} | {r['wall']:.0f} | {r['rss']:.1f} | "
                     f"{r['kinetic']:.2e} | {r['elastic']:.5e} | "
                     f"{r['potential'] - rows[0]['potential']:+.2e} | {r['unbalanced']:.1e} "
                     f"| {r['contacts']} | {r['sliding']} |")
    lines += ["", f"Memory: {fig['rss_first']:.1f} MiB at the first sample, "
              f"{fig['rss_after_first_checkpoint']:.1f} after the first checkpoint, "
              f"{fig['rss_last']:.1f} at the end (max {fig['rss_max']:.1f}): growth "
              f"{fig['rss_growth']:+.1f} MiB (limit {MAX_RSS_GROWTH_MIB:g}). Total energy "
              f"drift {fig['energy_drift']:+.2e} of the elastic energy (span "
              f"{fig['energy_span']:.2e}; limit {MAX_ENERGY_DRIFT:g}); largest KE "
              f"{fig['kinetic_max']:.2e} J, unbalanced ratio <= {fig['unbalanced_max']:.1e}, "
              f"contacts {fig['contacts'][0]}-{fig['contacts'][1]}, sliding <= "
              f"{fig['sliding_max']}. Verdict: {'pass' if ok else 'FAIL'}.", END]
    return "\n".join(lines), ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, default=1e7, help="steps in all (default 1e7)")
    ap.add_argument("--samples", type=int, default=200, help="memory/diagnostics samples")
    ap.add_argument("--checkpoints", type=int, default=20, help="checkpoints in all")
    ap.add_argument("--threads", type=int, default=1, help="engine threads (default 1)")
    ap.add_argument("--out", type=Path, help="folder of the checkpoint (default: a temp)")
    ap.add_argument("--write", type=Path, help="record the section in this Markdown file")
    args = ap.parse_args(argv)
    if not (args.steps >= args.samples >= args.checkpoints >= 1):
        ap.error("need --steps >= --samples >= --checkpoints >= 1")

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        rows, written, steps, wall = soak(int(args.steps), args.samples, args.checkpoints,
                                          args.threads, out, log)
    command = shlex.join(["python", "benchmarks/soak.py", *sys.argv[1:]])
    text, ok = report(rows, written, steps, wall, args.threads, command)
    emit(text, args.write, START, END)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
