"""Policy files and external policies, loaded without running anyone's code by accident.

Beside the policies known by name, `agents.evaluate.make_policy` (and so ``massprops
evaluate``) takes these kinds:

- A stable-baselines3 model: a .zip, or a run folder of ``massprops train`` (`load_sb3_policy`).
  A model zip's ``data`` entry is JSON in which SB3 cloudpickles every object it cannot write
  as JSON (the entries holding ":serialized:"); unpickling one can run any code the file
  carries, so none is ever decoded. The policy is rebuilt from plain information only: its
  class from the readable fields SB3 writes beside each pickle, its architecture (net_arch,
  activation_fn) from the run folder's config.yaml when the zip sits in one, else from those
  readable fields; the observation and action spaces from the env evaluated. The weights come
  from the zip's ``policy.pth`` through ``torch.load(weights_only=True)``, which reads tensors
  and plain containers only, and must fit the architecture exactly. A zip whose architecture
  only a pickle tells is refused (`UntrustedPickleError`) unless it is trusted
  (``trust_pickle=True``; ``--trust-pickle`` on the command line): then SB3 loads it as SB3
  does, unpickling.
- VecNormalize statistics of a run trained with ``normalize_observations``: read from the plain
  arrays ``vecnormalize.npz`` (``best_vecnormalize.npz`` for the best model) that ``massprops
  train`` writes beside SB3's pickle (`save_observation_statistics`); a run holding only the
  pickle is refused without trust.
- An RLlib run folder or checkpoint: RLlib's checkpoints are pickles, so only with trust
  (`agents.evaluate.make_policy` refuses them otherwise).
- ``module:function`` or ``module:attribute`` (a module on sys.path, dotted, or a file:
  ``path/to/file.py:function``; `resolve_callable`): a Python callable taking a batch of
  observations, float32 (N, obs_dim), and returning one action per observation, (N,) integers
  for the Discrete action space or (N, k) for MultiDiscrete (`CallablePolicy`). An object with
  the `agents.rollout.Policy` methods (``reset(env)``, ``act(obs, env)``) is flown as it is, a
  ``torch.nn.Module`` as a TorchScript file is. Naming one imports its module, which runs the
  module's code: that is what naming it asks for.
- A TorchScript file (.pt or .ts, saved with ``torch.jit.save``; `load_torchscript_policy`):
  called on a float32 tensor (N, obs_dim), it returns action logits, (N, n_actions) (for
  MultiDiscrete each component's, concatenated), whose argmax is the action, or the actions
  themselves (`TorchModulePolicy`). ``torch.jit.load`` unpickles no Python object: the archive
  holds TorchScript code and tensors, read by torch's own reader, and the code runs in the
  TorchScript interpreter, which calls only TorchScript's operators, not arbitrary Python.
  Loading one thus trusts the file with what torch's operators can do (some, such as
  ``torch.from_file``, read files), not with Python.

External policies' actions are checked on every step (`checked_actions`): their shape, that
they are integers (or integral floats) and that they lie in the env's action space; a wrong
one is a ValueError naming the policy, what it returned and what was expected.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import io
import json
import re
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml

TRUST_HINT = "--trust-pickle (command line) or trust_pickle=True (API)"
"""How a caller trusts a pickled policy file explicitly."""
TORCHSCRIPT_SUFFIXES = (".pt", ".ts")
SB3_POLICY_CLASSES = {
    ("stable_baselines3.common.policies", "ActorCriticPolicy"): "ActorCriticPolicy",
    ("sb3_contrib.common.maskable.policies", "MaskableActorCriticPolicy"): (
        "MaskableActorCriticPolicy"
    ),
}
"""(module, class) of the SB3 policies rebuilt from plain information: PPO's (``massprops
train`` trains ``MlpPolicy``, an ActorCriticPolicy) and sb3_contrib's MaskablePPO's."""
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid")
"""The ``torch.nn`` activations a model's readable fields may name."""
FLAG_KWARGS = ("ortho_init", "share_features_extractor", "normalize_images")
"""Policy kwargs read from a model's readable fields when they are booleans."""
CALLABLE_SPEC = re.compile(
    r"(?P<module>[A-Za-z_][\w.]*|.+\.py):(?P<attribute>[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)"
)
"""``module:attribute`` or ``path/to/file.py:attribute`` (the attribute may be dotted)."""
_UNKNOWN = object()


class UntrustedPickleError(ValueError):
    """A policy file that only unpickling could load, refused because it was not trusted."""


def refuse_pickle(path: str | Path, what: str) -> NoReturn:
    """Raise `UntrustedPickleError` for ``path``, which ``what`` describes."""
    raise UntrustedPickleError(
        f"{str(path)!r}: {what}. Loading it would unpickle it, and unpickling runs whatever "
        f"code the file carries; if you trust this file, load it with {TRUST_HINT}"
    )


def env_spaces(env_id: str, env_kwargs: dict[str, Any]):
    """(action space, observation space) of one env ``env_id`` with ``env_kwargs`` over its
    registered defaults."""
    from massprops_env.config import ENV_DEFAULTS, EnvConfig
    from massprops_env.env import make_spaces

    defaults = ENV_DEFAULTS[env_id].as_kwargs() if env_id in ENV_DEFAULTS else None
    config = EnvConfig.from_kwargs(defaults, **dict(env_kwargs or {}))
    return make_spaces(config.episode_params())


# ----------------------------------------------------------------------------------------------
# stable-baselines3 model zips
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SB3Architecture:
    """What rebuilds an SB3 policy without unpickling.

    Attributes:
        policy_class: a value of `SB3_POLICY_CLASSES`.
        policy_kwargs: the policy's keyword arguments in plain form: ``net_arch`` a list of
            layer widths or a {"pi": [...], "vf": [...]} mapping, ``activation_fn`` the name of
            a ``torch.nn`` class (one of `ACTIVATIONS`), and any of `FLAG_KWARGS`.
        source: where they were read (the run's config.yaml, or the zip's readable fields).
    """

    policy_class: str
    policy_kwargs: dict[str, Any]
    source: str


@dataclass(frozen=True, eq=False)
class ObservationStatistics:
    """A VecNormalize's observation statistics: observations are flown as
    clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)."""

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float = 10.0
    epsilon: float = 1e-8


@dataclass(frozen=True, eq=False)
class SB3LoadPlan:
    """What `load_sb3_policy` reads before it builds anything (`plan_sb3_load`)."""

    path: Path
    data: dict[str, Any]
    weights: bytes
    architecture: SB3Architecture
    statistics: ObservationStatistics | None


def read_sb3_zip(path: str | Path) -> tuple[dict[str, Any], bytes]:
    """(the JSON of the zip's ``data`` entry, the bytes of its ``policy.pth``); nothing is
    unpickled. ValueError naming the file if it is no SB3 model zip."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            missing = [n for n in ("data", "policy.pth") if n not in names]
            if missing:
                raise ValueError(
                    f"{str(path)!r}: not a stable-baselines3 model (the zip holds no "
                    f"{' and no '.join(missing)})"
                )
            text = archive.read("data")
            weights = archive.read("policy.pth")
    except (zipfile.BadZipFile, OSError) as error:
        raise ValueError(f"{str(path)!r}: cannot read it as a model zip ({error})") from None
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ValueError(f"{str(path)!r}: its 'data' entry is not JSON ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{str(path)!r}: its 'data' entry is not a JSON object")
    return data, weights


def _readable(entry: Any) -> Any:
    """A data entry's readable part: a pickled entry's fields beside its pickle (never the
    pickle itself), a JSON value as it is."""
    if isinstance(entry, dict):
        return {k: v for k, v in entry.items() if not k.startswith(":")}
    return entry


def policy_class_of(data: dict[str, Any]) -> str | None:
    """The policy class a zip's readable fields name, if it is one of `SB3_POLICY_CLASSES`."""
    entry = data.get("policy_class")
    if not isinstance(entry, dict):
        return None
    module, init = entry.get("__module__"), entry.get("__init__")
    if not (isinstance(module, str) and isinstance(init, str)):
        return None
    match = re.fullmatch(r"<function (\w+)\.__init__ at 0x[0-9a-fA-F]+>", init)
    return SB3_POLICY_CLASSES.get((module, match.group(1))) if match else None


def policy_kwargs_of(data: dict[str, Any]) -> dict[str, Any] | None:
    """The policy kwargs a zip's readable fields give in full (see `SB3Architecture`), or
    None if one of them is something only its pickle tells."""
    entry = data.get("policy_kwargs")
    entry = {} if entry is None else entry
    if not isinstance(entry, dict):
        return None
    if ":serialized:" in entry and not _readable(entry):  # SB3 lists a pickled dict's items
        return None
    kwargs = {}
    for key, value in _readable(entry).items():
        parsed = _plain_kwarg(key, value)
        if parsed is _UNKNOWN:
            return None
        kwargs[key] = parsed
    return kwargs


def _plain_kwarg(key: str, value: Any) -> Any:
    if key == "net_arch":
        return _net_arch(value)
    if key == "activation_fn":
        pattern = r"<class 'torch\.nn\.modules\.activation\.(\w+)'>"
        match = re.fullmatch(pattern, value) if isinstance(value, str) else None
        return match.group(1) if match and match.group(1) in ACTIVATIONS else _UNKNOWN
    if key in FLAG_KWARGS:
        return value if isinstance(value, bool) else _UNKNOWN
    return _UNKNOWN


def _net_arch(value: Any) -> Any:
    def widths(v: Any) -> bool:
        return isinstance(v, list) and all(
            isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in v
        )

    if widths(value):
        return list(value)
    if isinstance(value, dict) and set(value) <= {"pi", "vf"} and all(map(widths, value.values())):
        return {k: list(v) for k, v in value.items()}
    return _UNKNOWN


def run_config_of(model_path: str | Path):
    """The `agents.config.TrainConfig` of the run folder a model zip sits in (its
    config.yaml), or None if there is none."""
    from agents.config import parse_train_config

    config = Path(model_path).parent / "config.yaml"
    if not config.is_file():
        return None
    try:
        # the safe loader (plain YAML types only), in C where libyaml is there
        data = yaml.load(config.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as error:
        raise ValueError(f"{str(config)!r}: cannot read it as YAML ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{str(config)!r}: not a training config (a mapping)")
    return parse_train_config(data, str(config))


def sb3_architecture(
    model_path: str | Path, data: dict[str, Any], config: Any = None
) -> SB3Architecture | None:
    """The architecture of model zip ``model_path`` (its ``data``) from plain information (see
    the module docstring), or None if only a pickle tells it. ``config``: the `TrainConfig` of
    the run it sits in (`run_config_of`), if any; the zip's readable fields, where they give
    net_arch and activation_fn, must agree with it."""
    model_path = Path(model_path)
    plain_class = policy_class_of(data)
    plain_kwargs = policy_kwargs_of(data)
    if config is None:
        if plain_class is None or plain_kwargs is None:
            return None
        return SB3Architecture(plain_class, plain_kwargs, f"the readable fields of {model_path}")
    trained = config.ppo.sb3_kwargs()["policy_kwargs"]
    kwargs = {
        "net_arch": list(trained["net_arch"]),
        "activation_fn": trained["activation_fn"].__name__,
    }
    for key in kwargs:
        if plain_kwargs is not None and key in plain_kwargs and plain_kwargs[key] != kwargs[key]:
            raise ValueError(
                f"{str(model_path)!r}: its {key} is {plain_kwargs[key]!r}, but its run's "
                f"config.yaml says {kwargs[key]!r}: the zip was not trained by that run"
            )
    # massprops train trains PPO's MlpPolicy, an ActorCriticPolicy.
    source = str(model_path.parent / "config.yaml")
    return SB3Architecture(plain_class or "ActorCriticPolicy", kwargs, source)


def statistics_files(model_path: str | Path) -> tuple[Path, Path]:
    """(plain .npz, SB3's .pkl) VecNormalize statistics that go with a model zip: the best
    model's ``best_vecnormalize``, any other's ``vecnormalize``."""
    model_path = Path(model_path)
    stem = "best_vecnormalize" if model_path.name == "best_model.zip" else "vecnormalize"
    return model_path.parent / f"{stem}.npz", model_path.parent / f"{stem}.pkl"


def save_observation_statistics(vecnormalize: Any, path: str | Path) -> Path:
    """Write a VecNormalize's observation statistics to ``path`` (.npz) as plain arrays:
    obs_mean, obs_var, obs_count, clip_obs, epsilon (`load_observation_statistics`)."""
    path = Path(path)
    rms = vecnormalize.obs_rms
    np.savez(
        path,
        obs_mean=np.asarray(rms.mean, dtype=np.float64),
        obs_var=np.asarray(rms.var, dtype=np.float64),
        obs_count=np.float64(rms.count),
        clip_obs=np.float64(vecnormalize.clip_obs),
        epsilon=np.float64(vecnormalize.epsilon),
    )
    return path


def load_observation_statistics(path: str | Path) -> ObservationStatistics:
    """The statistics `save_observation_statistics` wrote (no pickle is read)."""
    path = Path(path)
    keys = ("obs_mean", "obs_var", "clip_obs", "epsilon")
    try:
        with np.load(path, allow_pickle=False) as arrays:
            missing = [k for k in keys if k not in arrays.files]
            if missing:
                raise ValueError(f"{str(path)!r}: no {', '.join(missing)} in it")
            values = {k: np.asarray(arrays[k]) for k in keys}
    except (OSError, zipfile.BadZipFile) as error:
        raise ValueError(f"{str(path)!r}: cannot read it as .npz ({error})") from None
    mean, var = values["obs_mean"], values["obs_var"]
    if mean.ndim != 1 or mean.shape != var.shape or not np.all(var >= 0):
        raise ValueError(f"{str(path)!r}: obs_mean and obs_var must be equal-length vectors")
    return ObservationStatistics(mean, var, float(values["clip_obs"]), float(values["epsilon"]))


def observation_statistics(
    model_path: str | Path, trust_pickle: bool = False, normalized: bool = False
) -> ObservationStatistics | None:
    """The VecNormalize statistics that go with a model zip (`statistics_files`): the plain
    .npz if there is one, else SB3's pickle (only if ``trust_pickle``), else None;
    ``normalized`` (its run normalized observations): none there is a ValueError."""
    plain, pickled = statistics_files(model_path)
    if plain.is_file():
        return load_observation_statistics(plain)
    if pickled.is_file():
        if not trust_pickle:
            refuse_pickle(
                pickled,
                "VecNormalize statistics saved only as a pickle (no plain "
                f"{plain.name} beside them; massprops train now writes one)",
            )
        import pickle

        with pickled.open("rb") as handle:
            vecnormalize = pickle.load(handle)
        rms = vecnormalize.obs_rms
        return ObservationStatistics(
            np.asarray(rms.mean),
            np.asarray(rms.var),
            float(getattr(vecnormalize, "clip_obs", 10.0)),
            float(getattr(vecnormalize, "epsilon", 1e-8)),
        )
    if normalized:
        raise ValueError(
            f"{str(model_path)!r}: its run normalized observations, but neither {plain.name} "
            f"nor {pickled.name} is beside it"
        )
    return None


def plan_sb3_load(model_path: str | Path) -> SB3LoadPlan:
    """Everything `load_sb3_policy` reads before it builds the policy, unpickling nothing;
    `UntrustedPickleError` if the model or its statistics need a pickle."""
    model_path = Path(model_path)
    data, weights = read_sb3_zip(model_path)
    config = run_config_of(model_path)
    architecture = sb3_architecture(model_path, data, config)
    if architecture is None:
        refuse_pickle(
            model_path,
            "its policy's class or architecture is written only in its pickled fields (there "
            "is no run config.yaml beside it, and its readable fields do not give them all)",
        )
    normalized = config is not None and config.normalize_observations
    statistics = observation_statistics(model_path, trust_pickle=False, normalized=normalized)
    return SB3LoadPlan(model_path, data, weights, architecture, statistics)


def _action_sizes(space: Any) -> tuple[int, ...]:
    """(n,) of a Discrete space, nvec of a MultiDiscrete one."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return (int(space.n),)
    if isinstance(space, spaces.MultiDiscrete):
        return tuple(int(n) for n in np.asarray(space.nvec).ravel())
    raise ValueError(f"action space {space}: not Discrete or MultiDiscrete")


def _trained_action_sizes(data: dict[str, Any]) -> tuple[int, ...] | None:
    entry = _readable(data.get("action_space"))
    if not isinstance(entry, dict):
        return None
    for key in ("n", "nvec"):
        if isinstance(entry.get(key), str):
            return tuple(int(v) for v in re.findall(r"-?\d+", entry[key])) or None
    return None


def check_trained_spaces(
    model_path: Path, data: dict[str, Any], action_space: Any, observation_space: Any
) -> None:
    """ValueError naming the file if its readable fields give other spaces than the env's."""
    observed = _readable(data.get("observation_space"))
    shape = observed.get("_shape") if isinstance(observed, dict) else None
    if isinstance(shape, list) and tuple(shape) != tuple(observation_space.shape):
        raise ValueError(
            f"{str(model_path)!r} was trained on observations of shape {tuple(shape)}; this "
            f"env's are {tuple(observation_space.shape)} (evaluate it on the env it was "
            "trained on)"
        )
    trained = _trained_action_sizes(data)
    if trained is not None and trained != _action_sizes(action_space):
        raise ValueError(
            f"{str(model_path)!r} was trained on {trained} actions; this env's action space "
            f"is {action_space} (evaluate it on the env it was trained on)"
        )


def _no_learning(progress_remaining: float) -> float:
    """The learning rate of a policy that is only flown (its optimizer never steps)."""
    return 0.0


def build_sb3_policy(plan: SB3LoadPlan, action_space: Any, observation_space: Any):
    """The SB3 policy module of ``plan`` on the CPU, in evaluation mode, its weights loaded
    with ``torch.load(weights_only=True)`` and ``load_state_dict(strict=True)`` (so it acts as
    SB3's own load of the zip does, bit for bit)."""
    import pickle

    import torch
    from torch import nn

    architecture = plan.architecture
    # No orthogonal initialization: every weight is loaded below (and no QR is spent on it).
    kwargs = {**architecture.policy_kwargs, "ortho_init": False}
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = getattr(nn, kwargs["activation_fn"])
    if architecture.policy_class == "MaskableActorCriticPolicy":
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy

        policy = MaskableActorCriticPolicy(observation_space, action_space, _no_learning, **kwargs)
    else:
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = ActorCriticPolicy(
            observation_space, action_space, _no_learning, use_sde=False, **kwargs
        )
    try:
        state = torch.load(io.BytesIO(plan.weights), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        refuse_pickle(plan.path, "its policy.pth holds more than tensors")
    try:
        policy.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError, AttributeError) as error:
        summary = str(error).strip().splitlines()[0]
        raise ValueError(
            f"{str(plan.path)!r}: its weights (policy.pth) do not fit the architecture read "
            f"from {architecture.source} ({architecture.policy_class}, "
            f"{architecture.policy_kwargs}): {summary}"
        ) from None
    policy.set_training_mode(False)
    return policy


def load_sb3_policy(
    path: str | Path,
    env_id: str,
    env_kwargs: dict[str, Any],
    trust_pickle: bool = False,
    *,
    name: str | None = None,
):
    """The SB3 model zip ``path`` as an `agents.rollout.SB3Policy` of env ``env_id`` with
    ``env_kwargs``, named ``name`` (default: the file's stem), with its VecNormalize statistics
    if its run has them.

    Without ``trust_pickle`` nothing is unpickled (see the module docstring): a model only a
    pickle describes is refused with `UntrustedPickleError`. With it, SB3 loads the model as
    SB3 does (``PPO.load``, or ``MaskablePPO.load`` for a maskable policy)."""
    path = Path(path)
    name = name or path.stem
    if trust_pickle:
        return _load_trusting_pickle(path, name)
    plan = plan_sb3_load(path)
    action_space, observation_space = env_spaces(env_id, env_kwargs)
    check_trained_spaces(path, plan.data, action_space, observation_space)
    policy = build_sb3_policy(plan, action_space, observation_space)
    return _flown(policy, name, plan.statistics)


def check_sb3_file(
    path: str | Path, env_id: str, env_kwargs: dict[str, Any], trust_pickle: bool = False
) -> None:
    """The errors `load_sb3_policy` would raise reading ``path`` without trust (a pickle it
    needs, spaces other than the env's), found without building the policy; with
    ``trust_pickle`` none is looked for."""
    if trust_pickle:
        return
    plan = plan_sb3_load(path)
    action_space, observation_space = env_spaces(env_id, env_kwargs)
    check_trained_spaces(plan.path, plan.data, action_space, observation_space)


def _load_trusting_pickle(path: Path, name: str):
    data, _ = read_sb3_zip(path)
    if policy_class_of(data) == "MaskableActorCriticPolicy":
        from sb3_contrib import MaskablePPO as Algorithm
    else:
        from stable_baselines3 import PPO as Algorithm
    model = Algorithm.load(path, device="cpu")
    return _flown(model, name, observation_statistics(path, trust_pickle=True))


def _flown(model: Any, name: str, statistics: ObservationStatistics | None):
    from agents.rollout import SB3Policy

    if statistics is None:
        return SB3Policy(model, name=name)
    return SB3Policy(
        model,
        name=name,
        obs_rms=statistics,
        clip_obs=statistics.clip_obs,
        epsilon=statistics.epsilon,
    )


# ----------------------------------------------------------------------------------------------
# External policies: Python callables and torch modules
# ----------------------------------------------------------------------------------------------


def is_callable_spec(spec: str) -> bool:
    """``spec`` has the form ``module:attribute`` or ``path/to/file.py:attribute`` (and is not
    an existing file's name)."""
    return CALLABLE_SPEC.fullmatch(spec) is not None and not Path(spec).exists()


def callable_name(spec: str) -> str:
    """The name a callable spec is reported by: ``module:attribute``, a file's module by its
    stem."""
    match = CALLABLE_SPEC.fullmatch(spec)
    module, attribute = match.group("module"), match.group("attribute")
    return f"{Path(module).stem if module.endswith('.py') else module}:{attribute}"


def resolve_callable(spec: str) -> Any:
    """The object ``spec`` (``module:attribute``) names, its module imported; ValueError
    naming an unknown module, a file that does not exist or a missing attribute."""
    match = CALLABLE_SPEC.fullmatch(spec)
    if match is None:
        raise ValueError(f"policy {spec!r}: not of the form module:attribute")
    module_name, attribute = match.group("module"), match.group("attribute")
    if module_name.endswith(".py"):
        module = _import_file(spec, Path(module_name))
    else:
        module = _import_module(spec, module_name)
    found = module
    for part in attribute.split("."):
        try:
            found = getattr(found, part)
        except AttributeError:
            raise ValueError(
                f"policy {spec!r}: module {module_name!r} has no attribute {attribute!r}"
            ) from None
    return found


def _import_module(spec: str, name: str):
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        if error.name is not None and (name == error.name or name.startswith(error.name + ".")):
            raise ValueError(
                f"policy {spec!r}: no module named {error.name!r} on sys.path (name a module "
                "there, or a file as path/to/file.py:function)"
            ) from None
        raise ValueError(f"policy {spec!r}: importing {name!r} failed: {error}") from error
    except Exception as error:  # the module's own code failed: name it, not a traceback
        raise ValueError(
            f"policy {spec!r}: importing {name!r} raised {type(error).__name__}: {error}"
        ) from error


def _import_file(spec: str, path: Path):
    if not path.is_file():
        raise ValueError(f"policy {spec!r}: no file {str(path)!r}")
    resolved = path.resolve()
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:12]
    stem = re.sub(r"\W", "_", path.stem)
    name = f"massprops_policy_{stem}_{digest}"
    if name in sys.modules:  # imported once per process, as a module on sys.path would be
        return sys.modules[name]
    module_spec = importlib.util.spec_from_file_location(name, resolved)
    if module_spec is None or module_spec.loader is None:
        raise ValueError(f"policy {spec!r}: cannot import {str(path)!r} as a Python module")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    try:
        module_spec.loader.exec_module(module)
    except Exception as error:  # the file's own code failed: name it, not a traceback
        del sys.modules[name]
        raise ValueError(
            f"policy {spec!r}: running {str(path)!r} raised {type(error).__name__}: {error}"
        ) from error
    return module


def checked_actions(output: Any, action_space: Any, count: int, source: str) -> np.ndarray:
    """``output`` as int64 actions for a batch of ``count`` observations in ``action_space``
    (its single env's: Discrete, shape (count,); MultiDiscrete(nvec), (count, len(nvec)));
    ValueError naming ``source``, what it returned and what was expected otherwise."""
    from gymnasium import spaces

    if hasattr(output, "detach"):  # a torch tensor
        output = output.detach().cpu().numpy()
    discrete = isinstance(action_space, spaces.Discrete)
    sizes = np.asarray(_action_sizes(action_space), dtype=np.int64)
    expected = (count,) if discrete else (count, len(sizes))
    wanted = f"integer actions of shape {expected} in {action_space}"
    try:
        actions = np.asarray(output)
    except (ValueError, TypeError) as error:
        raise ValueError(
            f"{source} returned {output!r:.80}, no array ({error}); {wanted}"
        ) from None
    if actions.shape != expected:
        raise ValueError(
            f"{source} returned an array of shape {actions.shape} ({actions.dtype}) for a batch "
            f"of {count} observations; expected {wanted}"
        )
    if actions.dtype.kind == "f":
        integral = np.isfinite(actions) & (actions == np.round(actions))
        if not integral.all():
            value = actions[~integral].flat[0]
            raise ValueError(
                f"{source} returned non-integral actions ({actions.dtype}, "
                f"e.g. {float(value):g}); expected {wanted}"
            )
    elif actions.dtype.kind not in "iu":
        raise ValueError(f"{source} returned {actions.dtype} values; expected {wanted}")
    actions = actions.astype(np.int64)
    outside = (actions < 0) | (actions >= sizes)
    if outside.any():
        where = tuple(int(i) for i in np.argwhere(outside)[0])
        raise ValueError(
            f"{source} returned action {int(actions[where])} at index {where}, outside "
            f"{action_space}; expected {wanted}"
        )
    return actions


class CallablePolicy:
    """A Python callable as a policy: ``function(obs)`` on the batch of observations, float32
    (N, obs_dim), returns the batch of actions (`checked_actions`, every step)."""

    def __init__(self, function: Any, name: str, source: str):
        self.function = function
        self.name = name
        self.source = source

    def reset(self, env) -> None:
        pass

    def act(self, obs, env):
        output = self.function(np.asarray(obs, dtype=np.float32))
        return checked_actions(output, env.single_action_space, len(obs), self.source)


class CheckedPolicy:
    """An object with the `agents.rollout.Policy` methods, flown as it is, its actions checked
    (`checked_actions`) and reported under ``name``."""

    def __init__(self, policy: Any, name: str, source: str):
        self.policy = policy
        self.name = name
        self.source = source

    def reset(self, env) -> None:
        self.policy.reset(env)

    def act(self, obs, env):
        output = self.policy.act(obs, env)
        return checked_actions(output, env.single_action_space, len(obs), self.source)


class TorchModulePolicy:
    """A torch module (a TorchScript file's or a Python ``torch.nn.Module``) as a policy: called
    on the float32 observations (N, obs_dim), it returns logits (N, n_actions; MultiDiscrete:
    every component's, concatenated), flown as their argmax, or the actions (N,) / (N, k)."""

    def __init__(self, module: Any, name: str, source: str, action_space: Any):
        self.module = module
        self.name = name
        self.source = source
        self.action_space = action_space

    def reset(self, env) -> None:
        pass

    def act(self, obs, env):
        return self.actions(np.asarray(obs, dtype=np.float32))

    def actions(self, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            output = self.module(torch.from_numpy(np.ascontiguousarray(obs)))
        if not isinstance(output, torch.Tensor):
            raise ValueError(
                f"{self.source} returned a {type(output).__name__}; expected one tensor: logits "
                f"(N, n_actions) or actions for {self.action_space}"
            )
        sizes = _action_sizes(self.action_space)
        logits = output.ndim == 2 and output.shape[1] == sum(sizes) and output.is_floating_point()
        if logits:
            if not bool(torch.isfinite(output).all()):
                raise ValueError(f"{self.source} returned non-finite logits")
            parts = torch.split(output, list(sizes), dim=1)
            chosen = torch.stack([part.argmax(dim=1) for part in parts], dim=1)
            output = chosen[:, 0] if len(sizes) == 1 else chosen
        return checked_actions(output, self.action_space, len(obs), self.source)

    def probe(self, obs_dim: int, count: int = 2) -> None:
        """Fly a zero batch (``count``, ``obs_dim``): ValueError naming the source and the
        sizes if the module does not take the env's observations or returns no actions."""
        try:
            self.actions(np.zeros((count, obs_dim), dtype=np.float32))
        except ValueError:
            raise
        except Exception as error:  # torch's own (a shape mismatch): name the sizes
            summary = str(error).strip().splitlines()[0] if str(error).strip() else ""
            raise ValueError(
                f"{self.source} does not take this env's observations, (N, {obs_dim}) float32: "
                f"on a zero batch of shape ({count}, {obs_dim}) it raised "
                f"{type(error).__name__}: {summary}{_input_hint(self.module, obs_dim)}"
            ) from None


def _input_hint(module: Any, obs_dim: int) -> str:
    """A note of the inputs the module's first matrix weight takes, if it has one."""
    try:
        for _, parameter in module.named_parameters():
            if parameter.ndim == 2:
                inputs = int(parameter.shape[1])
                if inputs != obs_dim:
                    return f" (its first weight takes {inputs} inputs, the env observes {obs_dim})"
                return ""
    except Exception:  # a module without named_parameters: no hint
        return ""
    return ""


def load_torchscript_policy(
    path: str | Path, env_id: str, env_kwargs: dict[str, Any], *, name: str | None = None
) -> TorchModulePolicy:
    """A TorchScript file (``torch.jit.save``) as a policy of env ``env_id`` (see the module
    docstring for what loading it trusts), probed on a zero batch of the env's observations
    (`TorchModulePolicy.probe`)."""
    import torch

    path = Path(path)
    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as error:  # torch's reader: not a TorchScript archive
        summary = str(error).strip().splitlines()[0] if str(error).strip() else ""
        raise ValueError(
            f"{str(path)!r}: not a TorchScript file (save one with "
            f"torch.jit.save(torch.jit.script(module), path)): {summary}"
        ) from None
    module.eval()
    action_space, observation_space = env_spaces(env_id, env_kwargs)
    policy = TorchModulePolicy(
        module, name or path.stem, f"TorchScript file {str(path)!r}", action_space
    )
    policy.probe(int(observation_space.shape[0]))
    return policy


def load_callable_policy(
    spec: str, env_id: str, env_kwargs: dict[str, Any], *, name: str | None = None
):
    """The policy ``spec`` (``module:attribute``) names: a torch module as a
    `TorchModulePolicy` (probed), an object with ``reset`` and ``act`` as a `CheckedPolicy`,
    any other callable as a `CallablePolicy`."""
    found = resolve_callable(spec)
    name = name or callable_name(spec)
    source = f"policy {spec!r}"
    if isinstance(found, type):
        raise ValueError(
            f"{source} is a class; name a function, or an object (an instance) of the class"
        )
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(found, torch.nn.Module):
        action_space, observation_space = env_spaces(env_id, env_kwargs)
        policy = TorchModulePolicy(found.eval(), name, source, action_space)
        policy.probe(int(observation_space.shape[0]))
        return policy
    if callable(getattr(found, "act", None)) and callable(getattr(found, "reset", None)):
        return CheckedPolicy(found, name, source)
    if callable(found):
        return CallablePolicy(found, name, source)
    raise ValueError(
        f"{source} is a {type(found).__name__}, not callable: name a function of a batch of "
        "observations, or an object with reset(env) and act(obs, env)"
    )
