"""``massprops bench``'s command line: its arguments, checked before any measurement, and
its help (the suite it runs: tests/massprops/bench/test_suite.py)."""

import subprocess
import sys

import pytest

from massprops.commands import bench


def test_the_defaults_measure_everything_with_seed_0():
    args = bench.build_parser("massprops bench").parse_args([])
    assert (args.quick, args.skip_ppo, args.strict, args.seed) == (False, False, False, 0)
    assert args.json is None and args.train_config is None


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--fast"], "unrecognized arguments: --fast"),
        (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
        (["--train-config", "defualt"], "--train-config: unknown train config 'defualt'"),
    ],
)
def test_bad_arguments_are_argparse_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        bench.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_json_path_whose_directory_cannot_be_created_is_an_argparse_error(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--quick", "--json", str(blocker / "sub" / "bench.json")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--json" in err and "cannot create its directory" in err
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--json", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "is a directory" in capsys.readouterr().err


def test_module_help_runs():
    done = subprocess.run(
        [sys.executable, "-m", "massprops.bench", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "--quick" in done.stdout and "--json" in done.stdout and "--skip-ppo" in done.stdout
