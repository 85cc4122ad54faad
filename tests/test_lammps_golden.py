"""The LAMMPS deck and dump reader against committed golden files, without LAMMPS.

tests/golden/make_lammps_golden.py wrote them (its docstring says when to rerun it): the
decks and data files of four cases, and the dumps of a short LAMMPS run of the 60-disk
pile with the numbers :func:`diskpile.lammps.dump.to_state` read from them. Here the decks
must render byte for byte the same, the reader must reproduce those numbers, the dumps
must obey the physics (checked on the raw columns, not through the reader), and damaged
dumps must be refused with one line naming the file.
"""

from __future__ import annotations

import difflib
import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from diskpile.lammps.dump import DumpError, read_dump, to_state

_spec = importlib.util.spec_from_file_location(
    "make_lammps_golden", Path(__file__).parent / "golden" / "make_lammps_golden.py")
gen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gen)

RUN = gen.GOLDEN / "run"
ATOMS, CONTACTS = RUN / gen.ATOMS, RUN / gen.CONTACTS
RERUN = ("if the change is intended, rerun `PYTHONPATH=src .venv/bin/python "
         "tests/golden/make_lammps_golden.py --keep-dumps` and commit the golden files")


@pytest.fixture(scope="module")
def ref():
    return json.loads((RUN / gen.REFERENCE).read_text())


@pytest.fixture(scope="module")
def raw():
    """The run's dumps as read_dump reads them: (atoms, contacts) column dicts."""
    return read_dump(ATOMS)[1], read_dump(CONTACTS)[1]


# -- (a) the decks ----------------------------------------------------------------------
@pytest.mark.parametrize("case", gen.CASES)
def test_deck_renders_as_the_golden_one(case, tmp_path):
    folder = tmp_path / case
    gen.render(case, folder)
    rendered = sorted(f.name for f in folder.iterdir())
    golden = sorted(f.name for f in (gen.GOLDEN / case).iterdir()
                    if f.name not in (gen.ATOMS, gen.CONTACTS, gen.REFERENCE))
    assert "in.diskpile" in rendered
    assert set(golden) <= set(rendered), f"{case}: no longer rendered: " \
        f"{sorted(set(golden) - set(rendered))}; {RERUN}"
    for name in rendered:
        want_path = gen.golden_path(case, name)
        assert want_path.is_file(), f"{case}: {name} is new; {RERUN}"
        got = gen.normalise((folder / name).read_bytes().decode(), folder)
        want = want_path.read_bytes().decode()
        if got != want:
            diff = list(difflib.unified_diff(want.splitlines(), got.splitlines(),
                                             f"golden {case}/{name}", f"rendered {name}",
                                             n=1, lineterm=""))
            excerpt = "\n".join(diff[:30]) + ("\n..." if len(diff) > 30 else "")
            pytest.fail(f"{case}/{name} differs from {want_path}; {RERUN}\n{excerpt}",
                        pytrace=False)


def test_decks_name_no_machine_path():
    for f in gen.GOLDEN.rglob("*"):
        if f.is_file() and f.suffix != ".json":
            text = f.read_text()
            assert not re.search(r"(^|[\s'\"])(/tmp|/home|/work|[A-Z]:\\)", text), f


# -- (b) the reader -----------------------------------------------------------------------
def _data_atoms(path: Path) -> dict[int, tuple[int, float]]:
    """{atom id: (type, diameter)} of a data file's Atoms section; checks its count."""
    lines = path.read_text().splitlines()
    count = int(next(ln for ln in lines if ln.endswith(" atoms")).split()[0])
    start = lines.index("Atoms # sphere") + 2
    rows = []
    for ln in lines[start:]:
        if not ln.strip():
            break
        rows.append(ln.split())
    assert len(rows) == count, path
    return {int(r[0]): (int(r[1]), float(r[2])) for r in rows}


def test_reader_reproduces_the_reference(ref):
    state = gen.dumped_state()
    assert (state.step, state.time) == (ref["step"], ref["time"])
    assert read_dump(ATOMS)[0] == read_dump(CONTACTS)[0] == ref["step"]
    for name, get in gen.STATE_FIELDS.items():
        got, want = get(state), np.asarray(ref[name])
        assert got.shape == want.shape, name
        if np.issubdtype(want.dtype, np.integer):
            np.testing.assert_array_equal(got, want, err_msg=f"{name}; {RERUN}")
        else:
            scale = float(np.abs(want).max()) if want.size else 0.0
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * scale,
                                       err_msg=f"{name}; {RERUN}")
    c, law = state.contacts, gen.run_config().contact_law()
    touching = c.fn > 0
    assert ref["counts"] == {
        "atoms": state.n, "contacts": int(touching.sum()),
        "neighbor_pairs": len(state.neighbors.pairs),
        "sliding": int((touching & (np.abs(c.ft) >= (1 - 1e-9) * law.mu * c.fn)).sum()),
        "base_contacts": int((c.fn_base > 0).sum())}


def test_dump_sizes_match_their_headers(raw):
    for path, cols, item in ((ATOMS, raw[0], "NUMBER OF ATOMS"),
                             (CONTACTS, raw[1], "NUMBER OF ENTRIES")):
        lines = path.read_text().splitlines()
        declared = int(lines[lines.index(f"ITEM: {item}") + 1])
        assert all(len(v) == declared for v in cols.values()), path


def test_dumped_disks_are_the_data_files_disks(raw):
    """Ids, types, radii and masses of the atom dump are those the deck gave LAMMPS."""
    a, cfg = raw[0], gen.run_config()
    disks = {}
    for f in sorted((gen.GOLDEN / "small").glob("layer_*.data")):
        disks.update(_data_atoms(f))
    n = len(a["id"])
    assert n == len(disks) == cfg.particles.n == 60
    assert np.array_equal(a["id"], np.arange(1, n + 1))
    types = np.array([disks[k][0] for k in range(1, n + 1)])
    diameter = np.array([disks[k][1] for k in range(1, n + 1)])
    mass_of = {int(t): float(m) for t, m in re.findall(
        r"^set type (\d+) mass (\S+)$", (gen.GOLDEN / "run" / "in.diskpile").read_text(),
        re.M)}
    assert np.array_equal(a["type"], types)
    assert np.array_equal(a["radius"], diameter / 2)                   # exact: LAMMPS halves
    assert np.array_equal(a["mass"], [mass_of[t] for t in types])
    assert set(np.round(diameter, 12)) <= set(cfg.particles.diameters)


def test_dumps_obey_the_contact_law_and_balance(raw):
    """Physics of the raw columns: valid touching pairs, fn >= 0, Coulomb's bound (some
    contacts at it), tangential forces normal to the branch, branches equal to the
    positions' differences, base contacts where disks overlap the base, and the forces
    balanced: in sum exactly (internal forces cancel), per disk to 5 % of its weight
    (compute pair/local re-evaluates the dashpots with full-step velocities)."""
    a, c = raw
    cfg = gen.run_config()
    mu, mu_base, g, width = cfg.contact.mu, cfg.contact.mu_base, cfg.gravity.g, cfg.box_width
    n, r, m = len(a["id"]), a["radius"], a["mass"]
    x, y = a["x"], a["y"]
    assert np.all((x >= 0) & (x < width) & (y > 0))
    # contacts
    first, second = c["c_pi[1]"].astype(int), c["c_pi[2]"].astype(int)
    assert len(first) > 50
    assert np.all((first >= 1) & (first <= n) & (second >= 1) & (second <= n))
    assert np.all(first != second)
    keys = np.minimum(first, second) * (n + 1) + np.maximum(first, second)
    assert len(np.unique(keys)) == len(keys)
    i, j = first - 1, second - 1
    fn = c["c_pl[1]"]
    ft = np.stack([c["c_pl[2]"], c["c_pl[3]"]], axis=1)
    d = np.stack([c["c_pl[4]"], c["c_pl[5]"]], axis=1)
    dist, ft_abs = np.hypot(*d.T), np.hypot(*ft.T)
    assert np.all(fn >= 0)
    assert np.all(ft_abs <= mu * fn * (1 + 1e-9))
    assert np.any(ft_abs >= mu * fn * (1 - 1e-9))                     # the bound is reached
    assert np.all(np.abs((ft * d).sum(axis=1)) <= 1e-9 * ft_abs * dist)
    sep = np.stack([x[i] - x[j], y[i] - y[j]], axis=1)
    sep[:, 0] -= width * np.round(sep[:, 0] / width)
    np.testing.assert_allclose(sep, d, rtol=0, atol=1e-12 * r.min())
    overlap = r[i] + r[j] - dist
    assert np.all((overlap > 0) & (overlap < 0.01 * (r[i] + r[j])))
    # the base
    flag, ft_b, fn_b = a["f_base[1]"], a["f_base[2]"], a["f_base[3]"]
    assert set(flag) <= {0.0, 1.0} and flag.sum() > 0
    on = flag == 1
    assert np.array_equal(on, y < r)
    assert np.all(fn_b[on] >= 0) and np.all(np.abs(ft_b[on]) <= mu_base * fn_b[on] * (1 + 1e-9))
    assert np.all(fn_b[~on] == 0) and np.all(ft_b[~on] == 0)
    # balance
    f = np.stack([a["fx"], a["fy"]], axis=1)
    weight = m.sum() * g
    np.testing.assert_allclose(f.sum(axis=0), [ft_b.sum(), fn_b.sum() - weight], rtol=0,
                               atol=1e-9 * weight)
    on_first = fn[:, None] * d / dist[:, None] + ft
    expect = np.stack([ft_b, fn_b - m * g], axis=1)
    np.add.at(expect, i, on_first)
    np.add.at(expect, j, -on_first)
    assert np.all(np.hypot(*(f - expect).T) < 0.05 * m * g)


def test_state_carries_the_dumped_contacts(raw):
    """to_state's contacts are the dump's, in the State's conventions (n from i to j,
    ft along t = (-n_y, n_x) on i): the same force on each pair's first atom; the base
    forces per disk."""
    a, c = raw
    s = gen.dumped_state()
    nb, cf = s.neighbors, s.contacts
    touching = cf.fn > 0
    i, j = nb.pairs[touching].T
    sep = s.pos[j] + nb.shift[touching] * [s.box.width, 0.0] - s.pos[i]
    n = sep / np.hypot(*sep.T)[:, None]
    on_i = -cf.fn[touching, None] * n + cf.ft[touching, None] * np.stack([-n[:, 1], n[:, 0]], 1)
    got = {(int(p), int(q)): f for p, q, f in zip(i, j, on_i)}
    d = np.stack([c["c_pl[4]"], c["c_pl[5]"]], axis=1)
    on_first = c["c_pl[1]"][:, None] * d / np.hypot(*d.T)[:, None] + np.stack(
        [c["c_pl[2]"], c["c_pl[3]"]], axis=1)
    first, second = c["c_pi[1]"].astype(int) - 1, c["c_pi[2]"].astype(int) - 1
    want = {(int(min(p, q)), int(max(p, q))): f if p < q else -f
            for p, q, f in zip(first, second, on_first)}
    assert got.keys() == want.keys()
    scale = np.abs(c["c_pl[1]"]).max()
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=0, atol=1e-12 * scale, err_msg=str(k))
    on = a["f_base[1]"] == 1
    assert np.array_equal(cf.fn_base, np.where(on, a["f_base[3]"], 0.0))
    assert np.array_equal(cf.ft_base, np.where(on, a["f_base[2]"], 0.0))
    assert np.array_equal(s.pos, np.stack([a["x"], a["y"]], axis=1))


# -- (c) damaged dumps ----------------------------------------------------------------------
def _rows(text: str) -> tuple[list[str], int]:
    """The lines of a dump and the index of its first data row."""
    lines = text.splitlines(keepends=True)
    return lines, next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")
                       or ln.startswith("ITEM: ENTRIES")) + 1


def _cut_mid_row(text):
    lines, head = _rows(text)
    row = lines[head + 20].split()
    return "".join(lines[:head + 20]) + " ".join(row[:len(row) // 2])


def _bad_number(text):
    lines, head = _rows(text)
    row = lines[head + 7].split()
    row[3] = row[3][:3] + "#" + row[3][4:]
    lines[head + 7] = " ".join(row) + "\n"
    return "".join(lines)


def _no_timestep(text):
    return text.replace("ITEM: TIMESTEP\n", "", 1)


def _rename_column(text):
    return text.replace(" radius ", " radiuz ", 1).replace(" c_pl[1] ", " c_pl[9] ", 1)


def _swap_rows(text):
    lines, head = _rows(text)
    lines[head + 3], lines[head + 4] = lines[head + 4], lines[head + 3]
    return "".join(lines)


def _move_contact(text):
    """One contact pair's second atom replaced by a disk far from the first."""
    lines, head = _rows(text)
    row = lines[head].split()
    far = 1 if int(row[0]) > 30 else 60
    lines[head] = " ".join([row[0], str(far), *row[2:]]) + "\n"
    return "".join(lines)


def _cut_at_row(text):
    return "".join(text.splitlines(keepends=True)[:-5])


def _nan_value(text):
    """The last value of the first row made NaN (a blown-up run's dump)."""
    lines, head = _rows(text)
    row = lines[head].split()
    lines[head] = " ".join([*row[:-1], "nan"]) + "\n"
    return "".join(lines)


DAMAGE = {"cut_mid_row": _cut_mid_row, "cut_at_row": _cut_at_row, "nan": _nan_value,
          "bad_number": _bad_number,
          "no_timestep": _no_timestep, "empty": lambda text: "",
          "binary": lambda text: "\x00\x9f\x92\x96 garbage\n"}


def _damaged(tmp_path, which: str, damage) -> tuple[Path, Path]:
    """Copies of the run's dumps in tmp_path, the ``which`` one ("atoms" or "contacts")
    damaged; returns (atoms, contacts)."""
    paths = []
    for kind, src in (("atoms", ATOMS), ("contacts", CONTACTS)):
        dst = tmp_path / src.name
        text = src.read_text()
        dst.write_bytes((damage(text) if kind == which else text).encode("latin-1"))
        paths.append(dst)
    return paths[0], paths[1]


def _to_state(atoms, contacts):
    cfg = gen.run_config()
    return to_state(atoms, contacts, cfg.box_width, cfg.contact_law(), cfg.skin, 0.0, 0)


def _refused(exc_info, path):
    msg = str(exc_info.value)
    assert "\n" not in msg and str(path) in msg, msg


@pytest.mark.parametrize("which", ["atoms", "contacts"])
@pytest.mark.parametrize("damage", DAMAGE)
def test_damaged_dump_is_refused(which, damage, tmp_path):
    atoms, contacts = _damaged(tmp_path, which, DAMAGE[damage])
    bad = atoms if which == "atoms" else contacts
    with pytest.raises(DumpError) as e:
        read_dump(bad)
    _refused(e, bad)
    with pytest.raises(DumpError) as e:
        _to_state(atoms, contacts)
    _refused(e, bad)


@pytest.mark.parametrize("which, damage", [("atoms", _rename_column),
                                           ("contacts", _rename_column),
                                           ("atoms", _swap_rows), ("contacts", _move_contact)],
                         ids=["atoms-column", "contacts-column", "atoms-order",
                              "contacts-pair"])
def test_inconsistent_dumps_are_refused(which, damage, tmp_path):
    """Dumps that parse but contradict the deck's columns or each other."""
    atoms, contacts = _damaged(tmp_path, which, damage)
    read_dump(atoms), read_dump(contacts)
    with pytest.raises(DumpError) as e:
        _to_state(atoms, contacts)
    _refused(e, atoms if which == "atoms" else contacts)

