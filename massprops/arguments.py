"""What every ``massprops`` command spells the same way: argparse types, the shared flags, the
old spellings kept one release as deprecated aliases, and the checks made before a long run.

One spelling per idea:

- ``--seeds START:COUNT`` (a bare COUNT means 0:COUNT): the plants and noise seeds a command
  flies (`seed_range`);
- ``--out DIR``: the command's output folder; ``--json PATH``: its summary as JSON;
- ``--processes N``; ``--ray`` (a switch) with ``--address HOST:PORT``;
- ``--env-config NAME|FILE`` and ``--env-kwarg KEY=VALUE``: the env (`add_env_arguments`);
- ``--plants randomized|nominal|population[:SPREAD]|FILE`` and ``--rate-shield``: the plants
  an evaluation flies and the rate shield (`add_plant_arguments`);
- ``--quiet``: no progress on stderr; ``--resume``: continue a run from its folder.

Bad input is an argparse error (exit code 2) naming the flag, before any work starts.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

# ----------------------------------------------------------------------------------------------
# Types
# ----------------------------------------------------------------------------------------------


def _int(text: str, minimum: int, what: str) -> int:
    """An integer >= ``minimum``, also written as a whole float (``1e6``)."""
    try:
        number = float(text)
        value = int(number) if number.is_integer() else int(text)
    except (ValueError, OverflowError):
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int(text, 0, "a non-negative integer")


def parse_seed_range(text: str) -> tuple[int, int]:
    """``START:COUNT`` -> (start, count); a bare ``COUNT`` is (0, count). ValueError naming
    what is wrong."""
    parts = str(text).strip().split(":")
    start = count = None
    if 1 <= len(parts) <= 2:
        try:
            numbers = [int(p) for p in parts]
        except ValueError:
            numbers = None
        if numbers is not None:
            start, count = (0, numbers[0]) if len(numbers) == 1 else numbers
    if start is None or start < 0 or count < 1:
        raise ValueError(
            f"{text!r}: expected START:COUNT (or a bare COUNT, meaning 0:COUNT) with "
            "START >= 0 and COUNT >= 1"
        )
    return start, count


def seed_range(text: str) -> tuple[int, int]:
    """argparse type of ``--seeds``: see `parse_seed_range`."""
    try:
        return parse_seed_range(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def parse_env_kwarg(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as YAML (numbers, booleans, lists)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--env-kwarg {text!r}: expected KEY=VALUE")
    key, value = text.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as error:
        raise argparse.ArgumentTypeError(f"--env-kwarg {text!r}: bad value ({error})") from None


_HOST_PORT = re.compile(r"^(ray://)?[A-Za-z0-9_.\-\[\]:]*[A-Za-z0-9_.\-\]]:\d{1,5}$")
RAY_ADDRESS_FORMS = "HOST:PORT, ray://HOST:PORT, auto or local"


def looks_like_ray_address(text: str) -> bool:
    """True for ``HOST:PORT``, ``ray://HOST:PORT``, ``auto`` and ``local``."""
    return text in ("auto", "local") or bool(_HOST_PORT.match(text))


def ray_address(text: str) -> str:
    """argparse type of ``--address``: one of `RAY_ADDRESS_FORMS`."""
    if not looks_like_ray_address(text):
        raise argparse.ArgumentTypeError(f"{text!r}: expected {RAY_ADDRESS_FORMS}")
    return text


# ----------------------------------------------------------------------------------------------
# Deprecated spellings
# ----------------------------------------------------------------------------------------------


def warn(parser: argparse.ArgumentParser, message: str) -> None:
    """A warning on stderr, in argparse's own form (``prog: warning: ...``)."""
    print(f"{parser.prog}: warning: {message}", file=sys.stderr)


class DeprecatedAlias(argparse.Action):
    """An old spelling, kept for one release: it stores what ``new`` stores and warns on
    stderr that ``new`` replaces it."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        self.new = new
        kwargs.setdefault("help", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        warn(parser, f"{option_string} is deprecated and will be removed; use {self.new}")
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def add_deprecated(
    parser: argparse.ArgumentParser, old: str, new: str, dest: str, **kwargs
) -> None:
    """Accept ``old`` as a hidden, warning alias of ``new`` (storing into ``dest``)."""
    parser.add_argument(old, dest=dest, action=DeprecatedAlias, new=new, **kwargs)


def add_deprecated_switch(
    parser: argparse.ArgumentParser, old: str, new: str, dest: str, value: Any = True
) -> None:
    """Accept the switch ``old`` as a hidden, warning alias of the switch ``new``."""
    add_deprecated(parser, old, new, dest, nargs=0, const=value, default=argparse.SUPPRESS)


def split_legacy_ray_address(parser: argparse.ArgumentParser, argv: Sequence[str]) -> list[str]:
    """``--ray ADDRESS`` and ``--ray=ADDRESS`` (the old optional value) as ``--ray --address
    ADDRESS``, with a deprecation warning. A word after ``--ray`` that is no Ray address
    (`looks_like_ray_address`) is left alone: ``--ray triple coast`` names two policies."""
    out: list[str] = []
    argv = list(argv)
    i = 0
    while i < len(argv):
        word = argv[i]
        if word.startswith("--ray="):
            address = word.split("=", 1)[1]
            warn(parser, f"--ray ADDRESS is deprecated; use --ray --address {address}")
            out += ["--ray", "--address", address]
        elif word == "--ray" and i + 1 < len(argv) and looks_like_ray_address(argv[i + 1]):
            warn(parser, f"--ray ADDRESS is deprecated; use --ray --address {argv[i + 1]}")
            out += ["--ray", "--address", argv[i + 1]]
            i += 1
        else:
            out.append(word)
        if word == "--":
            out += argv[i + 1 :]
            break
        i += 1
    return out


# ----------------------------------------------------------------------------------------------
# The shared flags
# ----------------------------------------------------------------------------------------------


def add_seeds(parser: argparse.ArgumentParser, default: str, what: str, flag="--seeds") -> None:
    """``--seeds START:COUNT`` (a bare COUNT means 0:COUNT)."""
    parser.add_argument(
        flag,
        type=seed_range,
        default=seed_range(default),
        metavar="START:COUNT",
        help=f"{what}: seeds START .. START+COUNT-1; a bare COUNT means 0:COUNT "
        f"(default: {default})",
    )


def add_out(parser: argparse.ArgumentParser, what: str) -> None:
    """``--out DIR``: the command's output folder."""
    parser.add_argument("--out", type=Path, metavar="DIR", help=what)


def add_json(parser: argparse.ArgumentParser, what: str = "also write the summary as JSON") -> None:
    """``--json PATH``."""
    parser.add_argument("--json", type=Path, metavar="PATH", help=what)


def add_processes(parser: argparse.ArgumentParser, what: str) -> None:
    """``--processes N``."""
    parser.add_argument(
        "--processes",
        type=positive_int,
        default=1,
        metavar="N",
        help=f"{what} in N worker processes (default 1; the numbers do not change)",
    )


def add_ray(parser: argparse.ArgumentParser, what: str) -> None:
    """``--ray`` (a switch) and ``--address HOST:PORT``."""
    parser.add_argument(
        "--ray",
        action="store_true",
        help=f"run {what} as Ray tasks (one CPU each; the numbers of --processes): on local "
        "Ray, or on the cluster at --address",
    )
    parser.add_argument(
        "--address",
        type=ray_address,
        metavar="HOST:PORT",
        help=f"with --ray: the Ray cluster to join ({RAY_ADDRESS_FORMS}; default: "
        "RAY_ADDRESS if set, else a local Ray)",
    )


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress on stderr."""
    parser.add_argument(
        "--quiet", action="store_true", help="no progress on stderr (results still print)"
    )


def add_priors(parser: argparse.ArgumentParser) -> None:
    """``--priors NAME``: the calibrated estimators' priors, an error preset's name."""
    parser.add_argument(
        "--priors",
        metavar="NAME",
        help="the priors of the estimators that model the calibration (map): an error "
        "preset's bounds (e.g. flight), whatever the world; default: the world's own bounds "
        "(none in the clean world)",
    )


def check_priors(parser: argparse.ArgumentParser, name: str | None) -> None:
    """An argparse error naming an unknown ``--priors`` preset (with a suggestion)."""
    if name is None:
        return
    from massprops_env.config import error_preset

    try:
        error_preset(name)
    except ValueError as error:
        parser.error(f"--priors: {error}")


def check_ray(parser: argparse.ArgumentParser, args: argparse.Namespace) -> str | None:
    """The Ray address to use (``"local"`` for a local Ray), or None without ``--ray``;
    argparse errors for ``--address`` without ``--ray`` and ``--ray`` with ``--processes``.
    With ``--ray`` it connects at once, so that a dead address fails before any work."""
    if not args.ray:
        if args.address is not None:
            parser.error(f"--address {args.address}: add --ray to run on Ray")
        return None
    if getattr(args, "processes", 1) > 1:
        parser.error("--ray and --processes: choose one")
    try:
        from agents.ray_cluster import connect
    except ImportError as error:  # pragma: no cover - the ray extra is missing
        parser.error(f"--ray needs the ray extra (pip install 'massprops[ray]'): {error}")
    address = args.address or ""
    try:
        connect(address or None)
    except ImportError as error:
        parser.error(f"--ray needs the ray extra (pip install 'massprops[ray]'): {error}")
    except ValueError as error:
        parser.error(str(error))
    return address or "local"


# ----------------------------------------------------------------------------------------------
# The env
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnvOverlay:
    """An env config file (``configs/env/*.yaml`` form): the env id it names, if any, and the
    env kwargs it sets (only those; they go over the base env's).

    Attributes:
        path: the file.
        env_id: its ``env_id``, or None if it names none.
        kwargs: its ``env_kwargs`` (validated against that env's fields).
    """

    path: Path
    env_id: str | None
    kwargs: dict[str, Any] = field(default_factory=dict)


def env_config(text: str) -> EnvOverlay:
    """argparse type of ``--env-config NAME|FILE``: a shipped env config name
    (``configs/env/NAME.yaml``) or a YAML file holding ``env_id`` and ``env_kwargs``."""
    from massprops_env.config import config_path, env_section, read_yaml

    try:
        path = config_path(text, "env")
        data = read_yaml(path)
        env_section(data, source=str(path))  # every key and value valid
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return EnvOverlay(path, data.get("env_id"), dict(data.get("env_kwargs") or {}))


@dataclass(frozen=True)
class PlantChoice:
    """What ``--plants`` asks for: the env's ``plant`` and, for the population, its
    ``population_spread`` (None: left as the env has it)."""

    plant: str
    population_spread: float | None = None

    def kwargs(self) -> dict[str, Any]:
        """The env kwargs it sets."""
        out: dict[str, Any] = {"plant": self.plant}
        if self.population_spread is not None:
            out["population_spread"] = self.population_spread
        return out


PLANTS_FORMS = "randomized, nominal, population, population:SPREAD or a plant file (YAML)"


def plants_choice(text: str) -> PlantChoice:
    """argparse type of ``--plants``: ``randomized`` (around Table 2), ``nominal`` (Table 2),
    ``population`` (the crew population; ``population:SPREAD`` widens every range by SPREAD
    >= 1 about the nominal member, 1.5 for the out-of-range plants), or the path of a plant
    file (`massprops_env.plant_files`, read and checked here: a bad file is the loader's
    error, naming the plant and the problem)."""
    from massprops_env.core.world.plants import PLANT_CHOICES
    from massprops_env.plant_files import load_plants

    name, colon, spread = str(text).partition(":")
    if name == "population":
        if not colon:
            return PlantChoice("population", 1.0)
        try:
            value = float(spread)
        except ValueError:
            value = float("nan")
        if not value >= 1.0:
            raise argparse.ArgumentTypeError(
                f"{text!r}: the population's spread must be a number >= 1 (population:1.5)"
            )
        return PlantChoice("population", value)
    if text in PLANT_CHOICES:
        return PlantChoice(text)
    path = Path(text)
    if path.suffix.lower() not in (".yaml", ".yml") and not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r}: expected {PLANTS_FORMS}")
    try:
        load_plants(path)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return PlantChoice(str(path))


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """``--plants`` (`plants_choice`) and ``--rate-shield`` / ``--no-rate-shield``; both go
    over the env's kwargs in `resolve_env`."""
    parser.add_argument(
        "--plants",
        type=plants_choice,
        metavar="randomized|nominal|population[:SPREAD]|FILE",
        help="the plants every policy flies: randomized (around Table 2), nominal (Table 2), "
        "population (the crew population; population:1.5 widens every range 1.5x about its "
        "nominal member: the out-of-range plants), or a plant file FILE.yaml of K plants "
        "(seed START+i flies plant i mod K); default: the env's",
    )
    parser.add_argument(
        "--rate-shield",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="fly every policy with the rate shield on (a command that could take any of the "
        "plants past the rate limit is flown as a coast, and counted) or off; default: the "
        "env's",
    )


def plant_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The env kwargs ``--plants`` and ``--rate-shield`` set (none if not given)."""
    out: dict[str, Any] = {}
    choice: PlantChoice | None = getattr(args, "plants", None)
    if choice is not None:
        out.update(choice.kwargs())
    if getattr(args, "rate_shield", None) is not None:
        out["rate_shield"] = bool(args.rate_shield)
    return out


def add_env_arguments(parser: argparse.ArgumentParser, default_env: str) -> None:
    """``--env-id``, ``--env-config NAME|FILE`` and ``--env-kwarg KEY=VALUE`` (repeatable)."""
    from massprops_env.config import ENV_DEFAULTS

    parser.add_argument(
        "--env-id", choices=sorted(ENV_DEFAULTS), help=f"the env (default: {default_env})"
    )
    parser.add_argument(
        "--env-config",
        type=env_config,
        metavar="NAME|FILE",
        help="an env config: a name of configs/env/ (e.g. flight, nominal) or a YAML file with "
        "env_id and env_kwargs; its env_id and kwargs go over the base env",
    )
    parser.add_argument(
        "--env-kwarg",
        action="append",
        type=parse_env_kwarg,
        default=[],
        metavar="KEY=VALUE",
        help="set one env kwarg, over --env-config (repeatable), e.g. --env-kwarg "
        "estimator=bias_compensated",
    )


def resolve_env(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    base_id: str,
    base_kwargs: dict[str, Any] | None,
) -> tuple[str, dict[str, Any]]:
    """The env a command runs on: ``--env-id``, else ``--env-config``'s id, else ``base_id``;
    its kwargs are ``base_kwargs`` (if the id is ``base_id``; else the id's defaults) with the
    env config's kwargs, then ``--env-kwarg``, then ``--plants`` and ``--rate-shield`` (if
    the command has them) over them. Argparse errors name a conflict or a bad value."""
    from massprops_env.config import ENV_DEFAULTS, EnvConfig

    overlay: EnvOverlay | None = args.env_config
    file_id = overlay.env_id if overlay is not None else None
    if args.env_id is not None and file_id is not None and args.env_id != file_id:
        parser.error(
            f"--env-id {args.env_id} and --env-config {overlay.path} (env_id {file_id}) "
            "disagree: give one"
        )
    env_id = args.env_id or file_id or base_id
    base = base_kwargs if (env_id == base_id and base_kwargs is not None) else None
    base = base if base is not None else ENV_DEFAULTS[env_id].as_kwargs()
    overrides = {
        **(overlay.kwargs if overlay is not None else {}),
        **dict(args.env_kwarg),
        **plant_overrides(args),
    }
    try:
        return env_id, EnvConfig.from_kwargs(base, **overrides).as_kwargs()
    except (TypeError, ValueError) as error:
        parser.error(str(error))


# ----------------------------------------------------------------------------------------------
# Output locations
# ----------------------------------------------------------------------------------------------


def check_output_file(parser: argparse.ArgumentParser, path: Path | None, flag: str) -> None:
    """Before a long run: ``path`` must be a file path whose folder exists or can be made;
    otherwise an argparse error naming ``flag`` (exit code 2)."""
    if path is None:
        return
    if path.is_dir():
        parser.error(f"{flag} {path}: is a directory, expected a file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"{flag} {path}: cannot create its directory: {error}")


def check_output_dir(parser: argparse.ArgumentParser, path: Path | None, flag: str) -> None:
    """Before a long run: ``path`` must be a folder that exists or can be made."""
    if path is None:
        return
    if path.exists() and not path.is_dir():
        parser.error(f"{flag} {path}: is a file, expected a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"{flag} {path}: cannot create the folder: {error}")


def command_line(prog: str, argv: Sequence[str] | None) -> str:
    """The command as typed (``prog`` and its arguments), for a run folder's command.txt, with
    absolute paths inside the working directory made relative to it (`portable_path`), so
    that a committed run reads the same on every clone."""
    import os
    import shlex

    from agents.run_folder import portable_path

    def portable(word: str) -> str:
        flag, equals, value = word.partition("=") if word.startswith("--") else ("", "", word)
        if os.path.isabs(value):
            value = portable_path(value)
        return f"{flag}{equals}{value}"

    words = [portable(w) for w in (sys.argv[1:] if argv is None else argv)]
    return shlex.join([*prog.split(), *words])
