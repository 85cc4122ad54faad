# %% [markdown]
# # Tutorial: reproduce the paper on a small pile
#
# The paper's protocol on a 60-disk pile (10 disks a layer, 10 D_max wide), so that this
# page runs in seconds when the documentation is built; `configs/paper.toml` is the
# paper's 495-disk pile, run the same way. Every number carries its jackknife error.

# %%
import tempfile
from pathlib import Path

from diskpile import config
from diskpile.analysis import Options, analyse
from diskpile.cli.theory import table
from diskpile.protocol import Experiment, summary

# configs/small.toml of the repository: 60 disks, 10 a layer, 10 D_max wide
root = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "configs").is_dir())
cfg = config.load(root / "configs" / "small.toml")
out = Path(tempfile.mkdtemp())
run = Experiment(cfg, out, quiet=True).run()
print(summary(run))

# %% [markdown]
# The analysis measures the increments between the two rest states. The pile is only 5
# diameters tall, so the slices and margins are half a diameter narrower than the
# defaults.

# %%
results, rows = analyse(run, Options(0.75, 0.75, 0.75))
for key in ("area_fraction", "contacts_per_disk", "poisson_ratio", "youngs_modulus"):
    print(f"{key:20s} {results[key]:.4g} +- {results.get(key + '_err', float('nan')):.2g}")

# %% [markdown]
# The theory ladder: each rung's prediction from this pile's own contact network beside
# the DEM (docs: the theory ladder).

# %%
print("\n".join(table(results)))

# %% [markdown]
# The paper's Fig. 2, the stress increment profiles, from the same results:

# %%
from diskpile.report.figures import fig_stress  # noqa: E402

fig_stress(results, rows)
