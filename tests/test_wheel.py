"""The wheel works on its own: built with ``python -m build``, installed non-editable in a
fresh virtual environment and run from a folder outside the repository.

Two environments: one with the ``train`` and ``ray`` extras runs the commands a user runs
first (``--version``, a short training with its comparison, a small robustness run, the smoke
sweep, an env preset by name); one with the base install only makes and steps the env
without torch. Every command must exit 0, the imported packages must be the installed ones
(not the checkout's) and the outputs must exist.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints.txt"


def run(args, cwd: Path, timeout: float = 1200, env: dict | None = None, check: bool = True):
    """Run ``args`` in ``cwd`` with a clean PYTHONPATH (nothing of the checkout on it)."""
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RAY_ADDRESS")}
    environment.update(env or {})
    result = subprocess.run(
        [str(a) for a in args],
        cwd=cwd,
        env=environment,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )
    if check:
        assert result.returncode == 0, (
            f"{' '.join(map(str, args))} exited {result.returncode}\n"
            f"stdout:\n{result.stdout[-4000:]}\nstderr:\n{result.stderr[-4000:]}"
        )
    return result


def timed(label: str, args=None, call=None, **kwargs):
    """``run(args, **kwargs)`` (or ``call()``), printing how long it took (``pytest -s``)."""
    start = time.perf_counter()
    result = run(args, **kwargs) if call is None else call()
    print(f"wheel test: {label} {time.perf_counter() - start:.0f} s", flush=True)
    return result


def source_copy(target: Path) -> Path:
    """The checkout's files (tracked and new, not ignored) copied to ``target``, so that the
    build writes its ``build/`` and ``*.egg-info`` there and not into the checkout."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    if listed.returncode == 0:
        for name in filter(None, listed.stdout.split("\0")):
            source = ROOT / name
            if source.is_file():
                (target / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(source, target / name)
    else:  # not a git checkout (an unpacked sdist, say)
        shutil.copytree(
            ROOT,
            target,
            dirs_exist_ok=True,
            ignore=shutil.ignore_patterns(
                ".git", "runs", "build", "dist", "site", "*.egg-info", "__pycache__", ".ci"
            ),
        )
    return target


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    source = source_copy(tmp_path_factory.mktemp("source"))
    dist = tmp_path_factory.mktemp("dist")
    timed("build", [sys.executable, "-m", "build", "--wheel", "--outdir", dist, source], cwd=source)
    wheels = sorted(dist.glob("massprops-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def fresh_venv(path: Path) -> Path:
    """A new virtual environment at ``path``; its ``bin`` folder."""
    run([sys.executable, "-m", "venv", path], cwd=path.parent)
    return path / "bin"


def pip_install(bin_dir: Path, requirement: str, cwd: Path) -> None:
    run(
        [bin_dir / "python", "-m", "pip", "install", "-q", "-c", CONSTRAINTS, requirement],
        cwd=cwd,
        timeout=1800,
    )


def assert_installed_outside_checkout(python: Path, venv: Path, cwd: Path) -> None:
    out = run(
        [
            python,
            "-c",
            "import agents, massprops, massprops_env\n"
            "for m in (agents, massprops, massprops_env): print(m.__file__)",
        ],
        cwd=cwd,
    ).stdout.split()
    assert len(out) == 3
    for path in map(Path, out):
        assert path.resolve().is_relative_to(venv.resolve()), path
        assert not path.resolve().is_relative_to(ROOT), path


def test_wheel_with_train_and_ray_runs_the_commands(wheel, tmp_path):
    from massprops_env import __version__

    venv = tmp_path / "venv"
    bin_dir = fresh_venv(venv)
    work = tmp_path / "work"  # outside the checkout: no configs/ or results/ to lean on
    work.mkdir()
    timed("install", None, lambda: pip_install(bin_dir, f"{wheel}[train,ray]", cwd=work))
    assert_installed_outside_checkout(bin_dir / "python", venv, work)
    massprops = bin_dir / "massprops"

    assert run([massprops, "--version"], cwd=work).stdout.strip() == f"massprops {__version__}"

    timed(
        "train",
        [
            massprops,
            "train",
            "--total-timesteps",
            "20000",
            "--evaluate",
            "triple",
            "--eval-seeds",
            "100000:20",
            "--out",
            work / "run",
            "--quiet",
        ],
        cwd=work,
    )
    for name in ("final_model.zip", "config.yaml", "summary.json", "command.txt"):
        assert (work / "run" / name).is_file(), name
    assert json.loads((work / "run" / "summary.json").read_text())["timesteps"] >= 20000

    # the flight world's errors come from the installed presets; two cheap estimators (the
    # wheel's files are under test here, not the estimators)
    timed(
        "robustness",
        [
            massprops,
            "robustness",
            "triple",
            "--sources",
            "clean,flight",
            "--seeds",
            "0:4",
            "--estimators",
            "lse,lse_bias",
            "--out",
            work / "rob",
            "--quiet",
        ],
        cwd=work,
    )
    for name in ("robustness.json", "robustness.md", "heatmap.png"):
        assert (work / "rob" / name).is_file(), name
    text = (work / "rob" / "robustness.md").read_text()
    assert "flight" in text and "triple" in text

    timed("sweep", [massprops, "sweep", "smoke", "--out", work / "sweep", "--quiet"], cwd=work)
    for name in ("results.json", "results.md", "best.yaml"):
        assert (work / "sweep" / name).is_file(), name

    printed = run(
        [
            bin_dir / "python",
            "-c",
            "from massprops_env.config import load_env_config; print(load_env_config('flight'))",
        ],
        cwd=work,
    ).stdout
    assert "MassProps/SaferInertia-v0" in printed and "thrust_error" in printed


def test_base_wheel_makes_the_env_without_torch(wheel, tmp_path):
    venv = tmp_path / "venv"
    bin_dir = fresh_venv(venv)
    work = tmp_path / "work"
    work.mkdir()
    timed("install (base)", None, lambda: pip_install(bin_dir, str(wheel), cwd=work))
    python = bin_dir / "python"

    no_torch = run([python, "-c", "import torch"], cwd=work, check=False)
    assert no_torch.returncode != 0 and "No module named 'torch'" in no_torch.stderr
    installed = run([python, "-m", "pip", "list", "--format=json"], cwd=work).stdout
    names = {p["name"].lower() for p in json.loads(installed)}
    assert {"massprops", "gymnasium", "numba"} <= names
    assert not names & {"torch", "stable-baselines3", "tensorboard", "ray"}, names

    printed = run(
        [
            python,
            "-c",
            "import gymnasium as gym, massprops_env\n"
            "env = gym.make('MassProps/SaferInertia-v0')\n"
            "obs, info = env.reset(seed=0)\n"
            "for _ in range(5):\n"
            "    obs, reward, terminated, truncated, info = env.step(7)\n"
            "print(massprops_env.__file__, obs.shape, info['jet_seconds_used'])",
        ],
        cwd=work,
    ).stdout.split()
    assert Path(printed[0]).resolve().is_relative_to(venv.resolve())
    assert printed[1:] == ["(8,)", "5.0"]
