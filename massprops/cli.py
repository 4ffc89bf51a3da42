"""The ``massprops`` command: one entry point, one subcommand per job.

The application layer: it may reach both packages (``massprops_env`` and ``agents``), and
neither of them imports it.

Each subcommand is a module of `massprops.commands` with ``build_parser(prog)`` and
``main(argv, prog)``; a module is imported only when its subcommand runs, so ``massprops
--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

SUBCOMMANDS = {
    "train": "train a PPO excitation policy from a YAML config, then compare it on held-out plants",
    "evaluate": "compare policies on the same held-out plants and gyro noise",
    "robustness": "policies x estimators under each jet, gyro and environment error (resumable)",
    "sweep": "training points x seeds on Ray Tune, from a sweep YAML (resumable)",
    "reproduce": "reproduce the paper's cases 1-4 and 7 (Tables 3-5) and its figures",
    "bench": "measure the env, vector-env, estimator and PPO speed against the targets",
    "benchmark": "score cards of policies in the registered worlds, and the leaderboard",
    "dataset": "a policy's episodes in a registered world as a Minari dataset (offline RL)",
}
"""Every subcommand (the module ``massprops.commands.<name>``) and its help line."""


def settle_threads() -> None:
    """Thread settings for the command's own process, before numba and numpy start theirs:
    numba's idle OpenMP workers sleep instead of spinning (OMP_WAIT_POLICY=PASSIVE), and
    OpenBLAS runs the estimators' small QR and solves on one thread (OPENBLAS_NUM_THREADS=1).

    Spinning workers starve whatever runs next on a small machine (PPO's update between env
    steps, a second process); a multi-threaded BLAS call on a 7x7 or 300x7 matrix costs more
    in thread hand-offs than it saves. The libraries leave the environment alone, and a value
    already set wins.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


class _Version(argparse.Action):
    """``--version``: the package's version, read only when asked (importing the env package
    costs more than the help)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=argparse.SUPPRESS, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from massprops_env import __version__

        print(f"massprops {__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="massprops",
        description="SAFER mass-property estimation (Tanygin & Williams 1997) as a learning\n"
        "problem: reproduce the paper, train and evaluate excitation policies, test them\n"
        "against the real jetpack's errors.",
        epilog="Run 'massprops SUBCOMMAND --help' for a subcommand's options. The subcommands\n"
        "spell the same things the same way: --seeds START:COUNT, --out DIR, --json PATH,\n"
        "--processes N, --ray [--address HOST:PORT], --env-config NAME|FILE,\n"
        "--env-kwarg KEY=VALUE, --resume, --quiet.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_Version, help="print the version and exit")
    commands = parser.add_subparsers(title="subcommands", metavar="SUBCOMMAND")
    for name, text in SUBCOMMANDS.items():
        commands.add_parser(name, help=text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if argv and argv[0] in SUBCOMMANDS:
        settle_threads()
        module = importlib.import_module(f"massprops.commands.{argv[0]}")
        return int(module.main(argv[1:], prog=f"massprops {argv[0]}") or 0)
    if not argv:
        parser.print_help(sys.stderr)
        return 2
    parser.parse_args(argv)  # --help, --version, or an argparse error naming the subcommand
    parser.print_help(sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
