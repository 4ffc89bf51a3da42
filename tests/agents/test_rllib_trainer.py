"""RLlib as the second trainer. The RLlib tests run in the rllib extra's own virtual
environment (ray[rllib] pins gymnasium; .ci/run builds it); in the main one they skip, and
only the missing-extra error is checked."""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

from agents.config import load_train_config
from massprops.commands.train import main as train_main

HAVE_RLLIB = importlib.util.find_spec("tree") is not None and (
    importlib.util.find_spec("ray") is not None
)
needs_rllib = pytest.mark.skipif(not HAVE_RLLIB, reason="the rllib extra is not installed")
TINY = ["--total-timesteps", "2048", "--n-envs", "8", "--quiet"]


def _tiny_config(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(
        "env_id: MassProps/SaferInertia-v0\n"
        "n_envs: 8\ntotal_timesteps: 2048\nseed: 3\n"
        "ppo: {n_steps: 128, batch_size: 256, n_epochs: 2, net_arch: [32, 32]}\n"
        "eval: {freq: 1024, n_episodes: 4, seed: 500000}\n"
    )
    return path


@pytest.mark.skipif(HAVE_RLLIB, reason="checks the error without the rllib extra")
def test_without_the_extra_the_rllib_trainer_says_how_to_install_it(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train_main([*TINY, "--trainer", "rllib", "--out", str(tmp_path / "run")])
    assert "needs the rllib extra" in capsys.readouterr().err


def test_rllib_only_options_are_refused_with_sb3_and_resume_with_rllib(capsys):
    with pytest.raises(SystemExit):
        train_main([*TINY, "--env-runners", "2"])
    assert "RLlib options: add --trainer rllib" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train_main([*TINY, "--trainer", "rllib", "--resume", "README.md"])
    assert "--resume: not supported with --trainer rllib" in capsys.readouterr().err


@needs_rllib
def test_the_yaml_means_the_same_to_rllib():
    from agents.rllib_trainer import algorithm_config

    # RLlib bootstraps truncated episodes itself: the default's terminal horizon is SB3's only
    config = dataclasses.replace(load_train_config(), time_limit_terminal=False)
    rllib = algorithm_config(config)
    ppo = config.ppo
    lr = ppo.learning_rate
    if ppo.learning_rate_schedule == "linear":  # RLlib's [[timestep, value], ...] schedule
        lr = [[0, ppo.learning_rate], [config.total_timesteps, 0.0]]
    assert (rllib.lr, rllib.gamma, rllib.lambda_, rllib.clip_param) == (
        lr,
        ppo.gamma,
        ppo.gae_lambda,
        ppo.clip_range,
    )
    assert (rllib.entropy_coeff, rllib.vf_loss_coeff, rllib.grad_clip) == (
        ppo.ent_coef,
        ppo.vf_coef,
        ppo.max_grad_norm,
    )
    assert rllib.minibatch_size == ppo.batch_size and rllib.num_epochs == ppo.n_epochs
    assert rllib.train_batch_size_per_learner == ppo.n_steps * config.n_envs
    assert rllib.num_envs_per_env_runner == config.n_envs and rllib.seed == config.seed
    assert not rllib.use_kl_loss
    assert rllib.env == "massprops_env:MassProps/SaferInertia-v0"
    assert rllib.gym_env_vectorize_mode == "vector_entry_point"
    assert rllib.env_config["autoreset_mode"] == "NextStep"
    spec = rllib.rl_module_spec
    assert spec.model_config.fcnet_hiddens == list(ppo.net_arch)
    assert spec.model_config.fcnet_activation == ppo.activation_fn
    assert not spec.model_config.vf_share_layers


@needs_rllib
def test_the_rllib_module_starts_as_sb3s_policy_does(tmp_path):
    """Orthogonal weights, a 0.01 gain on the policy head (a near-uniform first policy),
    zero biases."""
    import torch

    from agents.rllib_trainer import RLlibPolicy, algorithm_config, load_rllib_policy
    from massprops_env.vector_env import SaferVectorEnv

    config = dataclasses.replace(load_train_config(), time_limit_terminal=False)
    env = SaferVectorEnv(num_envs=1, **config.env_kwargs)
    spec = algorithm_config(config).rl_module_spec
    spec.observation_space, spec.action_space = (
        env.single_observation_space,
        env.single_action_space,
    )
    module = spec.build()
    first = module.encoder.actor_encoder.net.mlp[0].weight.detach()
    product = first.T @ first  # 128 x n_obs: orthonormal columns times the gain
    torch.testing.assert_close(product, 2.0 * torch.eye(first.shape[1]), atol=1e-5, rtol=0)
    head = module.pi.net.mlp[0]
    assert float(head.weight.detach().abs().max()) < 0.01 and not head.bias.detach().any()
    with torch.no_grad():
        logits = module.forward_inference({"obs": torch.zeros(4, first.shape[1])})
    assert float(logits["action_dist_inputs"].abs().max()) < 1e-6  # uniform at obs 0
    module.save_to_path(str(tmp_path / "module"))
    loaded = load_rllib_policy(tmp_path / "module", "module")
    assert isinstance(loaded, RLlibPolicy) and type(loaded.module) is type(module)


@needs_rllib
def test_rllib_trains_the_registered_env_and_evaluate_loads_its_checkpoint(tmp_path, monkeypatch):
    from massprops.commands.evaluate import main as evaluate_main
    from massprops_env.vector_env import SaferVectorEnv

    run = tmp_path / "run"
    assert (
        train_main(
            [
                str(_tiny_config(tmp_path)),
                "--trainer",
                "rllib",
                "--quiet",
                "--evaluate",
                "",
                "--out",
                str(run),
            ]
        )
        == 0
    )
    summary = json.loads((run / "summary.json").read_text())
    assert summary["trainer"] == "rllib" and summary["timesteps"] >= 2048
    assert (run / "final_checkpoint" / "rllib_checkpoint.json").exists()
    assert (run / "best_module" / "module_state.pkl").exists()
    history = np.load(run / "evaluations.npz")
    assert list(history["timesteps"][:2]) == [1024, 2048] and np.all(history["eps_I_median"] > 0)
    # The best module, loaded by massprops evaluate on the validation plants, is the policy
    # the validation scored best: the same median error.
    out = tmp_path / "evaluation.json"
    monkeypatch.chdir(tmp_path)  # a relative path, as a user types it
    assert evaluate_main(["run", "--seeds", "500000:4", "--json", str(out), "--trust-pickle"]) == 0
    evaluated = json.loads(out.read_text())["policies"]["run"]["eps_I_median"]
    best = int(np.argmin(history["score"]))
    assert evaluated == pytest.approx(history["eps_I_median"][best], rel=1e-12)
    # The env RLlib stepped was the native vector env, in NEXT_STEP autoreset.
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = Algorithm.from_checkpoint(str(run / "final_checkpoint"))
    env = algo.env_runner.env.unwrapped
    assert isinstance(env, SaferVectorEnv) and env.num_envs == 8
    assert env.autoreset_mode.value == "NextStep"
    algo.stop()


@needs_rllib
def test_same_seed_same_rllib_run(tmp_path):
    config = _tiny_config(tmp_path)
    curves = []
    for name in ("first", "second"):
        run = tmp_path / name
        train_main([str(config), "--trainer", "rllib", "--evaluate", "", "--out", str(run)])
        curves.append(np.load(run / "evaluations.npz")["eps_I_median"])
    np.testing.assert_array_equal(curves[0], curves[1])
