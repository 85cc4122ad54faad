"""Show or check a run configuration (TOML).

  diskpile config show [FILE]   the resolved configuration (defaults = the paper's Table 1)
                                as TOML, followed by derived quantities as '#' comments
  diskpile config check FILE    validate FILE: prints 'FILE: ok', or one error line (exit 2)

Room: the ``diskpile config`` subcommand (arguments and one library call). Imports
``config``, ``memory``, ``restitution``, ``units``.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # the library (and numpy) load when a command runs: diskpile --help is quick
    from diskpile.config import PairCollision, RunConfig
    from diskpile.units import Units

__all__ = ["add_arguments", "report", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``show`` and ``check`` actions to ``parser``."""
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="print the resolved configuration and derived values")
    show.add_argument("file", nargs="?", help="TOML file (default: the built-in defaults)")
    check = actions.add_parser("check", help="validate a configuration file")
    check.add_argument("file", help="TOML file")


def run(args: argparse.Namespace) -> None:
    """Execute ``config show`` or ``config check``."""
    from diskpile import memory
    from diskpile.config import RunConfig, dumps, load

    cfg = RunConfig() if args.file is None else load(args.file)
    if args.action == "show":
        print(dumps(cfg), end="")
        print("\n".join(report(cfg)))
    else:
        memory.check(cfg)
        print(f"{args.file}: ok")


#: Columns of the per-pair table: title, alignment and width, format of the value.
_COLUMNS = [("pair", "<14", ""), ("m_eff [kg]", ">10", ".4g"), ("eta_n [kg/s]", ">12", ".4g"),
            ("eta_n'", ">8", ".4g"), ("zeta", ">7", ".4f"), ("e clamped", ">9", ".4f"),
            ("e unclamped", ">11", ".4f"), ("t_c [s]", ">10", ".4g"), ("t_c/dt", ">8", ".1f")]


def _pair_label(p: PairCollision) -> str:
    if p.d2 is None:
        return f"{p.d1 * 1e3:g} mm-base"
    return f"{p.d1 * 1e3:g}-{p.d2 * 1e3:g} mm"


def _table1_note() -> list[str]:
    """Why Table 1's e = 0.6 is inconsistent with its eta_n = 1.00 kg/s."""
    from diskpile.config import RunConfig
    from diskpile.restitution import eta_for_restitution

    table1 = RunConfig()
    rows = table1.collisions()
    pairs = [p for p in rows if p.d2 is not None]
    base = [p for p in rows if p.d2 is None]

    def span(items: list[PairCollision], attr: str) -> str:
        values = [getattr(p, attr) for p in items]
        return f"{min(values):.2f}-{max(values):.2f}"

    heaviest = max(pairs, key=lambda p: p.m_eff)
    eta_needed = eta_for_restitution(table1.contact.restitution, table1.contact.kn, heaviest.m_eff)
    return [
        f"# note: Table 1 lists e = {table1.contact.restitution:g} together with eta_n = "
        f"{table1.contact.eta_n:.2f} kg/s, but that dashpot gives",
        f"#   e = {span(pairs, 'e_unclamped')} unclamped ({span(pairs, 'e_clamped')} clamped) "
        "for disk-disk pairs,",
        f"#   {span(base, 'e_unclamped')} ({span(base, 'e_clamped')}) on the base; clamped "
        f"e = {table1.contact.restitution:g} needs eta_n = {eta_needed:.3g} kg/s",
        f"#   for the {_pair_label(heaviest)} pair. Pick damping = \"eta\" (as listed) or "
        "\"restitution\".",
    ]


def _pair_table(rows: list[PairCollision], units: Units) -> list[str]:
    lines = ["# " + " ".join(f"{title:{width}}" for title, width, _ in _COLUMNS)]
    for p in rows:
        values = (_pair_label(p), p.m_eff, p.eta_n, units.to_dimensionless(p.eta_n, "viscosity"),
                  p.damping_ratio, p.e_clamped, p.e_unclamped, p.t_contact, p.steps_per_contact)
        lines.append("# " + " ".join(f"{v:{width}{spec}}"
                                     for v, (_, width, spec) in zip(values, _COLUMNS)))
    return lines


def report(cfg: RunConfig) -> list[str]:
    """Derived quantities of ``cfg`` as TOML comment lines."""
    from diskpile.config import MIN_STEPS_PER_CONTACT

    c, dt, units = cfg.contact, cfg.integration.dt, cfg.units
    rows = cfg.collisions()
    shortest = min(p.t_contact for p in rows)
    dimensionless = [("kn'", c.kn, "stiffness"), ("kt'", c.kt, "stiffness")]
    if c.damping == "eta":
        damping = f'eta_n = {c.eta_n:g} kg/s for every pair (damping = "eta")'
        dimensionless.append(("eta_n'", c.eta_n, "viscosity"))
    else:
        damping = (f"per-pair eta_n for clamped e = {c.restitution:g}, zeta = "
                   f'{cfg.contact_law().damping_ratio_n:.6g} (damping = "restitution"; '
                   "eta_n unused)")
    dimensionless += [("eta_t'", c.eta_t, "viscosity"), ("dt'", dt, "time")]
    return [
        "",
        "# ---- derived quantities (comments; not settable) ----",
        f"# box: width {cfg.box.width_dmax:g} D_max = {cfg.box_width:.4g} m, "
        "periodic in x, flat base at y = 0",
        "# disk masses: " + ", ".join(f"{d * 1e3:g} mm: {m:.4g} kg" for d, m in
                                      zip(cfg.particles.diameters, cfg.particles.masses)),
        f"# normal damping: {damping}",
        *_pair_table(rows, units),
        "# e clamped: no-attraction law (as in the engine), contact ends when kn x + eta_n x' = 0;",
        "# e unclamped: exp(-pi zeta/sqrt(1 - zeta^2)); t_c: clamped contact duration",
        f"# shortest contact {shortest:.4g} s = {shortest / dt:.1f} dt "
        f"(dt must be <= t_c/{MIN_STEPS_PER_CONTACT} = {shortest / MIN_STEPS_PER_CONTACT:.4g} s)",
        f"# dimensionless units: l = {units.length:g} m, mass = {units.mass:.4g} kg, "
        f"time = {units.time:.4g} s,",
        f"#   stiffness and 2D stress = {units.stiffness:.4g} N/m, "
        f"dashpot = {units.viscosity:.4g} kg/s",
        "# " + ", ".join(f"{name} = {units.to_dimensionless(value, kind):.4g}"
                         for name, value, kind in dimensionless),
        *_table1_note(),
    ]
