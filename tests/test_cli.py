"""The ``diskpile`` command line: ``config show`` / ``config check`` and error reporting."""

import importlib
import subprocess
import sys

import pytest

from diskpile.cli.main import main
from diskpile.config import RunConfig, dumps, loads

from conftest import run_cli


def test_show_defaults_loads_back(capsys):
    assert main(["config", "show"]) == 0
    out = capsys.readouterr().out
    assert loads(out) == RunConfig()
    comments = [line for line in out.splitlines() if line.startswith("#")]
    text = "\n".join(comments)
    for fragment in ("8-8 mm", "8 mm-base", "e clamped", "e unclamped", "t_c/dt",
                     "kn' = 1.997e+04", "kt' = 3994", "eta_n' = 49.72", "dt' = 9.993e-06",
                     "Table 1 lists e = 0.6 together with eta_n = 1.00 kg/s"):
        assert fragment in text


def test_show_file_loads_back(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("seed = 5\n[contact]\ndamping = 'restitution'\nrestitution = 0.6\n")
    assert main(["config", "show", str(path)]) == 0
    out = capsys.readouterr().out
    cfg = loads(out)
    assert cfg.seed == 5 and cfg.contact.damping == "restitution"
    assert "clamped e = 0.6" in out
    assert "0.6000" in out  # every pair has clamped e = 0.6


def test_check_ok(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text(dumps(RunConfig()))
    assert main(["config", "check", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok\n"


@pytest.mark.parametrize("text, fragment", [
    ("[contact]\nkn = -1.0\n", "contact.kn = -1.0: must be > 0"),
    ("[contact]\nfoo = 1\n", "unknown key 'contact.foo'"),
    ("[integration]\ndt = 1e-3\n", "integration.dt = 0.001: must be <="),
    ("[contact\n", "invalid TOML"),
])
def test_check_bad_file_one_line(tmp_path, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = run_cli("config", "check", str(path))
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"diskpile: error: {path}: ")
    assert fragment in lines[0]


def test_missing_file(tmp_path, capsys):
    path = tmp_path / "none.toml"
    assert main(["config", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"diskpile: error: {path}: cannot read: No such file or directory\n"


def test_traceback_flag(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[contact]\nkn = -1.0\n")
    result = run_cli("--traceback", "config", "check", str(path))
    assert result.returncode == 2
    assert "Traceback (most recent call last)" in result.stderr
    assert "ConfigError" in result.stderr
    assert result.stderr.splitlines()[-1].startswith("diskpile: error: ")
    assert "Traceback" not in run_cli("config", "check", str(path)).stderr


def test_usage_errors_exit_2(capsys):
    for argv in ([], ["config"], ["config", "check"], ["nope"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    capsys.readouterr()


def test_python_m_diskpile():
    result = subprocess.run([sys.executable, "-m", "diskpile", "config", "show"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0
    assert loads(result.stdout) == RunConfig()


def test_the_parser_imports_no_numerical_library():
    """``diskpile --help`` builds every command's parser without importing numpy, scipy,
    h5py, numba or matplotlib (0.1 s here against 1.2 s when config imported scipy): the
    library loads when a command runs. Checked by module, not by clock."""
    code = ("import sys; from diskpile.cli.main import build_parser; build_parser(); "
            "print(','.join(m for m in ('numpy', 'scipy', 'h5py', 'numba', 'matplotlib') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""


def test_version_is_the_package_version(capsys):
    import diskpile

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"diskpile {diskpile.__version__}"
    from importlib.metadata import version

    assert version("diskpile") == diskpile.__version__        # pyproject reads it


def test_help_shows_no_developer_paragraphs():
    """The module docstrings' "Room:" paragraphs (ARCHITECTURE.md) stay out of --help."""
    from diskpile.cli.main import COMMANDS, user_doc

    assert "Room:" not in run_cli("reproduce", "--help").stdout
    for _, module_name in COMMANDS:
        doc = importlib.import_module(module_name).__doc__
        assert "Room:" in doc and "Room:" not in user_doc(doc)
