"""TOML run configuration: defaults, round trip, validation, restitution mode, robustness."""

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import ClassVar

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diskpile.config import (
    ConfigError,
    ContactConfig,
    IntegrationConfig,
    ParticlesConfig,
    RunConfig,
    Section,
    dumps,
    from_dict,
    load,
    loads,
)
from diskpile.restitution import clamped_collision, damping_ratio_for_restitution


def test_defaults_are_table1():
    cfg = loads("")
    assert cfg == RunConfig()
    assert cfg.seed == 1
    assert cfg.particles.n == 495
    assert cfg.particles.diameters == (0.0076, 0.0080)
    assert cfg.particles.fractions == (0.5, 0.5)
    assert (cfg.particles.thickness, cfg.particles.density) == (0.006, 1060.0)
    c = cfg.contact
    assert (c.kn, c.kt, c.damping, c.eta_n, c.eta_t) == (1.27e4, 2.54e3, "eta", 1.0, 1.0)
    assert (c.restitution, c.mu, c.mu_base) == (0.6, 0.4, 0.4)
    assert cfg.box.width_dmax == 25.0
    assert cfg.gravity.g == 10.0
    i = cfg.integration
    assert (i.dt, i.skin_dmax, i.threads, i.diag_every) == (3.16e-7, 0.1, 1, 1000)
    assert cfg.units_config.length == 0.01


def test_derived_properties():
    cfg = RunConfig()
    assert cfg.box_width == pytest.approx(0.2)
    assert cfg.skin == pytest.approx(0.0008)
    assert cfg.units.length == 0.01
    assert cfg.units.mass == pytest.approx(6.36e-4)
    assert cfg.particles.masses[1] == pytest.approx(3.197e-4, rel=1e-3)
    law = cfg.contact_law()
    assert (law.kn, law.kt, law.eta_n, law.eta_t, law.mu, law.mu_base, law.damping_ratio_n) == (
        1.27e4, 2.54e3, 1.0, 1.0, 0.4, 0.4, 0.0)


MODIFIED = RunConfig(
    seed=7,
    particles=ParticlesConfig(n=12, diameters=(0.001, 0.0015, 0.002), fractions=(0.2, 0.3, 0.5)),
    contact=ContactConfig(kn=3e4, damping="restitution", restitution=0.25, mu=0.0),
    integration=IntegrationConfig(dt=1e-8, threads=4, diag_every=10),
)


@pytest.mark.parametrize("cfg", [RunConfig(), MODIFIED], ids=["defaults", "modified"])
def test_round_trip(cfg):
    text = dumps(cfg)
    assert loads(text) == cfg
    assert loads(text).to_dict() == cfg.to_dict()


def test_to_dict_uses_toml_names():
    d = RunConfig().to_dict()
    assert list(d) == ["seed", "particles", "contact", "box", "gravity", "integration", "units",
                       "deposition", "relax", "perturb", "output"]
    assert d["particles"]["diameters"] == [0.0076, 0.008]


def test_int_accepted_for_float():
    cfg = loads("[contact]\nkn = 12700\n")
    assert cfg.contact.kn == 12700.0 and isinstance(cfg.contact.kn, float)


def test_load_file(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(dumps(MODIFIED))
    assert load(path) == MODIFIED


@pytest.mark.parametrize("doc, fragment", [
    ("nope = 1", "unknown key 'nope'"),
    ("[contact]\nkm = 1.0", "unknown key 'contact.km'"),
    ("[contact.sub]\nx = 1", "unknown key 'contact.sub'"),
    ("[extra]\nx = 1", "unknown key 'extra'"),
    ("seed = 1.0", "seed = 1.0: expected int, got float"),
    ("seed = true", "seed = True: expected int, got bool"),
    ("seed = -1", "seed = -1: must be >= 0"),
    ("[contact]\nkn = true", "contact.kn = True: expected float, got bool"),
    ("[contact]\nkn = '1'", "contact.kn = '1': expected float, got str"),
    ("[particles]\nn = 3.0", "particles.n = 3.0: expected int, got float"),
    ("[particles]\ndiameters = 0.008", "particles.diameters = 0.008: expected list of float"),
    ("[particles]\ndiameters = [0.008, 'a']", "particles.diameters[1] = 'a': expected float"),
    ("particles = 3", "particles = 3: expected table"),
    ("[contact]\ndamping = 'zeta'", "contact.damping = 'zeta': must be one of 'eta', 'resti"),
    ("[contact]\nkn = 0.0", "contact.kn = 0.0: must be > 0"),
    ("[contact]\nkt = -1.0", "contact.kt = -1.0: must be > 0"),
    ("[contact]\nkn = inf", "contact.kn = inf: must be > 0"),
    ("[contact]\nkn = nan", "contact.kn = nan: must be > 0"),
    ("[particles]\ndensity = 0.0", "particles.density = 0.0: must be > 0"),
    ("[particles]\nthickness = -0.006", "particles.thickness = -0.006: must be > 0"),
    ("[particles]\ndiameters = [0.0076, 0.0]", "particles.diameters[1] = 0.0: must be > 0"),
    ("[particles]\ndiameters = []\nfractions = []", "particles.diameters = []"),
    ("[particles]\ndiameters = [1e-200]\nfractions = [1.0]", "particles.diameters[0] = 1e-200"),
    ("[gravity]\ng = 0.0", "gravity.g = 0.0: must be > 0"),
    ("[units]\nlength = -0.01", "units.length = -0.01: must be > 0"),
    ("[box]\nwidth_dmax = 0.0", "box.width_dmax = 0.0: must be > 0"),
    ("[integration]\ndt = 0.0", "integration.dt = 0.0: must be > 0"),
    ("[integration]\nskin_dmax = 0.0", "integration.skin_dmax = 0.0: must be > 0"),
    ("[relax]\nfast_fraction = 1.0", "relax.fast_fraction = 1.0: must be in [0, 1)"),
    ("[integration]\nskin_min_dmax = 0.2", "integration.skin_min_dmax = 0.2: must be <= "
     "integration.skin_dmax = 0.1"),
    ("[contact]\neta_n = -0.5", "contact.eta_n = -0.5: must be >= 0"),
    ("[contact]\neta_t = -0.5", "contact.eta_t = -0.5: must be >= 0"),
    ("[contact]\nmu = -0.1", "contact.mu = -0.1: must be >= 0"),
    ("[contact]\nmu_base = -0.1", "contact.mu_base = -0.1: must be >= 0"),
    ("[particles]\nfractions = [0.5, 0.6]", "particles.fractions = [0.5, 0.6]: must sum to 1"),
    ("[particles]\nfractions = [1.5, -0.5]", "particles.fractions[0] = 1.5: must be in [0, 1]"),
    ("[particles]\nfractions = [1.0]", "particles.fractions = [1.0]: must have one entry per"),
    ("[contact]\nrestitution = 0.0", "contact.restitution = 0.0: must be in (0, 1]"),
    ("[contact]\nrestitution = 1.01", "contact.restitution = 1.01: must be in (0, 1]"),
    ("[particles]\nn = 0", "particles.n = 0: must be >= 1"),
    ("[integration]\nthreads = 0", "integration.threads = 0: must be >= 1"),
    ("[integration]\ndiag_every = 0", "integration.diag_every = 0: must be >= 1"),
    ("[integration]\ndt = 1e-4", "integration.dt = 0.0001: must be <= 1.368e-05 s"),
    ("[contact]\nkn = 1e12", "integration.dt = 3.16e-07: must be <= "),
    ("seed = ", "invalid TOML"),
])
def test_validation(doc, fragment):
    with pytest.raises(ConfigError) as info:
        loads(doc)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message


def test_fraction_sum_tolerance():
    loads("[particles]\nfractions = [0.5, 0.5000000001]")
    with pytest.raises(ConfigError, match="must sum to 1"):
        loads("[particles]\nfractions = [0.5, 0.500000002]")


def test_dt_limit_uses_actual_eta_per_pair():
    # the limit is t_c/20 of the shortest contact: 1.37e-5 s with eta_n = 1 kg/s (7.6-7.6 mm),
    # 1.50e-5 s with the per-pair dashpots of e = 0.6
    doc = "[integration]\ndt = 1.4e-5\n"
    with pytest.raises(ConfigError, match=r"integration\.dt = 1\.4e-05: must be <= 1\.368e-05"):
        loads(doc)
    assert loads(doc + "[contact]\ndamping = 'restitution'\n").integration.dt == 1.4e-5


def test_direct_construction_is_validated():
    with pytest.raises(ConfigError, match="contact.kn = -1"):
        ContactConfig(kn=-1)
    with pytest.raises(ConfigError, match="integration.dt"):
        dataclasses.replace(RunConfig(), integration=IntegrationConfig(dt=1e-3))
    assert ParticlesConfig(diameters=[0.001], fractions=[1]).diameters == (0.001,)


@pytest.mark.parametrize("e", [0.6, 0.9, 0.2])
def test_restitution_mode_gives_requested_clamped_e(e):
    cfg = loads(f"[contact]\ndamping = 'restitution'\nrestitution = {e}\neta_n = 123.0\n")
    law = cfg.contact_law()
    assert law.eta_n == 0.0
    assert law.damping_ratio_n == damping_ratio_for_restitution(e)
    rows = cfg.collisions()
    assert len(rows) == 5
    for p in rows:
        assert p.e_clamped == pytest.approx(e, rel=1e-9)
        assert clamped_collision(law.kn, law.eta_n_pair(p.m_eff), p.m_eff)[0] == pytest.approx(e)
    assert len({round(p.eta_n, 12) for p in rows}) == 5  # one dashpot per pair kind


def test_restitution_one_is_undamped():
    cfg = loads("[contact]\ndamping = 'restitution'\nrestitution = 1.0\n")
    assert all(p.eta_n == 0.0 and p.e_clamped == 1.0 for p in cfg.collisions())


def test_collisions_eta_mode():
    rows = RunConfig().collisions()
    assert [(p.d1, p.d2) for p in rows] == [
        (0.0076, 0.0076), (0.0076, 0.008), (0.008, 0.008), (0.0076, None), (0.008, None)]
    by_pair = {(p.d1, p.d2): p for p in rows}
    assert round(by_pair[0.008, 0.008].e_unclamped, 3) == 0.308
    assert round(by_pair[0.008, None].e_unclamped, 3) == 0.447
    for p in rows:
        assert p.eta_n == 1.0
        assert p.e_clamped > p.e_unclamped
        assert p.steps_per_contact == pytest.approx(p.t_contact / 3.16e-7)


def test_load_errors_name_the_file(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(ConfigError, match=r"missing\.toml: cannot read: No such file"):
        load(missing)
    with pytest.raises(ConfigError, match=r"cannot read"):
        load(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[contact\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: invalid TOML"):
        load(bad)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match=r"binary\.toml: cannot read"):
        load(binary)
    invalid = tmp_path / "invalid.toml"
    invalid.write_text("[contact]\nmu = -1\n")
    with pytest.raises(ConfigError, match=r"invalid\.toml: contact\.mu = -1\.0: must be >= 0"):
        load(invalid)


@dataclass(frozen=True)
class DemoSection(Section):
    """A section with the types the real config does not use yet (bool, str)."""

    key: ClassVar[str] = "demo"
    flag: bool = False
    label: str = "x"


def test_generic_loader_other_types():
    assert from_dict({"flag": True, "label": "y"}, DemoSection) == DemoSection(True, "y")
    with pytest.raises(ConfigError, match="demo.flag = 1: expected bool, got int"):
        from_dict({"flag": 1}, DemoSection)
    with pytest.raises(ConfigError, match="demo.label = 2: expected str, got int"):
        from_dict({"label": 2}, DemoSection)
    with pytest.raises(ConfigError, match="unknown key 'demo.other'"):
        from_dict({"other": 2}, DemoSection)
    assert dumps(DemoSection(True, 'a "b"\n')) == 'flag = true\nlabel = "a \\"b\\"\\u000a"\n'


# -- robustness: random documents give a RunConfig or a ConfigError, nothing else ------------

SCHEMA = {key: (list(value) if isinstance(value, dict) else None)
          for key, value in RunConfig().to_dict().items()}

scalars = st.one_of(
    st.integers(min_value=-3, max_value=2000),
    st.integers(),
    st.floats(min_value=1e-9, max_value=1e5),
    st.floats(),
    st.booleans(),
    st.sampled_from(["eta", "restitution"]),
    st.text(max_size=6),
)
values = st.one_of(scalars, st.lists(scalars, max_size=4),
                   st.dictionaries(st.text(max_size=4), scalars, max_size=2))


def table(names):
    return st.dictionaries(st.sampled_from([*names, "bogus", ""]), values,
                           max_size=len(names) + 1)


documents = st.fixed_dictionaries(
    {}, optional={key: (values if names is None else st.one_of(table(names), values))
                  for key, names in {**SCHEMA, "bogus": None}.items()})


def quote(s):
    """A TOML basic string (JSON's escapes are TOML's, except for non-BMP surrogate pairs)."""
    return json.dumps(s, ensure_ascii=False)


def toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return quote(value)
    if isinstance(value, list):
        return "[" + ", ".join(map(toml_value, value)) + "]"
    return "{" + ", ".join(f"{quote(k)} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_document(doc):
    """Scalars first, then [tables]; may be invalid TOML (raw DEL, duplicate keys), on purpose."""
    lines = [f"{quote(k)} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for name, tab in doc.items():
        if isinstance(tab, dict):
            lines.append(f"[{quote(name)}]")
            lines += [f"{quote(k)} = {toml_value(v)}" for k, v in tab.items()]
    return "\n".join(lines)


def check_outcome(load_it):
    try:
        cfg = load_it()
    except ConfigError as err:
        assert "\n" not in str(err)
        return
    assert isinstance(cfg, RunConfig)
    assert loads(dumps(cfg)) == cfg


@settings(max_examples=400, deadline=None)
@given(documents)
def test_random_documents_load_or_raise_config_error(doc):
    check_outcome(lambda: loads(toml_document(doc)))
    check_outcome(lambda: from_dict(doc))


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_random_text_loads_or_raises_config_error(text):
    check_outcome(lambda: loads(text))


def test_config_errors_are_diskpile_errors():
    """ConfigError is a DiskpileError (the library's one-line errors) and still a
    ValueError (callers that caught that keep working)."""
    from diskpile.errors import DiskpileError

    with pytest.raises(ConfigError) as err:
        RunConfig(seed=-1)
    assert isinstance(err.value, DiskpileError) and isinstance(err.value, ValueError)


def test_override_applies_dotted_keys_skips_none_and_validates():
    from diskpile.config import override

    cfg = override(RunConfig(), {"perturb.case": "shear", "perturb.shear": None,
                                 "gravity.g": 9.0})
    assert cfg.perturb.case == "shear" and cfg.perturb.shear == RunConfig().perturb.shear
    assert cfg.gravity.g == 9.0
    with pytest.raises(ConfigError, match=r"perturb.strain = 0.5: must be in"):
        override(RunConfig(), {"perturb.strain": 0.5})


def test_a_pile_too_large_for_memory_is_refused_before_anything_runs(tmp_path, capsys):
    """particles.n = 2e9 passes the ranges but not memory: config check and run refuse it
    in one line naming the key and the estimate, exit 2, nothing written."""
    from diskpile import memory
    from diskpile.cli.main import main

    toml = tmp_path / "huge.toml"
    toml.write_text("seed = 1\n[particles]\nn = 2000000000\n")
    out = tmp_path / "run"
    for argv in (["config", "check", str(toml)], ["run", str(toml), "--out", str(out)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "particles.n = 2000000000" in err[0] and "10 TB" in err[0]
    assert not out.exists()
    cfg = RunConfig()
    need = memory.needed(cfg.particles.n)
    memory.check(cfg, have=need)                         # just fits
    with pytest.raises(ConfigError, match="particles.n = 495"):
        memory.check(cfg, have=need - 1)
    assert memory.available() > 2**28                   # this machine reads its memory
