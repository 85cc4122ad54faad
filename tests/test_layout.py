"""The source tree keeps its architecture (ARCHITECTURE.md): every module's opening
docstring states its room and every diskpile module it imports, modules over 500 lines say
why, and the layers import downwards only."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "diskpile"
#: a module this long must say why in its docstring ("Long because ...")
MAX_LINES = 500
#: layer -> the diskpile modules (prefixes) it must not import
FORBIDDEN = {
    "native": ("analysis", "measure", "theory", "report", "protocol", "lammps", "ensemble",
               "sweep", "config", "runfile"),
    "measure": ("native", "protocol", "lammps", "report", "analysis", "ensemble", "sweep"),
    "theory": ("native", "protocol", "lammps", "report", "analysis", "ensemble", "sweep"),
    "config": ("native", "measure", "theory", "report", "protocol", "lammps", "analysis"),
    "stages": ("",),
    "results": ("native", "measure", "theory", "report", "protocol", "lammps", "analysis"),
    "frame": ("native", "measure", "theory", "report", "protocol", "lammps", "analysis"),
}


def module_name(path: Path) -> str:
    """The dotted name of a source file under src/."""
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(dotted: str) -> bool:
    p = SRC.parent.joinpath(*dotted.split("."))
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def internal_imports(path: Path) -> list[str]:
    """The diskpile modules ``path`` imports (anywhere in it, lazy imports included),
    relative to the package: ``"measure.tessellation"``, ``"native"``..."""
    mod = module_name(path)
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                parent = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "diskpile":
                parent = node.module
            else:
                continue
            for alias in node.names:
                child = f"{parent}.{alias.name}"
                found.add(child if _is_module(child) else parent)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "diskpile"}
    found.discard("diskpile")
    found.discard(mod)
    return sorted(d.removeprefix("diskpile.") for d in found)


MODULES = sorted(SRC.rglob("*.py"))


def _room(path: Path) -> str:
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    m = re.search(r"(?:^|\n\n)Room: (.*?)(?:\n\n|$)", doc, re.S)
    return " ".join(m.group(1).split()) if m else ""


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_module_states_its_room_and_imports(path):
    room = _room(path)
    assert room, f"{path}: the opening docstring has no 'Room:' paragraph"
    missing = [d for d in internal_imports(path) if f"``{d}``" not in room]
    assert not missing, f"{path}: its Room paragraph does not name its imports {missing}"
    if len(path.read_text().splitlines()) > MAX_LINES:
        assert "Long because" in room, f"{path}: over {MAX_LINES} lines without saying why"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_layers_import_downwards(path):
    mod = module_name(path).removeprefix("diskpile.")
    layer = mod.split(".")[0]
    banned = FORBIDDEN.get(layer, ())
    bad = [d for d in internal_imports(path) if d.split(".")[0] != layer
           and any(d == b or d.startswith(b + ".") or b == "" for b in banned)]
    assert not bad, f"{mod} imports {bad}, above its layer (ARCHITECTURE.md)"


def test_the_import_reader_sees_lazy_and_relative_imports():
    """The reader the two tests above rest on, on modules whose imports are known."""
    assert internal_imports(SRC / "native" / "layout.py") == ["native._jit", "native.contact"]
    assert "lammps" in internal_imports(SRC / "protocol.py")          # imported lazily
    assert "measure.elastic" in internal_imports(SRC / "analysis.py")  # from .measure import
