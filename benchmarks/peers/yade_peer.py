"""The pile on YADE (Debian ``yade``/``python3-yade``): the pile written once, each timed
run a ``yade -jN`` process running ``yade_script.py`` (its docstring has the set-up)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
from common import DT, G, PeerError, Result, config_for

from diskpile.contacts import overlaps
from diskpile.law import ContactLaw

SCRIPT = Path(__file__).resolve().parent / "yade_script.py"
INSTALL = "apt-get install -y --no-install-recommends yade"


def prepare(st, folder: Path) -> Path:
    """Write the pile (positions, sizes, masses, law, the springs' tangential forces) for
    the YADE script; returns the file."""
    if shutil.which("yade") is None:
        raise PeerError(f"YADE not installed (no yade on PATH): {INSTALL}")
    folder.mkdir(parents=True, exist_ok=True)
    nb, c, law = st.neighbors, st.contacts, ContactLaw()
    delta, dbase = overlaps(st)
    touch = delta > 0
    i, j = nb.pairs[touch, 0], nb.pairs[touch, 1]
    d = st.pos[j] + nb.shift[touch] * st.box.periods - st.pos[i]
    n = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    ft = c.ft[touch]  # on i along t = (-ny, nx); on j: -ft t
    on_base = np.flatnonzero(dbase > 0)
    path = folder / "pile.npz"
    np.savez(path, pos=st.pos, radius=st.radius, mass=st.mass, width=st.box.width,
             skin=config_for(st).skin_min, kn=law.kn, kt=law.kt, eta_n=law.eta_n,
             eta_t=law.eta_t, mu=law.mu, g=G, dt=DT, ci=i, cj=j, cfx=ft * n[:, 1],
             cfy=-ft * n[:, 0], bi=on_base, bfx=c.ft_base[on_base])
    if law.mu_base != law.mu:
        raise PeerError("the YADE script has one material: mu_base must equal mu")
    return path


def run(pile: Path, cores: int, warmup: int, steps: int) -> Result:
    """One timed run of ``steps`` steps on ``cores`` OpenMP threads."""
    out = pile.with_suffix(f".{cores}.json")
    out.unlink(missing_ok=True)
    n = int(np.load(pile)["radius"].size)
    cmd = ["yade", f"-j{cores}", "-n", "-x", str(SCRIPT), str(pile), str(out), str(warmup),
           str(steps)]
    timeout = 300.0 + (warmup + steps) * n / 2e5
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, check=False,
                           stdin=subprocess.DEVNULL, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise PeerError(f"YADE ran past {timeout:.0f} s") from None
    if p.returncode != 0 or not out.exists():
        tail = (p.stdout + p.stderr).strip().splitlines()[-2:]
        raise PeerError(f"YADE failed (exit {p.returncode}): {' | '.join(tail)}")
    r = json.loads(out.read_text())
    if r["missing_springs"]:
        raise PeerError(f"YADE found {r['missing_springs']} contacts diskpile does not have")
    if r["threads"] != cores:
        raise PeerError(f"YADE ran {r['threads']} threads, not {cores}")
    return Result(wall=r["wall"], base=r["base"], weight=r["weight"],
                  contacts=r["contacts"])
