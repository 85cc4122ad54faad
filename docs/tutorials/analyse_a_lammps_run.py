# %% [markdown]
# # Tutorial: analyse your own LAMMPS run
#
# You have a 2D granular pile in LAMMPS (`dimension 2`, `atom_style sphere`,
# `pair_style granular`, a base `fix base all wall/gran ... yplane 0.0 NULL contacts`).
# Paste the snippet of the [import docs](../../file-format/#from-lammps)
# where the pile is at rest, once before and once after your load change, import the
# dumps, and diskpile's whole measurement chain runs on them.
#
# Here a small pile stands in for your run: 60 disks deposited by diskpile, written to a
# LAMMPS data file, and a deck that relaxes them at g = 10 m/s², dumps them, reduces g by
# 10 % and dumps again.

# %%
import subprocess
import tempfile
from pathlib import Path

from diskpile import config
from diskpile.lammps import command_line
from diskpile.protocol import Experiment

# configs/small.toml of the repository: 60 disks, 10 a layer, 10 D_max wide
root = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "configs").is_dir())
cfg = config.load(root / "configs" / "small.toml")
work = Path(tempfile.mkdtemp())
pile = Experiment(cfg, work / "native", stages=("deposit", "relax"), quiet=True).run()
state = pile.stages["before"].state       # the stand-in: a pile at rest
radii = sorted(set(state.radius.tolist()))
lines = ["pile", "", f"{state.n} atoms", f"{len(radii)} atom types", "",
         f"0.0 {float(state.box.width)!r} xlo xhi", "-0.01 0.2 ylo yhi",
         "-0.005 0.005 zlo zhi", "", "Atoms # sphere", ""]
lines += [f"{k} {radii.index(r) + 1} {2 * r!r} 1.0 {x!r} {y!r} 0.0"
          for k, ((x, y), r) in enumerate(zip(state.pos.tolist(), state.radius.tolist()), 1)]
(work / "pile.data").write_text("\n".join(lines) + "\n")
masses = "\n".join(f"set atom {k} mass {m!r}" for k, m in enumerate(state.mass.tolist(), 1))

# %% [markdown]
# The deck: your physics, then the snippet (the two computes once, the two dumps after
# each run at rest).

# %%
c = cfg.contact
law = (f"hooke {c.kn} {c.eta_n} tangential linear_history {c.kt} 1.0 {c.mu} "
       "damping velocity limit_damping")
snippet = """compute pi all property/local patom1 patom2 cutoff radius
compute pl all pair/local force p1 p2 p10 p11 cutoff radius"""
dumps = """write_dump all custom {s}.atoms id x y radius mass f_base[2] f_base[3] modify sort id format float %.17g
write_dump all local {s}.contacts c_pi[1] c_pi[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5] modify format float %.17g"""  # noqa: E501
deck = f"""units si
dimension 2
atom_style sphere
boundary p fm p
comm_modify vel yes
read_data pile.data
{masses}
pair_style granular
pair_coeff * * {law}
neighbor {cfg.skin} bin
neigh_modify delay 0 every 1 check yes
timestep {cfg.integration.dt}
fix base all wall/gran granular {law} yplane 0.0 NULL contacts
fix grav all gravity 10.0 vector 0 -1 0
fix nve all nve/sphere disc
fix 2d all enforce2d
{snippet}
run 20000
{dumps.format(s="before")}
unfix grav
fix grav all gravity 9.0 vector 0 -1 0
run 20000
{dumps.format(s="after")}
"""
(work / "in.pile").write_text(deck)
done = subprocess.run([*command_line(), "-in", "in.pile", "-log", "none", "-screen", "none"],
                      cwd=work, capture_output=True, text=True)
print("LAMMPS exit status", done.returncode, sorted(p.name for p in work.glob("*.atoms")))

# %% [markdown]
# Import the two states (`diskpile import lammps` on the command line does the same) and
# analyse them like any diskpile run.

# %%
from diskpile import imports  # noqa: E402
from diskpile.analysis import Options, analyse  # noqa: E402
from diskpile.cli.theory import table  # noqa: E402

before = imports.read_lammps(work / "before.atoms", work / "before.contacts", cfg, 10.0)
after = imports.read_lammps(work / "after.atoms", work / "after.contacts", cfg, 9.0)
run_file = imports.write(cfg, before, after, work / "imported",
                         {"before": [work / "before.atoms"], "after": [work / "after.atoms"]},
                         "lammps")
results, rows = analyse(run_file, Options(0.75, 0.75, 0.75))
print(f"{results['n_disks']} disks, {results['contacts_per_disk']:.3g} contacts per disk")
print("\n".join(table(results)))
