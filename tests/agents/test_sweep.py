"""Sweeps on Ray Tune: the sweep file's validation, the points, the trials' independent env
streams and the summary (the sweep run end to end: tests/massprops/commands/test_sweep.py)."""

import dataclasses
from pathlib import Path

import pytest
import yaml

from agents.config import load_train_config
from agents.sweep import _makespan, expand_points, load_sweep, trial_config
from agents.train import TRAINING_SEED_OFFSET, training_env_seeds

REPO = Path(__file__).resolve().parents[2]
TINY = {
    "total_timesteps": 2048,
    "n_envs": 4,
    "checkpoint_freq": 0,
    "ppo": {"n_steps": 256, "batch_size": 256, "n_epochs": 2},
    "eval": {"freq": 1024, "n_episodes": 4},
}


def _write(tmp_path, **data):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "default", **data}))
    return path


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"space": {"ppo.learnin_rate": {"choice": [0.1]}}}, "learnin_rate"),
        ({"space": {"env_kwargs.jet_budgt": {"grid": [1.0]}}}, "jet_budgt"),
        ({"space": {"ppo.gamma": {"uniform": [0.9]}}}, r"space.ppo.gamma: uniform takes"),
        ({"space": {"ppo.gamma": {"normal": [0.9, 0.1]}}}, "unknown distribution 'normal'"),
        ({"space": {"ppo.learning_rate": {"loguniform": [0.0, 0.1]}}}, "0 < low < high"),
        ({"space": {"ppo.gamma": [0.9, 0.99]}}, "expected one distribution"),
        ({"space": {"env_kwargs.jet_budget": {"grid": [-3.0]}}}, "jet_budget"),
        ({"seeds": 0}, "seeds=0: must be an integer of at least 1"),
        ({"num_samples": 1.5}, "num_samples=1.5"),
        ({"seed": 3}, "unknown key in .*'seed'"),
        ({"scheduler": {"hyperband": {}}}, "scheduler must be"),
        ({"scheduler": {"asha": {"grace": 2}}}, "unknown ASHA setting"),
        ({"cpus_per_trial": 0}, "cpus_per_trial=0"),
        ({"base": "no_such_config"}, "base: "),
    ],
)
def test_sweep_file_errors_name_what_is_wrong(tmp_path, data, message):
    with pytest.raises(ValueError, match=message):
        load_sweep(_write(tmp_path, **data))


def test_points_are_the_grid_times_the_draws_and_reproducible(tmp_path):
    path = _write(
        tmp_path,
        space={
            "ppo.learning_rate": {"loguniform": [1.0e-4, 1.0e-3]},
            "ppo.gamma": {"grid": [0.99, 0.995]},
            "n_envs": {"choice": [8, 16]},
        },
        num_samples=3,
        sample_seed=4,
        seeds=2,
    )
    sweep = load_sweep(path)
    points = expand_points(sweep)
    assert len(points) == 6 and [p["ppo.gamma"] for p in points] == [0.99] * 3 + [0.995] * 3
    assert all(1.0e-4 <= p["ppo.learning_rate"] <= 1.0e-3 for p in points)
    assert {p["n_envs"] for p in points} <= {8, 16}
    assert points == expand_points(load_sweep(path))  # same sample_seed, same points
    config = trial_config(sweep, points[4], seed_index=1)
    assert config.ppo.learning_rate == points[4]["ppo.learning_rate"]
    assert config.ppo.gamma == 0.995 and config.n_envs == points[4]["n_envs"]
    assert config.seed == load_train_config().seed + 1


def test_overrides_merge_into_the_base_sections(tmp_path):
    sweep = load_sweep(_write(tmp_path, overrides=TINY))
    config = trial_config(sweep, {}, 0)
    base = load_train_config()
    assert config.total_timesteps == 2048 and config.ppo.n_epochs == 2
    assert config.ppo.gamma == base.ppo.gamma  # the rest of the section is the base's


def test_makespan_packs_trials_like_a_fifo_scheduler():
    assert _makespan([10.0] * 5, 2) == 30.0  # the last trial runs alone
    assert _makespan([10.0] * 4, 2) == 20.0
    assert _makespan([5.0, 1.0, 1.0, 1.0], 2) == 5.0
    assert _makespan([], 2) == 0.0


def test_no_two_trials_of_the_seed_study_share_a_training_env_stream():
    """configs/sweep/seeds.yaml: five seeds of the default run. Every trial's training envs
    have streams of their own, none of them a plant the validation or the evaluation uses."""
    sweep = load_sweep("seeds")
    configs = [
        trial_config(sweep, point, s) for point in expand_points(sweep) for s in range(sweep.seeds)
    ]
    assert [c.seed for c in configs] == [0, 1, 2, 3, 4]
    assert {c.env_seeding for c in configs} == {"sequence"}
    streams = [training_env_seeds(c.seed, c.n_envs, c.env_seeding) for c in configs]
    every = [s for stream in streams for s in stream]
    assert len(every) == len(set(every)) == 5 * configs[0].n_envs
    validation = {c.eval.seed + i for c in configs for i in range(c.eval.n_episodes)}
    held_out = set(range(100_000, 100_200))
    open_loop = set(range(900_000, 900_000 + 1000))
    assert not set(every) & (validation | held_out | open_loop)
    assert min(every) >= TRAINING_SEED_OFFSET > max(validation | held_out | open_loop)
    # What the study trained on before: consecutive seeds share 15 of 16 streams.
    old = [set(training_env_seeds(c.seed, c.n_envs, "consecutive")) for c in configs]
    assert len(old[0] & old[1]) == configs[0].n_envs - 1


@pytest.mark.parametrize(
    "path", sorted((REPO / "configs" / "sweep").glob("*.yaml")), ids=lambda p: p.stem
)
def test_every_shipped_sweep_file_loads(path):
    sweep = load_sweep(path)
    assert sweep.seeds >= 1 and expand_points(sweep)


class _Result:
    def __init__(self, path, error=None, **metrics):
        self.path, self.error, self.metrics = str(path), error, metrics


def test_the_summary_keeps_finished_seeds_and_tells_stopped_from_interrupted(tmp_path, monkeypatch):
    import agents.sweep as sweep_module

    monkeypatch.setattr(sweep_module, "cluster_cpus", lambda: 2)
    asha = {"asha": {"grace_period": 1024}}
    sweep = load_sweep(_write(tmp_path, seeds=3, overrides=TINY, scheduler=asha))
    finished = {"point": 0, "done": True, "train_seconds": 10.0, "timesteps": 2048}
    results = [
        _Result(tmp_path / "a", seed=0, eps_I_median=0.2, **finished),
        _Result(tmp_path / "b", seed=1, eps_I_median=0.4, **finished),
        _Result(tmp_path / "c", point=0, seed=2, done=False, eps_I_median=3.0, timesteps=1024),
    ]
    stopped = sweep_module.summarize(sweep, [{}], results, wall=25.0)
    (row,) = stopped["points"]
    assert (row["seeds_done"], row["seeds_stopped_early"]) == (2, 1)
    assert row["eps_I_mean"] == pytest.approx(0.3)
    assert row["eps_I_sd"] == pytest.approx(0.1414, 1e-3)
    assert (row["eps_I_min"], row["eps_I_max"]) == (0.2, 0.4)
    triple = row["triple_eps_I_median"]
    assert row["ratio_to_triple_max"] == pytest.approx(0.4 / triple)
    assert stopped["interrupted_trials"] == 0 and stopped["best_point"] == 0
    assert stopped["ray_overhead_fraction"] == pytest.approx(1 - 10.0 / 25.0)  # 20 s / 2
    assert stopped["ray_overhead_fraction_packed"] == pytest.approx(1 - 10.0 / 25.0)
    without_scheduler = dataclasses.replace(sweep, scheduler=None)
    interrupted = sweep_module.summarize(without_scheduler, [{}], results, wall=25.0)
    assert interrupted["interrupted_trials"] == 1
    assert interrupted["points"][0]["seeds_stopped_early"] == 0
    assert interrupted["points"][0]["eps_I_mean"] == pytest.approx(0.3)
