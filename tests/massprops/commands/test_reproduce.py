"""``massprops reproduce``: the seeds flag, the outputs, progress, errors; the base install
(no tqdm) still shows progress."""

import subprocess
import sys
from pathlib import Path

import pytest

from massprops.commands.reproduce import main
from massprops.reproduce import REPRODUCTION_STEPS

REPO = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("seeds", ["0", "-3", "many", "5:0", "-1:3"])
def test_bad_seeds_are_an_argparse_error_naming_seeds(seeds, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--seeds", seeds])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--seeds" in err and "START:COUNT" in err and "Traceback" not in err


def test_json_path_that_cannot_be_created_is_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        main(["--seeds", "1", "--json", str(blocker / "results.json")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--json" in err and "cannot create" in err
    with pytest.raises(SystemExit):
        main(["--seeds", "1", "--out", str(blocker)])
    assert "--out" in capsys.readouterr().err


def test_figures_go_into_out_with_progress_and_the_old_flag_warns(tmp_path, capsys):
    directory = tmp_path / "figures" / "new"
    assert main(["--seeds", "2", "--out", str(directory)]) == 0
    err = capsys.readouterr().err
    total = REPRODUCTION_STEPS
    assert f"reproduce: 0/{total} steps" in err and f"reproduce: {total}/{total} steps" in err
    names = {"rates_cond_single.png", "rates_cond_triple.png", "rates_cond_thrusting.png"}
    names.add("polhode.png")
    assert {p.name for p in directory.iterdir()} == names
    for name in names:
        data = (directory / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000, name
    old = tmp_path / "old"
    assert main(["--seeds", "1", "--figures", str(old), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "--figures is deprecated and will be removed; use --out" in err
    assert "steps" not in err and len(list(old.iterdir())) == 4


def test_without_tqdm_a_terminal_still_gets_plain_progress_lines():
    """The base install has no tqdm: the command falls back to plain lines."""
    code = (
        "import sys; sys.modules['tqdm'] = None\n"
        "from massprops.progress import Progress\n"
        "class Terminal:\n"
        "    def __init__(self): self.text = ''\n"
        "    def isatty(self): return True\n"
        "    def write(self, text): self.text += text\n"
        "    def flush(self): pass\n"
        "stream = Terminal()\n"
        "progress = Progress('reproduce', 'steps', stream=stream)\n"
        "progress(0, 2); progress(2, 2, 'case 7')\n"
        "print(stream.text)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO
    )
    assert done.returncode == 0, done.stderr
    assert "reproduce: 0/2 steps" in done.stdout and "2/2 steps (100 %)" in done.stdout
