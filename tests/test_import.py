"""diskpile import arrays: a native run written out in the array schema and imported
analyses as the run itself; bad files are one line naming them, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import SMALL
from diskpile.analysis import Options, analyse
from diskpile.cli.main import main
from diskpile.frame import Frame
from diskpile.runfile import load_run

OPTS = Options(0.75, 0.75, 0.75)


def _arrays(frame: Frame, **change) -> dict:
    d = {"width": frame.width, "pos": frame.pos, "radius": frame.radius, "mass": frame.mass,
         "i": frame.i, "j": frame.j, "normal": frame.normal, "fn": frame.fn, "ft": frame.ft,
         "gravity": frame.gravity}
    d.update(change)
    return {k: v for k, v in d.items() if v is not None}


@pytest.fixture(scope="module")
def states(reference, tmp_path_factory):
    """The reference run's two rest states as .npz files: "after" folded into the box
    and with its pairs listed as (j, i), as another engine may write them."""
    folder = tmp_path_factory.mktemp("states")
    before = Frame.from_run(reference.path, "before")
    after = Frame.from_run(reference.path, "after")
    np.savez(folder / "before.npz", **_arrays(before))
    disk = after.j >= 0
    i = np.where(disk, after.j, after.i)
    j = np.where(disk, after.i, after.j)
    normal = np.where(disk[:, None], -after.normal, after.normal)
    pos = after.pos.copy()
    pos[:, 0] = np.mod(pos[:, 0], after.width)
    pos[0, 0] += after.width                                  # one disk an image away
    np.savez(folder / "after.npz", **_arrays(after, pos=pos, i=i, j=j, normal=normal))
    return folder, before, after


def test_a_native_run_imported_analyses_as_itself(reference, states, tmp_path, capsys):
    folder, before, _ = states
    out = tmp_path / "imported"
    assert main(["import", "arrays", str(SMALL), "--before", str(folder / "before.npz"),
                 "--after", str(folder / "after.npz"), "--out", str(out)]) == 0
    run = load_run(out / "run.h5")
    assert run.status == "complete" and list(run.stages) == ["before", "after"]
    src = run.progress["import"]["sources"]
    assert src["before"][0]["file"] == "before.npz" and len(src["after"][0]["sha256"]) == 64
    want, _ = analyse(reference, OPTS)
    got, _ = analyse(out / "run.h5", OPTS)
    numbers = [k for k, v in want.items() if isinstance(v, float)]
    assert len(numbers) > 150
    for k in numbers:
        assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12, nan_ok=True), k
    assert main(["import", "arrays", str(SMALL), "--before", str(folder / "before.npz"),
                 "--after", str(folder / "after.npz"), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["report", str(out / "run.h5"), "--out", str(tmp_path / "rep"),
                 "--slice-dmax", "0.75"]) == 0


@pytest.mark.parametrize("change, message", [
    ({"fn": None}, "missing fn"),
    ("3d", "3D state"),
    ({"j": "unknown"}, "names a disk outside"),
    ({"fn": "nan"}, "fn holds non-finite"),
    ({"radius": "fewer"}, "not the disks of"),
    ({"pos": "overlap"}, "overlap"),
    ("text", "not a readable .npz"),
])
def test_a_bad_state_is_one_line_naming_the_file(states, tmp_path, capsys, change, message):
    folder, before, after = states
    bad = tmp_path / "bad.npz"
    if change == "text":
        bad.write_text("no arrays here")
    elif change == "3d":
        np.savez(bad, **_arrays(after, pos=np.column_stack([after.pos, np.zeros(after.n)])))
    else:
        (key, how), = change.items()
        d = _arrays(after)
        if how is None:
            d.pop(key)
        elif how == "unknown":
            d["j"] = d["j"].copy()
            d["j"][0] = after.n + 5
        elif how == "nan":
            d["fn"] = d["fn"].copy()
            d["fn"][3] = np.nan
        elif how == "fewer":
            keep = (after.i < after.n - 1) & (after.j < after.n - 1)
            d = _arrays(after, pos=after.pos[:-1], radius=after.radius[:-1],
                        mass=after.mass[:-1], i=after.i[keep], j=after.j[keep],
                        normal=after.normal[keep], fn=after.fn[keep], ft=after.ft[keep])
        elif how == "overlap":
            d["pos"] = d["pos"].copy()
            d["pos"][1] = d["pos"][0] + [0.1 * after.radius[0], 0.0]
        np.savez(bad, **d)
    out = tmp_path / "out"
    assert main(["import", "arrays", str(SMALL), "--before", str(folder / "before.npz"),
                 "--after", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "bad.npz" in err[0], err
    assert not out.exists()


def test_the_configuration_must_hold_the_states_diameters(states, tmp_path, capsys):
    folder, _, _ = states
    cfg = tmp_path / "other.toml"
    cfg.write_text(SMALL.read_text().replace("n = 60", "n = 60\ndiameters = [0.007, 0.0076]"))
    assert main(["import", "arrays", str(cfg), "--before", str(folder / "before.npz"),
                 "--after", str(folder / "after.npz"), "--out", str(tmp_path / "o")]) == 2
    assert "particles.diameters" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# -- LAMMPS -------------------------------------------------------------------------------

#: the docs snippet (docs/file-format.md): the computes and the two dumps of one state
SNIPPET = """compute pi all property/local patom1 patom2 cutoff radius
compute pl all pair/local force p1 p2 p10 p11 cutoff radius
"""
DUMPS = """write_dump all custom {s}.atoms id x y radius mass f_base[2] f_base[3] modify sort id format float %.17g
write_dump all local {s}.contacts c_pi[1] c_pi[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5] modify format float %.17g
"""  # noqa: E501


def _user_deck(folder, state, cfg, steps):
    """A user's deck (not the backend's): the pile read from a data file, relaxed at g
    for ``steps``, dumped with the snippet (and in the backend's columns), then at 0.9 g."""
    from diskpile.lammps.deck import ATOM_COLUMNS, CONTACT_COLUMNS

    c = cfg.contact
    law = (f"hooke {c.kn!r} {c.eta_n!r} tangential linear_history {c.kt!r} "
           f"{c.eta_t / c.eta_n!r} {{mu!r}} damping velocity limit_damping")
    radii = sorted(set(state.radius.tolist()))
    top = float(np.max(state.pos[:, 1] + state.radius)) * 2
    lines = ["data", "", f"{state.n} atoms", f"{len(radii)} atom types", "",
             f"0.0 {float(state.box.width)!r} xlo xhi", f"-0.01 {top!r} ylo yhi",
             "-0.005 0.005 zlo zhi", "", "Atoms # sphere", ""]
    for k, ((x, y), r) in enumerate(zip(state.pos.tolist(), state.radius.tolist()), 1):
        lines.append(f"{k} {radii.index(r) + 1} {2 * r!r} 1.0 {x!r} {y!r} 0.0")
    (folder / "pile.data").write_text("\n".join(lines) + "\n")
    deck = ["units si", "dimension 2", "atom_style sphere", "boundary p fm p",
            "comm_modify vel yes", "read_data pile.data",
            *(f"set atom {k} mass {m!r}" for k, m in enumerate(state.mass.tolist(), 1)),
            "pair_style granular", f"pair_coeff * * {law.format(mu=c.mu)}",
            f"neighbor {cfg.skin!r} bin", "neigh_modify delay 0 every 1 check yes",
            f"timestep {cfg.integration.dt!r}",
            f"fix base all wall/gran granular {law.format(mu=c.mu_base)} yplane 0.0 NULL "
            "contacts",
            f"fix grav all gravity {cfg.gravity.g!r} vector 0 -1 0",
            "fix nve all nve/sphere disc", "fix 2d all enforce2d", SNIPPET]
    for name, g in (("before", cfg.gravity.g), ("after", cfg.gravity.g * cfg.perturb.factor)):
        if name == "after":
            deck += ["unfix grav", f"fix grav all gravity {g!r} vector 0 -1 0"]
        deck += [f"run {steps}", DUMPS.format(s=name),
                 f"write_dump all custom {name}_backend.atoms {' '.join(ATOM_COLUMNS)} "
                 "modify sort id format float %.17g",
                 f"write_dump all local {name}_backend.contacts {' '.join(CONTACT_COLUMNS)} "
                 "modify format float %.17g"]
    (folder / "in.user").write_text("\n".join(deck) + "\n")


def test_a_lammps_run_imported_analyses_as_the_backend_reads_it(reference, small_cfg,
                                                                  tmp_path, capsys):
    """Dumps of a user's LAMMPS deck with the docs snippet, imported, analyse as the same
    states read by the LAMMPS backend's reader (to 1e-9: the same data)."""
    import subprocess

    from diskpile import imports
    from diskpile.lammps import LammpsError, command_line
    from diskpile.lammps.dump import to_state

    try:
        cmd = command_line()
    except LammpsError as e:          # pragma: no cover - make test installs LAMMPS
        pytest.skip(f"LAMMPS is not installed ({e})")
    state = reference.stages["before"].state
    _user_deck(tmp_path, state, small_cfg, 4000)
    done = subprocess.run([*cmd, "-in", "in.user", "-log", "none", "-screen", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    out = tmp_path / "imported"
    f = [str(tmp_path / n) for n in ("before.atoms", "before.contacts", "after.atoms",
                                     "after.contacts")]
    assert main(["import", "lammps", str(SMALL), "--before", *f[:2], "--after", *f[2:],
                 "--out", str(out)]) == 0
    law = small_cfg.contact_law()
    frames = {}
    for name, g in (("before", 10.0), ("after", 9.0)):
        st = to_state(tmp_path / f"{name}_backend.atoms", tmp_path / f"{name}_backend.contacts",
                      state.box.width, law, small_cfg.skin, 0.0, 0)
        frames[name] = Frame.from_state(st, g)
    imports.write(small_cfg, frames["before"], frames["after"], tmp_path / "backend",
                  {"before": [f[0]], "after": [f[2]]}, "lammps")
    want, _ = analyse(tmp_path / "backend" / "run.h5", OPTS)
    got, _ = analyse(out / "run.h5", OPTS)
    assert got["contacts_before"] > 50
    for k in ("area_fraction", "contacts_per_disk", "slope_dsigma22", "youngs_modulus",
              "youngs_modulus_frozen_network", "youngs_modulus_particle_fluctuation"):
        assert got[k] == pytest.approx(want[k], rel=1e-9), k
    # a missing column is one line naming the file and the way to map it
    renamed = []
    for k in (0, 2):
        renamed.append(tmp_path / f"renamed{k}.atoms")
        renamed[-1].write_text(Path(f[k]).read_text().replace("f_base[3]", "f_wall[3]"))
    files = ["--before", str(renamed[0]), f[1], "--after", str(renamed[1]), f[3]]
    assert main(["import", "lammps", str(SMALL), *files, "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()
    assert main(["import", "lammps", str(SMALL), *files, "--out", str(tmp_path / "ok"),
                 "--columns", "base_fy=f_wall[3]"]) == 0
    text = Path(f[1]).read_text().splitlines()
    head = next(k for k, ln in enumerate(text) if ln.startswith("ITEM: ENTRIES"))
    text[head + 1] = "999 " + text[head + 1].split(" ", 1)[1]
    unknown = tmp_path / "unknown.contacts"
    unknown.write_text("\n".join(text) + "\n")
    flat = tmp_path / "3d.atoms"                # a z that varies
    flat.write_text(Path(f[0]).read_text().replace("ITEM: ATOMS id x y", "ITEM: ATOMS id z y"))
    for before, message in (([f[0], str(unknown)], "names atom id 999"),
                            ([str(flat), f[1]], "a 3D run")):
        assert main(["import", "lammps", str(SMALL), "--before", *before, "--after", *f[2:],
                     "--out", str(tmp_path / "never")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
