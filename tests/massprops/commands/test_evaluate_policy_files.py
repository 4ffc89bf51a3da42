"""``massprops evaluate`` on policy files and external policies: what only a pickle could load
is refused (exit code 2, the reason on stderr, no traceback) unless ``--trust-pickle``; a
TorchScript file of a third party's trainer is evaluated as any policy is."""

import json
import pickle
import shutil
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from massprops.commands.evaluate import main
from massprops_env.config import INERTIA_ENV_ID
from tests.helpers import HELD_OUT, evaluation_env
from tests.policy_traps import RUN, crafted_zip, run_with_pickled_statistics

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _refused(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_a_crafted_model_zip_is_refused_and_nothing_is_unpickled(tmp_path, capsys):
    marker = tmp_path / "marker"
    trap = crafted_zip(tmp_path / "trap.zip", marker)
    err = _refused(["single", str(trap), "--seeds", "0:2", "--quiet"], capsys)
    assert str(trap) in err and "unpickle" in err and "--trust-pickle" in err
    assert not marker.exists()


def test_pickled_statistics_are_refused_and_nothing_is_unpickled(tmp_path, capsys):
    marker = tmp_path / "marker"
    folder = run_with_pickled_statistics(tmp_path / "run", marker)
    err = _refused([str(folder), "--seeds", "0:2", "--quiet"], capsys)
    assert "best_vecnormalize.pkl" in err and "VecNormalize statistics" in err
    assert "--trust-pickle" in err
    assert not marker.exists()


def test_trust_pickle_loads_pickled_statistics(tmp_path, capsys):
    folder = tmp_path / "normalized"
    folder.mkdir()
    for name in ("config.yaml", "best_model.zip"):
        shutil.copyfile(RUN / name, folder / name)
    rms = SimpleNamespace(mean=np.zeros(21), var=np.full(21, 4.0))
    statistics = SimpleNamespace(obs_rms=rms, clip_obs=10.0, epsilon=1e-8)
    (folder / "best_vecnormalize.pkl").write_bytes(pickle.dumps(statistics))
    argv = [str(folder), "--seeds", f"{HELD_OUT}:2", "--quiet", "--json"]
    _refused([*argv, str(tmp_path / "refused.json")], capsys)
    assert main([*argv, str(tmp_path / "trusted.json"), "--trust-pickle"]) == 0
    summary = json.loads((tmp_path / "trusted.json").read_text())
    assert set(summary["policies"]) == {"normalized", "triple"}


def test_an_unknown_module_is_named(capsys):
    err = _refused(["no_such_module_xyz:policy", "--seeds", "0:2"], capsys)
    assert "no module named 'no_such_module_xyz'" in err


def test_a_cleanrl_agent_exported_to_torchscript_is_evaluated(tmp_path, capsys):
    from agents.rollout import rollout
    from tests.cleanrl_ppo import train

    torch.manual_seed(0)
    agent = train(INERTIA_ENV_ID, total_timesteps=256, num_envs=2, num_steps=128, seed=3)
    size = agent.actor[0].in_features
    path = tmp_path / "cleanrl.pt"
    torch.jit.save(torch.jit.trace(agent.actor, torch.zeros(1, size)), str(path))
    out = tmp_path / "summary.json"
    assert main([str(path), "--seeds", f"{HELD_OUT}:3", "--quiet", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["env_id"] == INERTIA_ENV_ID and set(summary["policies"]) == {"cleanrl", "triple"}

    class Greedy:  # the trained agent itself, in Python
        name = "greedy"

        def reset(self, env):
            pass

        def act(self, obs, env):
            with torch.no_grad():
                return agent.greedy(torch.from_numpy(obs)).numpy()

    direct = rollout(Greedy(), evaluation_env(n=3), seed=HELD_OUT)
    assert summary["policies"]["cleanrl"]["eps_I_median"] == float(np.median(direct.eps_I))
    assert summary["policies"]["cleanrl"]["jet_seconds_mean"] == float(np.mean(direct.jet_seconds))
