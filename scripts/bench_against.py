"""Run ``massprops bench`` on an earlier commit and on this checkout, one after the other on
the same machine, and print their figures side by side (with the ratio, this / earlier).

    python scripts/bench_against.py f1e0228 [--json PATH] [--report PATH]

The earlier commit is checked out in a temporary git worktree and run from its own source
(PYTHONPATH), with the packages installed here; both runs use fresh numba caches (a cache
written by one source tree is never read by the other). Figures are the host CPU's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KEYS = (
    ("single_steps_per_s", "single env steps/s"),
    ("vector_env_steps_per_s.16", "vector env N=16 env-steps/s"),
    ("vector_env_steps_per_s.256", "vector env N=256 env-steps/s"),
    ("vector_env_steps_per_s.1024", "vector env N=1024 env-steps/s"),
    ("compiled_floor_steps_per_s", "compiled floor steps/s (1 thread)"),
    ("reference_kernel_steps_per_s", "reference kernel steps/s (1 thread)"),
    ("vector_over_reference", "best vector env / reference kernel"),
    ("information_step_cost_ratio", "env step with / without the information, N=256"),
    ("ppo_env_time_fraction", "PPO: share of wall time in the env"),
    ("ppo_steps_per_s", "PPO steps/s (default training config, short run)"),
    ("ml_fit_ms", "ML fit of one 60 s episode, ms"),
    ("posterior_step_cost_ratio", "env step with / without the posterior terms, N=256"),
    ("map_fit_ms", "MAP fit of one 60 s flight episode, ms"),
)


def _get(data: dict, dotted: str):
    for part in dotted.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def _bench(source: Path, out: Path) -> tuple[dict, str]:
    """The bench's JSON and its printed report, run from ``source``."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    done = subprocess.run(
        [sys.executable, "-m", "massprops", "bench", "--json", str(out)],
        cwd=source,
        env=env,
        check=True,
        stdout=subprocess.PIPE,
        text=True,
    )
    return json.loads(out.read_text()), done.stdout


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ref", help="the earlier commit (any git revision)")
    parser.add_argument("--json", type=Path, help="write both runs' JSON here")
    parser.add_argument("--report", type=Path, help="write this checkout's bench report here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        before_tree = Path(tmp) / "before"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(before_tree), args.ref],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        try:
            before, _ = _bench(before_tree, Path(tmp) / "before.json")
            after, report = _bench(ROOT, Path(tmp) / "after.json")
        finally:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(before_tree)],
                cwd=ROOT,
                check=False,
                capture_output=True,
            )
    width = max(len(label) for _, label in KEYS) + 2
    print(f"{'measurement':<{width}}{args.ref:>12}{'this':>12}{'this / ' + args.ref:>16}")
    for key, label in KEYS:
        a, b = _get(before, key), _get(after, key)
        numbers = isinstance(a, (int, float)) and isinstance(b, (int, float))
        ratio = f"{b / a:.2f}x" if numbers and a else "–"
        cells = [f"{v:,.4g}" if isinstance(v, (int, float)) else "–" for v in (a, b)]
        print(f"{label:<{width}}{cells[0]:>12}{cells[1]:>12}{ratio:>16}")
    machine, load = after["machine"], (before["machine"], after["machine"])
    print(
        f"machine: {machine.get('cpu_model')}, {machine.get('cpu_count')} CPUs; 1-min load "
        f"{load[0]['load_average_1min']['start']:.2f} at the first run's start, "
        f"{load[1]['load_average_1min']['end']:.2f} at the last's end"
    )
    if args.report:
        args.report.write_text(report)
    if args.json:
        args.json.write_text(json.dumps({args.ref: before, "this": after}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
