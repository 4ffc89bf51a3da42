"""Minari datasets of a policy's episodes (`agents.dataset`): the episodes bit for bit against
a plain loop over the vector env, the costs, the metadata, the reference scores, and the
checks made before any work."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import minari
import numpy as np
import pytest

from agents.benchmark import policy_kwargs
from agents.dataset import (
    DatasetRequest,
    build_dataset,
    check_request,
    default_dataset_id,
    record_episodes,
    write_dataset,
)
from agents.evaluate import make_policy
from massprops_env.vector_env import SaferVectorEnv
from massprops_env.worlds import FULL_ENV_ID, INERTIA_CREW_ID, INERTIA_ENV_ID
from tests.helpers import HELD_OUT

ROOT = Path(__file__).resolve().parents[2]
SEEDS = (HELD_OUT, 3)
REF_MAX = {"triple": "random", "random": "single"}
"""Each dataset's ref_max policy: cheap ones (the default designs optimize a plan first)."""


def direct_episodes(spec: str, env_id: str, seeds: tuple[int, int], **overrides) -> list[dict]:
    """Each env's first episode under ``spec`` by a plain loop over a SAME_STEP vector env
    reset with ``seeds``' start (what the evaluation flies)."""
    kwargs = {**policy_kwargs(spec, env_id), **overrides}
    start, n = seeds
    env = SaferVectorEnv(num_envs=n, autoreset_mode="SameStep", **kwargs)
    policy = make_policy(spec, env_id, kwargs)
    obs, _ = env.reset(seed=start)
    policy.reset(env)
    keys = ("observations", "actions", "rewards", "terminations", "truncations", "cost")
    episodes = [{key: [] for key in keys} for _ in range(n)]
    for i in range(n):
        episodes[i]["observations"].append(obs[i].copy())
    done = np.zeros(n, dtype=bool)
    while not done.all():
        actions = np.asarray(policy.act(obs, env))
        obs, reward, terminated, truncated, info = env.step(actions)
        for i in np.flatnonzero(~done):
            ended = bool(terminated[i] or truncated[i])
            source = info["final_info"] if ended else info
            episode = episodes[i]
            episode["observations"].append(info["final_obs"][i] if ended else obs[i].copy())
            episode["actions"].append(actions[i])
            episode["rewards"].append(reward[i])
            episode["terminations"].append(terminated[i])
            episode["truncations"].append(truncated[i])
            episode["cost"].append(source["cost"][i])
            if ended:
                episode["eps_I"] = float(source["eps_I"][i])
                done[i] = True
    return [
        {k: np.asarray(v) if isinstance(v, list) else v for k, v in e.items()} for e in episodes
    ]


def mean_return(episodes: list[dict]) -> float:
    return float(np.mean([np.sum(e["rewards"]) for e in episodes]))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The triple's and random's datasets on the ideal inertia world, and their root."""
    root = tmp_path_factory.mktemp("datasets")
    summaries = {
        spec: build_dataset(DatasetRequest(spec, INERTIA_ENV_ID, SEEDS, ref_max=ref, root=root))
        for spec, ref in REF_MAX.items()
    }
    return root, summaries


def load(root, dataset_id, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset(dataset_id)


@pytest.mark.parametrize("spec", sorted(REF_MAX))
def test_the_dataset_holds_the_direct_rollouts_episodes_bit_for_bit(spec, built, monkeypatch):
    root, summaries = built
    summary = summaries[spec]
    assert summary.dataset_id == default_dataset_id(INERTIA_ENV_ID, spec)
    assert summary.dataset_id == f"massprops/saferinertia/{spec}-v0"
    dataset = load(root, summary.dataset_id, monkeypatch)
    direct = direct_episodes(spec, INERTIA_ENV_ID, SEEDS)
    assert dataset.total_episodes == SEEDS[1] == summary.total_episodes
    assert dataset.total_steps == sum(len(e["actions"]) for e in direct) == summary.total_steps
    for episode, expected in zip(dataset.iterate_episodes(), direct, strict=True):
        assert np.array_equal(episode.observations, expected["observations"])
        assert episode.observations.dtype == np.float32
        assert np.array_equal(episode.actions, expected["actions"])
        assert np.array_equal(episode.rewards, expected["rewards"])
        assert np.array_equal(episode.terminations, expected["terminations"])
        assert np.array_equal(episode.truncations, expected["truncations"])
        # the costs, aligned with the observations: row 0 the reset's
        assert np.array_equal(episode.infos["cost"][1:], expected["cost"])
        assert episode.infos["cost"][0] == 0.0
        assert "shielded" not in episode.infos  # no rate shield in the ideal world
    metadata = list(dataset.storage.get_episode_metadata(dataset.episode_indices))
    assert [m["seed"] for m in metadata] == [SEEDS[0] + i for i in range(SEEDS[1])]
    assert [m["eps_I"] for m in metadata] == [e["eps_I"] for e in direct]
    assert all(len(m["theta_true"]) == 6 for m in metadata)  # the inertia env's 6 parameters
    assert len({tuple(m["theta_true"]) for m in metadata}) == SEEDS[1]  # a plant per seed


def test_the_reference_scores_are_the_reference_policies_mean_returns(built, monkeypatch):
    root, summaries = built
    triple = mean_return(direct_episodes("triple", INERTIA_ENV_ID, SEEDS))
    for spec, ref in REF_MAX.items():
        dataset = load(root, summaries[spec].dataset_id, monkeypatch)
        metadata = dataset.storage.metadata
        assert metadata["ref_min_score"] == pytest.approx(triple, rel=1e-12)
        ref_max = mean_return(direct_episodes(ref, INERTIA_ENV_ID, SEEDS))
        assert metadata["ref_max_score"] == pytest.approx(ref_max, rel=1e-12)
        assert summaries[spec].ref_max_score == pytest.approx(ref_max, rel=1e-12)
        assert metadata["ref_min_policy"] == "triple" and metadata["ref_max_policy"] == ref
        assert metadata["massprops_world"] == INERTIA_ENV_ID
        assert metadata["massprops_seeds"] == list(SEEDS)
    # the triple's own returns normalize to 0 on average (they are ref_min_score's)
    dataset = load(root, summaries["triple"].dataset_id, monkeypatch)
    returns = np.array([e.rewards.sum() for e in dataset.iterate_episodes()])
    assert np.mean(minari.get_normalized_score(dataset, returns)) == pytest.approx(0.0, abs=1e-9)


def test_the_dataset_recovers_the_world_it_flew(built, monkeypatch):
    root, summaries = built
    dataset = load(root, summaries["triple"].dataset_id, monkeypatch)
    env = dataset.recover_environment()
    assert env.spec.id == INERTIA_ENV_ID
    obs, _ = env.reset(seed=SEEDS[0])
    first = next(iter(dataset.iterate_episodes()))
    assert np.array_equal(obs, first.observations[0])  # the same plant and noise from its seed
    env.close()


def write_flown(spec, env_id, overrides, root, name):
    """``spec``'s episodes on ``SEEDS`` in world ``env_id`` with ``overrides`` (no registered
    world's), written as dataset massprops/<world>/<name>-v0 under ``root``."""
    kwargs = {**policy_kwargs(spec, env_id), **overrides}
    episodes = record_episodes(make_policy(spec, env_id, kwargs), kwargs, SEEDS)
    request = check_request(
        DatasetRequest(
            spec,
            env_id,
            SEEDS,
            ref_max="random",
            dataset_id=default_dataset_id(env_id, name),
            root=root,
        )
    )
    write_dataset(episodes, request, kwargs, ref_scores=(0.0, 1.0))
    return episodes, request.dataset_id


def test_the_unshielded_crew_world_records_a_cost_on_the_step_past_the_rate_limit(
    tmp_path, monkeypatch
):
    # the crew's plants unshielded, with a lower rate limit that the triple spin-up passes
    unshielded = {"rate_shield": False, "rate_limit_deg_s": 40.0}
    _, dataset_id = write_flown("triple", INERTIA_CREW_ID, unshielded, tmp_path, "unshielded")
    dataset = load(tmp_path, dataset_id, monkeypatch)
    direct = direct_episodes("triple", INERTIA_CREW_ID, SEEDS, **unshielded)
    for episode, expected in zip(dataset.iterate_episodes(), direct, strict=True):
        assert np.array_equal(episode.observations, expected["observations"])
        assert np.array_equal(episode.actions, expected["actions"])
        assert np.array_equal(episode.infos["cost"][1:], expected["cost"])
        # a cost on exactly the step the rate limit ended the episode on, none before
        assert np.array_equal(episode.infos["cost"][1:] == 1.0, episode.terminations)
        assert "shielded" not in episode.infos
    assert sum(e.terminations.any() for e in dataset.iterate_episodes()) >= 1


def test_with_the_rate_shield_the_coasted_actions_are_marked(tmp_path, monkeypatch):
    # the shield masks the triple spin-up's commands that could pass a lower rate limit
    shielded = {"rate_shield": True, "rate_limit_deg_s": 40.0}
    episodes, dataset_id = write_flown("triple", INERTIA_ENV_ID, shielded, tmp_path, "shielded")
    dataset = load(tmp_path, dataset_id, monkeypatch)
    marked = []
    for episode in dataset.iterate_episodes():
        assert episode.infos["shielded"].dtype == bool and not episode.infos["shielded"][0]
        assert not episode.infos["cost"].any() and not episode.terminations.any()
        marked.append(int(episode.infos["shielded"].sum()))
    assert marked == list(episodes.results.shielded_actions)  # the rollout's count
    assert sum(marked) > 0


@pytest.mark.parametrize(
    "change, message",
    [
        ({"env_id": "MassProps/SaferInertai-v0"}, "unknown world id"),
        ({"policy": "tripel"}, "unknown policy 'tripel'"),
        ({"ref_max": "tripel"}, "unknown policy 'tripel'"),
        ({"ref_max": "triple"}, "is the ref_min policy"),
        ({"seeds": (0, 0)}, "COUNT >= 1"),
        ({"dataset_id": "triple"}, "expected NAMESPACE/NAME-vN"),
        ({"policy": str(ROOT / "results" / "full")}, "cannot act in MassProps/SaferInertia-v0"),
    ],
)
def test_bad_requests_are_named_before_any_work(change, message, tmp_path):
    base = {"policy": "triple", "env_id": INERTIA_ENV_ID, "seeds": SEEDS, "root": tmp_path}
    with pytest.raises(ValueError, match=message):
        check_request(DatasetRequest(**{**base, **change}))
    assert not any(tmp_path.iterdir())  # nothing written


def test_an_existing_dataset_is_refused_before_any_work(tmp_path):
    (tmp_path / "massprops" / "saferinertia" / "triple-v0").mkdir(parents=True)
    request = DatasetRequest("triple", INERTIA_ENV_ID, SEEDS, ref_max="random", root=tmp_path)
    with pytest.raises(ValueError, match="exists already"):
        build_dataset(request)
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is a file"):
        check_request(dataclasses.replace(request, root=tmp_path / "file"))


def test_dataset_ids_name_the_world_and_the_policy():
    assert default_dataset_id(FULL_ENV_ID, "oed") == "massprops/safermassprops/oed-v0"
    assert default_dataset_id(
        "massprops_env:" + INERTIA_CREW_ID, "results/population_large_batch"
    ) == ("massprops/saferinertiacrew/population_large_batch-v0")
    assert (
        default_dataset_id(INERTIA_ENV_ID, "plans/a.json") == "massprops/saferinertia/openloop-a-v0"
    )
