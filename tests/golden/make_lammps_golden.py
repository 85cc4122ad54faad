"""Write the golden LAMMPS files that tests/test_lammps_golden.py checks without LAMMPS.

What it writes, into tests/golden/lammps/:

* ``small/``: ``in.diskpile`` and ``layer_0.data`` .. ``layer_5.data``, the deck and data
  files of the whole protocol of the 60-disk pile ``configs/small.toml``;
* ``run/``: ``in.diskpile`` of the same pile with ``relax.max_time`` cut to 0.01 s
  (:data:`RUN_OVERRIDES`; its layer files are those of ``small/``), and what LAMMPS made of
  it: the deposition, then 3,500 steps of a relaxation that stops "not at rest"
  (``stage_before.atoms``, ``stage_before.contacts``: the dumps as the deck writes them),
  and ``reference.json``, the numbers :func:`diskpile.lammps.dump.to_state` read from those
  dumps at generation time (with the counts, the LAMMPS version and the stage's step and
  time);
* ``point/``: ``in.diskpile`` and ``start.data`` of the point-force load case (ramped)
  started from the dumped state: relax, perturb, relax_after, the start written with
  velocities;
* ``shear/``: ``in.diskpile`` of the shear case continued from a LAMMPS restart file, with
  ``relax.fast_fraction`` > 0 (the other form of the speed bound).

Run it from the repository root (about 3 s, LAMMPS on one rank)::

    PYTHONPATH=src .venv/bin/python tests/golden/make_lammps_golden.py

``--keep-dumps`` leaves the committed dumps as they are (no LAMMPS needed) and rewrites the
decks, data files and ``reference.json`` from them.

When to rerun: when tests/test_lammps_golden.py fails because deck.py or dump.py changed
their output on purpose (read the diff it shows first), with ``--keep-dumps`` where only
the rendering or the reader changed; without it when the dump columns change, or to record
a new LAMMPS version. Commit the rewritten files with the change that needed them.

The deck names no absolute path today; :func:`normalise` still replaces the folder it was
written in by ``<FOLDER>`` (the test does the same), so that a path that appears later does
not make the golden files machine dependent.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from diskpile import config
from diskpile.lammps.deck import Deck
from diskpile.lammps.dump import to_state

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "configs" / "small.toml"
GOLDEN = Path(__file__).resolve().parent / "lammps"
PLACEHOLDER = "<FOLDER>"
#: the LAMMPS run: the small pile's relaxation cut after 7 checks (3,500 steps)
RUN_OVERRIDES = {"relax.max_time": 0.01}
#: the stored stage of the LAMMPS run and its dumps
RUN_STAGE = "before"
ATOMS, CONTACTS = f"stage_{RUN_STAGE}.atoms", f"stage_{RUN_STAGE}.contacts"
REFERENCE = "reference.json"
CASES = ("small", "run", "point", "shear")

#: the arrays of a State that reference.json stores, by name
STATE_FIELDS = {
    "pos": lambda s: s.pos, "image": lambda s: s.image, "vel": lambda s: s.vel,
    "theta": lambda s: s.theta, "omega": lambda s: s.omega, "radius": lambda s: s.radius,
    "mass": lambda s: s.mass, "inertia": lambda s: s.inertia, "force": lambda s: s.force,
    "torque": lambda s: s.torque, "pairs": lambda s: s.neighbors.pairs,
    "shift": lambda s: s.neighbors.shift, "xi": lambda s: s.neighbors.xi,
    "xi_base": lambda s: s.neighbors.xi_base, "ref_pos": lambda s: s.neighbors.ref_pos,
    "fn": lambda s: s.contacts.fn, "ft": lambda s: s.contacts.ft,
    "fn_base": lambda s: s.contacts.fn_base, "ft_base": lambda s: s.contacts.ft_base,
}


def small_config():
    """The configuration of the 60-disk pile."""
    return config.load(SMALL)


def run_config():
    """The configuration of the LAMMPS run (the small pile, its relaxation cut)."""
    return config.override(small_config(), RUN_OVERRIDES)


def normalise(text: str, folder) -> str:
    """``text`` with the folder it was written in replaced by :data:`PLACEHOLDER`."""
    folder = Path(folder)
    for form in {str(folder.resolve()), str(folder)}:
        text = text.replace(form, PLACEHOLDER)
    return text


def dumped_state(golden: Path = GOLDEN, step: int | None = None, t: float | None = None):
    """The State :func:`to_state` reads from the run's dumps, at ``step`` and time ``t``
    [s] (default: those of reference.json)."""
    cfg = run_config()
    if step is None:
        ref = json.loads((golden / "run" / REFERENCE).read_text())
        step, t = ref["step"], ref["time"]
    return to_state(golden / "run" / ATOMS, golden / "run" / CONTACTS, cfg.box_width,
                    cfg.contact_law(), cfg.skin, t, step)


def point_load(state, cfg) -> tuple[int, float, float]:
    """The loaded disk (the highest top crossed by x = point_x W) and F_x, F_y [N] in mean
    disk weights, as :func:`diskpile.protocol.point_load` chooses them."""
    p, width = cfg.perturb, state.box.width
    dx = (state.pos[:, 0] - p.point_x * width + 0.5 * width) % width - 0.5 * width
    top = np.where(np.abs(dx) < state.radius, state.pos[:, 1] + state.radius, -np.inf)
    weight = float(np.mean(state.mass)) * cfg.gravity.g
    return int(np.argmax(top)), p.point_force_x * weight, -p.point_force * weight


def render(case: str, folder: Path, golden: Path = GOLDEN) -> Path:
    """Write the deck (and data files) of ``case`` into ``folder``; returns the deck.
    The point case starts from :func:`dumped_state` of ``golden``."""
    if case == "small":
        deck = Deck(small_config(), folder, ("deposit", "relax", "perturb", "relax_after"))
    elif case == "run":
        deck = Deck(run_config(), folder, ("deposit", "relax"))
    elif case == "point":
        cfg = config.override(small_config(), {"perturb.case": "point", "perturb.mode": "ramp",
                                               "perturb.ramp_time": 0.004,
                                               "perturb.point_force_x": 0.5})
        start = dumped_state(golden)
        deck = Deck(cfg, folder, ("relax", "perturb", "relax_after"), start=start,
                    point=point_load(start, cfg))
    elif case == "shear":
        cfg = config.override(small_config(), {"perturb.case": "shear",
                                               "relax.fast_fraction": 0.05})
        deck = Deck(cfg, folder, ("perturb", "relax_after"), restart=Deck.restart_file("relax"))
    else:
        raise ValueError(f"unknown case {case!r}")
    return deck.write()


def golden_path(case: str, name: str, golden: Path = GOLDEN) -> Path:
    """Where the golden copy of the rendered file ``name`` of ``case`` is (the run's
    layer files are the small pile's)."""
    if case == "run" and name.startswith("layer_"):
        return golden / "small" / name
    return golden / case / name


def _lmp() -> str:
    here = Path(sys.executable).parent / "lmp"
    found = str(here) if here.exists() else shutil.which("lmp")
    if found is None:
        sys.exit(f"lmp not found beside {sys.executable} or on PATH: "
                 'pip install "diskpile[lammps]", or use --keep-dumps')
    return found


def run_lammps(golden: Path):
    """Run the run case on LAMMPS (one rank) in a temporary folder; copy its dumps into
    ``golden/run`` and return (LAMMPS version line, step, time) of the stored stage."""
    with tempfile.TemporaryDirectory(prefix="diskpile-golden-") as tmp:
        folder = Path(tmp)
        render("run", folder, golden)
        subprocess.run([_lmp(), "-in", "in.diskpile", "-log", "log.lammps", "-screen", "none"],
                       cwd=folder, check=True)
        log = (folder / "log.lammps").read_text().splitlines()
        version = log[0].strip()
        mark = next(ln.split() for ln in log if ln.startswith("@stage relax "))
        _, _, status, step, t, _ = mark
        assert status == "not_at_rest", mark      # the cut relaxation, as intended
        for name in (ATOMS, CONTACTS):
            shutil.copyfile(folder / name, golden / "run" / name)
    return version, int(step), float(t)


def _plain(value):
    return value.tolist() if isinstance(value, np.ndarray) else value


def write_reference(golden: Path, version: str, step: int, t: float):
    """reference.json: what to_state reads from the run's dumps, and the counts."""
    cfg = run_config()
    state = dumped_state(golden, step, t)
    law = cfg.contact_law()
    c = state.contacts
    touching = c.fn > 0
    sliding = touching & (np.abs(c.ft) >= (1 - 1e-9) * law.mu * c.fn)
    ref = {
        "generator": "tests/golden/make_lammps_golden.py",
        "lammps": version, "config": "configs/small.toml", "overrides": RUN_OVERRIDES,
        "stages": ["deposit", "relax"], "stage": RUN_STAGE, "status": "not_at_rest",
        "step": step, "time": t,
        "counts": {"atoms": state.n, "contacts": int(touching.sum()),
                   "neighbor_pairs": len(state.neighbors.pairs),
                   "sliding": int(sliding.sum()), "base_contacts": int((c.fn_base > 0).sum())},
        **{k: _plain(get(state)) for k, get in STATE_FIELDS.items()},
    }
    # one key a line: a regeneration's diff shows which arrays changed
    body = ",\n".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in ref.items())
    (golden / "run" / REFERENCE).write_bytes(("{\n" + body + "\n}\n").encode())
    return ref


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep-dumps", action="store_true",
                    help="keep the committed dumps (no LAMMPS); rewrite the rest from them")
    ap.add_argument("--out", type=Path, default=GOLDEN, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    golden, t0 = args.out, time.perf_counter()
    (golden / "run").mkdir(parents=True, exist_ok=True)
    if args.keep_dumps:
        old = json.loads((golden / "run" / REFERENCE).read_text())
        version, step, t = old["lammps"], old["step"], old["time"]
    else:
        version, step, t = run_lammps(golden)
    ref = write_reference(golden, version, step, t)
    keep = {ATOMS, CONTACTS, REFERENCE}
    for case in CASES:
        for old in (golden / case).glob("*"):        # a file no longer rendered goes
            if old.is_file() and old.name not in keep:
                old.unlink()
        with tempfile.TemporaryDirectory(prefix="diskpile-golden-") as tmp:
            folder = Path(tmp)
            render(case, folder, golden)
            for f in sorted(folder.iterdir()):
                dest = golden_path(case, f.name, golden)
                text = normalise(f.read_text(), folder)
                if case == "run" and f.name.startswith("layer_"):
                    # the run's pile is the small one's: the same layers
                    assert dest.read_text() == text, f"{f.name} differs from small/'s"
                    continue
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(text.encode())
    size = sum(f.stat().st_size for f in golden.rglob("*") if f.is_file())
    print(f"wrote {golden} ({size / 1e3:.0f} kB; {ref['counts']}) in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
