"""Policy files load without unpickling anything; what only a pickle could load is refused
unless trusted; external policies (Python callables, TorchScript files) fly through the Policy
protocol with their actions checked."""

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from agents.evaluate import (
    check_policy_loads,
    check_policy_spec,
    evaluate_policies,
    make_policy,
    model_in_run,
    policy_name,
    run_env_config,
)
from agents.policy_files import (
    TorchModulePolicy,
    UntrustedPickleError,
    env_spaces,
    load_observation_statistics,
    load_sb3_policy,
    save_observation_statistics,
)
from agents.rollout import rollout
from massprops_env.config import ENV_DEFAULTS, INERTIA_ENV_ID
from massprops_env.policies import ELAPSED_INDEX
from tests.helpers import HELD_OUT, evaluation_env
from tests.policy_traps import RUN, WriteMarker, crafted_zip, run_with_pickled_statistics

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
INERTIA = ENV_DEFAULTS[INERTIA_ENV_ID].as_kwargs()
COMMITTED_SB3_RUNS = sorted(
    p.parent for p in RESULTS.rglob("config.yaml") if model_in_run(p.parent) is not None
)


def _run_env(folder: Path) -> tuple[str, dict]:
    env_id, env_kwargs = run_env_config(str(folder))
    return env_id, env_kwargs


def _observations(env_id: str, env_kwargs: dict, count: int = 64) -> np.ndarray:
    """A batch of observations spread over the env's observation box, and a zero one."""
    _, space = env_spaces(env_id, env_kwargs)
    space.seed(0)
    batch = np.stack([space.sample() for _ in range(count)] + [np.zeros(space.shape)])
    return batch.astype(np.float32)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ---------------------------------------------------------------- committed runs, plain loads


def test_every_committed_run_is_found():
    assert RUN in COMMITTED_SB3_RUNS and len(COMMITTED_SB3_RUNS) >= 20


def test_every_committed_sb3_model_loads_without_trust():
    for folder in COMMITTED_SB3_RUNS:
        env_id, env_kwargs = _run_env(folder)
        for model_path in sorted(folder.glob("*_model.zip")):
            policy = load_sb3_policy(model_path, env_id, env_kwargs)
            assert policy.name == model_path.stem and policy.obs_rms is None
        # the run folder itself, through make_policy, as evaluate flies it
        policy = make_policy(str(folder), env_id, env_kwargs)
        assert policy.name == folder.name and policy.obs_rms is None


@pytest.mark.parametrize("run", ["population_large_batch", "full", "flight_information"])
def test_a_plain_load_acts_as_sb3s_own_load_bit_for_bit(run):
    """One committed run of each env kind: the same actions and the same logits."""
    from stable_baselines3 import PPO

    folder = RESULTS / run
    env_id, env_kwargs = _run_env(folder)
    obs = _observations(env_id, env_kwargs)
    safe = make_policy(str(folder), env_id, env_kwargs)
    model = PPO.load(model_in_run(folder), device="cpu")
    expected = model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(safe.act(obs, None), expected)
    assert len(set(expected.tolist())) > 1
    tensor = torch.from_numpy(obs)
    with torch.no_grad():
        ours = safe.model.get_distribution(tensor).distribution.logits
        theirs = model.policy.get_distribution(tensor).distribution.logits
    assert torch.equal(ours, theirs)


def test_the_committed_rllib_run_needs_trust():
    folder = RESULTS / "rllib"
    env_id, env_kwargs = _run_env(folder)
    for check in (make_policy, check_policy_loads):
        with pytest.raises(UntrustedPickleError, match="RLlib checkpoint") as error:
            check(str(folder), env_id, env_kwargs)
        assert "--trust-pickle" in str(error.value) and "trust_pickle=True" in str(error.value)


def test_a_model_moved_out_of_its_run_loads_from_its_readable_fields(tmp_path):
    from stable_baselines3 import PPO

    moved = tmp_path / "moved.zip"
    shutil.copyfile(RUN / "best_model.zip", moved)
    env_id, env_kwargs = _run_env(RUN)
    assert run_env_config(str(moved)) is None
    policy = make_policy(str(moved), env_id, env_kwargs)
    obs = _observations(env_id, env_kwargs)
    expected = PPO.load(moved, device="cpu").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(policy.act(obs, None), expected)
    # ... but not on an env whose observations it was not trained on
    with pytest.raises(ValueError, match=r"trained on observations of shape \(21,\)"):
        make_policy(str(moved), INERTIA_ENV_ID, INERTIA)


def test_the_traps_are_real(tmp_path):
    """Trusted, the crafted files do run their code: what the refusals below prevent."""
    env_id, env_kwargs = _run_env(RUN)
    marker = tmp_path / "marker"
    with pytest.raises(Exception):  # noqa: B017 - the policy class became an int
        load_sb3_policy(crafted_zip(tmp_path / "a.zip", marker), env_id, env_kwargs, True)
    assert marker.read_text() == "unpickled"
    marker.unlink()
    folder = run_with_pickled_statistics(tmp_path / "run", marker)
    with pytest.raises(AttributeError):  # the "statistics" became an int
        make_policy(str(folder), env_id, env_kwargs, trust_pickle=True)
    assert marker.read_text() == "unpickled"


def test_a_crafted_model_zip_is_refused_and_nothing_is_unpickled(tmp_path):
    marker = tmp_path / "marker"
    trap = crafted_zip(tmp_path / "trap.zip", marker)
    env_id, env_kwargs = _run_env(RUN)
    for check in (make_policy, check_policy_loads):
        with pytest.raises(UntrustedPickleError) as error:
            check(str(trap), env_id, env_kwargs)
        message = str(error.value)
        assert str(trap) in message and "unpickle" in message
        assert "--trust-pickle" in message and "trust_pickle=True" in message
    with pytest.raises(UntrustedPickleError, match=r"trap\.zip"):  # before any policy flies
        evaluate_policies(["single", str(trap)], env_id, env_kwargs, (HELD_OUT, 2))
    assert not marker.exists()


def test_a_crafted_zip_in_a_run_folder_flies_from_the_run_config_its_pickles_unopened(tmp_path):
    marker = tmp_path / "marker"
    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copyfile(RUN / "config.yaml", folder / "config.yaml")
    crafted_zip(folder / "best_model.zip", marker)
    env_id, env_kwargs = _run_env(RUN)
    obs = _observations(env_id, env_kwargs)
    crafted = make_policy(str(folder), env_id, env_kwargs)
    committed = make_policy(str(RUN), env_id, env_kwargs)
    np.testing.assert_array_equal(crafted.act(obs, None), committed.act(obs, None))
    assert not marker.exists()


def test_readable_fields_that_contradict_the_run_config_are_refused(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copyfile(RUN / "config.yaml", folder / "config.yaml")
    with zipfile.ZipFile(RUN / "best_model.zip") as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data["policy_kwargs"]["activation_fn"] = "<class 'torch.nn.modules.activation.ReLU'>"
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(folder / "best_model.zip", "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    env_id, env_kwargs = _run_env(RUN)
    with pytest.raises(ValueError, match="its activation_fn is 'ReLU', but its run's config"):
        make_policy(str(folder), env_id, env_kwargs)


def test_pickled_vecnormalize_statistics_are_refused_and_not_unpickled(tmp_path):
    marker = tmp_path / "marker"
    folder = run_with_pickled_statistics(tmp_path / "run", marker)
    env_id, env_kwargs = _run_env(RUN)
    with pytest.raises(UntrustedPickleError, match="VecNormalize statistics") as error:
        make_policy(str(folder), env_id, env_kwargs)
    assert "best_vecnormalize.pkl" in str(error.value) and "--trust-pickle" in str(error.value)
    assert not marker.exists()


def test_plain_vecnormalize_statistics_are_read_and_flown(tmp_path):
    from types import SimpleNamespace

    from stable_baselines3 import PPO

    from agents.rollout import SB3Policy

    env_id, env_kwargs = _run_env(RUN)
    folder = tmp_path / "normalized"
    folder.mkdir()
    config = yaml.safe_load((RUN / "config.yaml").read_text())
    config["normalize_observations"] = True
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    shutil.copyfile(RUN / "best_model.zip", folder / "best_model.zip")
    with pytest.raises(ValueError, match="normalized observations, but neither"):
        make_policy(str(folder), env_id, env_kwargs)
    rng = np.random.default_rng(0)
    rms = SimpleNamespace(mean=rng.normal(size=21), var=rng.uniform(0.1, 2.0, 21), count=7.0)
    vecnormalize = SimpleNamespace(obs_rms=rms, clip_obs=3.0, epsilon=1e-6)
    save_observation_statistics(vecnormalize, folder / "best_vecnormalize.npz")
    statistics = load_observation_statistics(folder / "best_vecnormalize.npz")
    np.testing.assert_array_equal(statistics.mean, rms.mean)
    assert (statistics.clip_obs, statistics.epsilon) == (3.0, 1e-6)
    policy = make_policy(str(folder), env_id, env_kwargs)
    sb3 = SB3Policy(
        PPO.load(RUN / "best_model.zip", device="cpu"), obs_rms=rms, clip_obs=3.0, epsilon=1e-6
    )
    obs = _observations(env_id, env_kwargs)
    np.testing.assert_array_equal(policy.act(obs, None), sb3.act(obs, None))
    assert not np.array_equal(policy.act(obs, None), policy.model.predict(obs, True)[0])


# ---------------------------------------------------------------- Python callables


def by_clock(obs: np.ndarray) -> np.ndarray:
    """A plain numpy policy: command (elapsed decision steps) mod 13."""
    return np.rint(obs[:, ELAPSED_INDEX] * 60).astype(np.int64) % 13


class ClockObject:
    """The same as an object with the Policy methods (``module:attribute``)."""

    def reset(self, env):
        self.resets = getattr(self, "resets", 0) + 1

    def act(self, obs, env):
        return by_clock(obs)


CLOCK = ClockObject()
THIS = "tests.agents.test_policy_files"
SPEC = f"{THIS}:by_clock"


def test_a_numpy_function_is_scored_through_module_function():
    class Direct:
        name = "direct"

        def reset(self, env):
            pass

        def act(self, obs, env):
            return by_clock(obs)

    check_policy_spec(SPEC)
    assert policy_name(SPEC) == SPEC
    specs = [SPEC, "tests.agents.test_policy_files:CLOCK"]
    results = evaluate_policies(specs, INERTIA_ENV_ID, INERTIA, (HELD_OUT, 3))
    direct = rollout(Direct(), evaluation_env(n=3), seed=HELD_OUT)
    for spec in specs:
        np.testing.assert_array_equal(results[spec].results.eps_I, direct.eps_I)
    assert results[SPEC].results.jet_seconds.min() > 0  # it did fire
    assert not np.array_equal(results[SPEC].results.eps_I, results["triple"].results.eps_I)
    assert CLOCK.resets == 1


def test_a_function_in_a_file_is_imported_by_its_path(tmp_path):
    source = tmp_path / "my_policy.py"
    source.write_text("import numpy as np\n\ndef zeros(obs):\n    return np.zeros(len(obs))\n")
    spec = f"{source}:zeros"
    check_policy_spec(spec)
    assert policy_name(spec) == "my_policy:zeros"
    env = evaluation_env(n=2)
    obs, _ = env.reset(seed=HELD_OUT)
    actions = make_policy(spec, INERTIA_ENV_ID, INERTIA).act(obs, env)  # integral floats pass
    assert actions.dtype == np.int64 and actions.tolist() == [0, 0]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("no_such_module_xyz:policy", "no module named 'no_such_module_xyz' on sys.path"),
        (f"{THIS}:absent", f"module '{THIS}' has no attribute 'absent'"),
        ("/no/such/dir/policy.py:act", "no file '/no/such/dir/policy.py'"),
    ],
)
def test_an_unknown_module_file_or_attribute_is_named(spec, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        check_policy_spec(spec)


def test_an_onnx_file_is_refused_with_the_formats_that_are_read(tmp_path):
    model = tmp_path / "agent.onnx"
    model.write_bytes(b"\x08\x07")
    with pytest.raises(ValueError, match=r"ONNX files are not read.*TorchScript.*module:function"):
        check_policy_spec(str(model))


def test_a_class_is_refused_for_an_instance():
    with pytest.raises(ValueError, match="is a class; name a function, or an object"):
        make_policy("tests.agents.test_policy_files:ClockObject", INERTIA_ENV_ID, INERTIA)


@pytest.mark.parametrize(
    ("returns", "message"),
    [
        (
            lambda obs: np.zeros((len(obs), 1), dtype=np.int64),
            r"shape \(4, 1\) \(int64\) for a batch of 4 observations; expected integer "
            r"actions of shape \(4,\)",
        ),
        (lambda obs: obs[:, 0], r"non-integral actions \(float32"),
        (lambda obs: np.full(len(obs), 13), r"action 13 at index \(0,\), outside Discrete\(13\)"),
        (lambda obs: np.full(len(obs), -1), r"action -1 at index \(0,\)"),
        (lambda obs: np.zeros(len(obs), dtype=bool), r"returned bool values"),
    ],
)
def test_a_callable_returning_wrong_actions_is_named(returns, message, monkeypatch):
    import tests.agents.test_policy_files as this

    monkeypatch.setattr(this, "wrong", returns, raising=False)
    env = evaluation_env(n=4)
    obs, _ = env.reset(seed=HELD_OUT)
    policy = make_policy("tests.agents.test_policy_files:wrong", INERTIA_ENV_ID, INERTIA)
    with pytest.raises(ValueError, match=message) as error:
        policy.act(obs, env)
    assert "policy 'tests.agents.test_policy_files:wrong' returned" in str(error.value)


# ---------------------------------------------------------------- torch modules


def _obs_size(env_id: str = INERTIA_ENV_ID, env_kwargs: dict = INERTIA) -> int:
    return int(env_spaces(env_id, env_kwargs)[1].shape[0])


def test_a_torchscript_file_with_the_wrong_input_size_is_named_when_made(tmp_path):
    size = _obs_size()
    path = tmp_path / "wide.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(size + 3, 13)), str(path))
    with pytest.raises(ValueError) as error:
        make_policy(str(path), INERTIA_ENV_ID, INERTIA)
    message = str(error.value)
    assert f"TorchScript file {str(path)!r} does not take this env's observations" in message
    assert f"(N, {size}) float32" in message
    assert f"its first weight takes {size + 3} inputs, the env observes {size}" in message
    with pytest.raises(ValueError, match="does not take"):  # before any policy flies
        check_policy_loads(str(path), INERTIA_ENV_ID, INERTIA)


def test_a_torch_save_pickle_is_no_torchscript_and_is_not_unpickled(tmp_path):
    marker = tmp_path / "marker"
    path = tmp_path / "pickled.pt"
    torch.save(WriteMarker(marker), path)
    with pytest.raises(ValueError, match="not a TorchScript file"):
        make_policy(str(path), INERTIA_ENV_ID, INERTIA)
    assert not marker.exists()


class _Actions(torch.nn.Module):
    """Returns actions, not logits: the argmax of a fixed linear map."""

    def __init__(self, size: int):
        super().__init__()
        self.linear = torch.nn.Linear(size, 13)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x).argmax(dim=1)


def test_a_module_returning_logits_or_actions_flies_their_argmax(tmp_path):
    size = _obs_size()
    torch.manual_seed(0)
    actions = _Actions(size)
    torch.jit.save(torch.jit.script(actions), str(tmp_path / "actions.pt"))
    torch.jit.save(torch.jit.script(actions.linear), str(tmp_path / "logits.ts"))
    obs = _observations(INERTIA_ENV_ID, INERTIA)
    expected = actions(torch.from_numpy(obs)).numpy()
    for name in ("actions.pt", "logits.ts"):
        policy = make_policy(str(tmp_path / name), INERTIA_ENV_ID, INERTIA)
        assert policy.name == Path(name).stem
        np.testing.assert_array_equal(policy.act(obs, None), expected)
    assert len(set(expected.tolist())) > 1  # the check tells logits from actions


def test_multidiscrete_logits_are_split_per_component():
    from gymnasium import spaces

    logits = torch.nn.Linear(5, 18)
    policy = TorchModulePolicy(logits, "m", "module m", spaces.MultiDiscrete([3] * 6))
    obs = np.random.default_rng(0).normal(size=(7, 5)).astype(np.float32)
    with torch.no_grad():
        expected = logits(torch.from_numpy(obs)).reshape(7, 6, 3).argmax(dim=2).numpy()
    np.testing.assert_array_equal(policy.actions(obs), expected)
    with pytest.raises(ValueError, match=r"shape \(2, 4\)"):
        TorchModulePolicy(
            torch.nn.Linear(5, 4), "m", "module m", spaces.MultiDiscrete([3] * 6)
        ).probe(5)


def test_a_maskable_ppo_model_loads_from_plain_information(tmp_path):
    from sb3_contrib import MaskablePPO

    from massprops_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(INERTIA_ENV_ID, 2, seed=0)
    kwargs = {"net_arch": [32, 16], "activation_fn": torch.nn.ReLU}
    model = MaskablePPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=kwargs)
    model.save(tmp_path / "maskable.zip")
    policy = make_policy(str(tmp_path / "maskable.zip"), INERTIA_ENV_ID, INERTIA)
    assert type(policy.model).__name__ == "MaskableActorCriticPolicy"
    obs = _observations(INERTIA_ENV_ID, INERTIA)
    loaded = MaskablePPO.load(tmp_path / "maskable.zip", device="cpu")
    np.testing.assert_array_equal(policy.act(obs, None), loaded.predict(obs, deterministic=True)[0])
