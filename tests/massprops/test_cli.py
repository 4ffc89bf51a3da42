"""The ``massprops`` dispatcher: a help line per subcommand, --version, lazy subcommands."""

import subprocess
import sys
from pathlib import Path

import pytest

from massprops.cli import SUBCOMMANDS, main

REPO = Path(__file__).resolve().parents[2]


def test_help_has_a_line_per_subcommand_and_loads_none_of_them(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name, text in SUBCOMMANDS.items():
        assert name in out and text.split()[0] in out
    code = (
        "import sys; from massprops.cli import main\n"
        "try: main(['--help'])\nexcept SystemExit: pass\n"
        "print([m for m in ('massprops.commands.train', 'agents', 'massprops_env', 'numba', "
        "'torch') if m in sys.modules])"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_version_prints_the_package_version(capsys):
    from massprops_env import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"massprops {__version__}"


def test_an_unknown_subcommand_or_none_is_an_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["trian"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'trian'" in capsys.readouterr().err
    assert main([]) == 2
    assert "usage: massprops" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_has_its_help(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: massprops {name}" in out and "--quiet" in out


def test_python_dash_m_massprops_is_the_command():
    done = subprocess.run(
        [sys.executable, "-m", "massprops", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert done.returncode == 0 and done.stdout.startswith("massprops ")
