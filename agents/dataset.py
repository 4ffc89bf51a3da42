"""A policy's episodes in a registered world as a Minari dataset, for offline RL and imitation:
the library behind ``massprops dataset`` (``massprops.commands.dataset``).

The episodes are the evaluation's (`agents.rollout`): one `SaferVectorEnv` of the world,
SAME_STEP autoreset, env i reset with seed START + i, each env's first episode kept. A
`RecordingVectorEnv` is that vector env keeping every step of those episodes while
`agents.rollout.rollout` flies them, so a dataset's episodes are the evaluation's bit for bit.

The layout (Minari's): episode i has ``observations`` (T + 1 rows: the reset's, then one per
step, the last the episode's final observation), ``actions``, ``rewards``, ``terminations``
and ``truncations`` (T rows each), and ``infos`` aligned with the observations (T + 1 rows,
row 0 the reset's): ``infos["cost"][t + 1]`` is step t's cost, 1.0 on a step that passed the
rate limit, else 0.0 (``info["cost"]`` of the env), and in a world with the rate shield
``infos["shielded"][t + 1]`` says whether step t's action was flown as a coast. Each
episode's metadata (``dataset.storage.get_episode_metadata``) holds its ``seed`` (the
world's seed of the episode), ``eps_I`` (the onboard LSE's final relative error of the
inertia, percent; ``eps_R`` too in the full worlds) and ``theta_true`` (the true plant's
parameters, SI, in the env's parameter order).

Reference scores: Minari normalizes an episode's *return* as (return - ref_min_score) /
(ref_max_score - ref_min_score) (``minari.get_normalized_score``). Here ``ref_min_score`` is
the mean return of the paper's triple spin-up and ``ref_max_score`` the mean return of a
reference design (`DEFAULT_REF_MAX`: the Cramér–Rao design ``oed`` in the worlds whose limit is
the Cramér–Rao bound, ``oed_posterior`` in the flight worlds), both flown on the dataset's
world and seeds when the dataset is built. A normalized return of 1 is the design's return
and 0 the triple spin-up's. The benchmark's normalized score is over the episodes' final
*estimate errors* instead; the two agree in direction but not in value, because a world's
return is a function of its reward's final error term (log of the LSE's error, of the bound,
or of the posterior bound) minus the propellant and rate-limit costs.

Minari (``pip install 'massprops[dataset]'``) is imported only when a dataset is written or
checked.
"""

from __future__ import annotations

import dataclasses
import os
import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.rollout import EpisodeResults, Policy, rollout
from massprops_env.vector_env import SaferVectorEnv

NAMESPACE = "massprops"
"""The datasets' Minari namespace: ids are ``massprops/<world>/<policy>-v<world version>``."""
DATASET_SEED_OFFSET = 50_000
"""A world's dataset seeds start this far after its benchmark block (`default_seeds`)."""
DATASET_EPISODES = 200
"""Episodes (seeds) of a world's default dataset."""
DEFAULT_REF_MIN = "triple"
"""The policy whose mean return is ``ref_min_score``: the paper's triple spin-up."""
DEFAULT_REF_MAX = {"crlb": "oed", "posterior": "oed_posterior"}
"""``ref_max_score``'s policy by the world's ``bound`` (`massprops_env.worlds.World`): the
open-loop design for the final Cramér–Rao bound, or for the posterior bound in the flight
worlds (`agents.baselines`)."""
AUTHOR = "The massprops developers"
STEP_INFO = ("cost", "shielded")
"""The env's info entries each dataset step keeps (``shielded`` only with the rate shield)."""

_DATASET_ID = re.compile(r"^[-_\w][-_\w/]*[-_\w]+/[-_\w]+-v\d+$")


# ----------------------------------------------------------------------------------------------
# Recording the evaluation's episodes
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RecordedEpisodes:
    """Each env's first episode of a rollout, step by step (lists of N, entry i env i's).

    Attributes:
        observations: (T_i + 1, obs_dim) float32: the reset's, then one per step (the last
            the episode's final observation).
        actions: (T_i, ...) the actions sent (a masked one included, as sent).
        rewards: (T_i,) the step rewards.
        terminations, truncations: (T_i,) bool.
        infos: each `STEP_INFO` entry the env reports, (T_i + 1,) arrays aligned with the
            observations (row 0 the reset's, row t + 1 step t's).
        seeds: (N,) each episode's reset seed.
        theta_true: (N, p) each episode's true plant parameters, SI.
        results: the rollout's outcome (`agents.rollout.EpisodeResults`: final eps_I, ...).
    """

    observations: list[np.ndarray]
    actions: list[np.ndarray]
    rewards: list[np.ndarray]
    terminations: list[np.ndarray]
    truncations: list[np.ndarray]
    infos: list[dict[str, np.ndarray]]
    seeds: np.ndarray
    theta_true: np.ndarray
    results: EpisodeResults

    @property
    def returns(self) -> np.ndarray:
        """(N,) each episode's undiscounted return."""
        return np.array([float(np.sum(r)) for r in self.rewards])

    @property
    def total_steps(self) -> int:
        return int(sum(len(r) for r in self.rewards))

    def episode_metadata(self) -> list[dict[str, Any]]:
        """Each episode's metadata: ``seed``, ``eps_I`` (``eps_R`` in the full env), percent,
        and ``theta_true``, SI."""
        out = []
        for i, seed in enumerate(self.seeds):
            entry: dict[str, Any] = {"seed": int(seed), "eps_I": float(self.results.eps_I[i])}
            if self.results.eps_R is not None:
                entry["eps_R"] = float(self.results.eps_R[i])
            entry["theta_true"] = [float(x) for x in self.theta_true[i]]
            out.append(entry)
        return out


class RecordingVectorEnv(SaferVectorEnv):
    """A SAME_STEP `SaferVectorEnv` that keeps every step of each env's first episode after
    a ``reset`` (`episodes`), whoever steps it; the episodes themselves are the vector
    env's, bit for bit. Takes `SaferVectorEnv`'s arguments but ``autoreset_mode``."""

    def __init__(self, num_envs: int = 1, **kwargs: Any):
        if "autoreset_mode" in kwargs:
            raise ValueError("RecordingVectorEnv: the autoreset mode is SAME_STEP, not an option")
        super().__init__(num_envs=num_envs, autoreset_mode="SameStep", **kwargs)
        self._columns: dict[str, list[np.ndarray]] = {}  # one (N, ...) array per step
        self._infos: dict[str, list[np.ndarray]] = {}
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._live = np.zeros(self.num_envs, dtype=bool)
        self._seeds = np.full(self.num_envs, None, dtype=object)
        self._theta_true = np.zeros((self.num_envs, 0))

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        n = self.num_envs
        if isinstance(seed, (int, np.integer)):
            self._seeds = int(seed) + np.arange(n)
        else:
            self._seeds = np.array(list(seed) if seed is not None else [None] * n, dtype=object)
        self._columns = {"observations": [obs.copy()]}
        self._columns.update(actions=[], rewards=[], terminations=[], truncations=[])
        self._infos = {key: [np.array(info[key])] for key in STEP_INFO if key in info}
        self._lengths[:] = 0
        self._live[:] = True
        self._theta_true = np.array(info["theta_true"], dtype=np.float64)
        return obs, info

    def step(self, actions):
        if not self._columns:
            return super().step(actions)  # not reset: the parent's error
        sent = np.asarray(actions).astype(self.single_action_space.dtype)
        obs, reward, terminated, truncated, info = super().step(actions)
        ended = np.flatnonzero(terminated | truncated)
        last_obs = obs.copy()
        for i in ended:  # SAME_STEP: an ending episode's last step is in final_obs / final_info
            last_obs[i] = info["final_obs"][i]
        columns = self._columns
        columns["observations"].append(last_obs)
        columns["actions"].append(sent.reshape(self.action_space.shape).copy())
        columns["rewards"].append(np.array(reward, dtype=np.float64))
        columns["terminations"].append(np.array(terminated, dtype=bool))
        columns["truncations"].append(np.array(truncated, dtype=bool))
        for key, values in self._infos.items():
            value = np.array(info[key])
            if ended.size:
                value[ended] = info["final_info"][key][ended]
            values.append(value)
        self._lengths[self._live] += 1
        finishing = ended[self._live[ended]]
        if finishing.size:
            self._theta_true[finishing] = np.asarray(info["final_info"]["theta_true"])[finishing]
        self._live[ended] = False
        return obs, reward, terminated, truncated, info

    def episodes(self, results: EpisodeResults) -> RecordedEpisodes:
        """Each env's first episode since the last ``reset`` (every one must have ended),
        with the rollout's ``results``."""
        if not self._columns or self._live.any():
            raise RuntimeError("RecordingVectorEnv.episodes: reset and run every episode first")
        steps = {key: np.stack(values) for key, values in self._columns.items()}
        infos = {key: np.stack(values) for key, values in self._infos.items()}
        ends = [int(t) for t in self._lengths]
        return RecordedEpisodes(
            observations=[steps["observations"][: t + 1, i] for i, t in enumerate(ends)],
            actions=[steps["actions"][:t, i] for i, t in enumerate(ends)],
            rewards=[steps["rewards"][:t, i] for i, t in enumerate(ends)],
            terminations=[steps["terminations"][:t, i] for i, t in enumerate(ends)],
            truncations=[steps["truncations"][:t, i] for i, t in enumerate(ends)],
            infos=[{k: v[: t + 1, i] for k, v in infos.items()} for i, t in enumerate(ends)],
            seeds=self._seeds.copy(),
            theta_true=self._theta_true.copy(),
            results=results,
        )


def record_episodes(
    policy: Policy, env_kwargs: dict[str, Any], seeds: tuple[int, int]
) -> RecordedEpisodes:
    """``policy``'s episodes on env kwargs ``env_kwargs`` (every field, as
    `agents.benchmark.policy_kwargs` gives them), seeds START .. START + COUNT - 1 of
    ``seeds`` = (START, COUNT): `agents.rollout.rollout` on a `RecordingVectorEnv`."""
    start, count = seeds
    env = RecordingVectorEnv(num_envs=count, **env_kwargs)
    results = rollout(policy, env, seed=start)
    return env.episodes(results)


# ----------------------------------------------------------------------------------------------
# Names, seeds and checks
# ----------------------------------------------------------------------------------------------


def default_seeds(env_id: str) -> tuple[int, int]:
    """World ``env_id``'s dataset seeds (first, count): `DATASET_EPISODES` seeds starting
    `DATASET_SEED_OFFSET` after the world's benchmark block (`agents.benchmark.BENCHMARK_SEEDS`):
    disjoint from the benchmark's held-out seeds, so that a policy learned from a dataset is
    never scored on the plants it was trained on, and from every other seed the repository
    flies (a test checks both)."""
    from agents.benchmark import BENCHMARK_SEEDS
    from massprops_env.worlds import world

    first, _ = BENCHMARK_SEEDS[world(env_id).env_id]
    return first + DATASET_SEED_OFFSET, DATASET_EPISODES


def default_ref_max(env_id: str) -> str:
    """``ref_max_score``'s policy in world ``env_id`` (`DEFAULT_REF_MAX` by its bound)."""
    from massprops_env.worlds import world

    return DEFAULT_REF_MAX[world(env_id).bound]


def dataset_id_for(env_id: str, name: str) -> str:
    """``massprops/<world>/<name>-v<version>`` (Minari's ``namespace/env/name-vN``): the
    world's id lowercased without its namespace and version, ``name`` (characters Minari
    does not take as ``-``), the world id's version (``massprops/saferinertiacrew/triple-v0``)."""
    from massprops_env.worlds import world

    world_name, _, version = world(env_id).env_id.split("/", 1)[1].rpartition("-v")
    name = re.sub(r"[^-_\w]", "-", name)
    return f"{NAMESPACE}/{world_name.lower()}/{name}-v{int(version)}"


def default_dataset_id(env_id: str, policy_spec: str) -> str:
    """`dataset_id_for` the policy's evaluation name (`agents.evaluate.policy_name`)."""
    from agents.evaluate import policy_name

    return dataset_id_for(env_id, policy_name(policy_spec))


def check_dataset_id(dataset_id: str) -> None:
    """ValueError unless ``dataset_id`` is a Minari id with a namespace and a version
    (``namespace/name-vN``)."""
    if not _DATASET_ID.match(dataset_id):
        raise ValueError(
            f"dataset id {dataset_id!r}: expected NAMESPACE/NAME-vN (letters, digits, _ and -; "
            "the namespace may hold /), e.g. massprops/saferinertia/triple-v0"
        )


def datasets_root(root: str | Path | None = None) -> Path:
    """Where Minari datasets live: ``root``, else MINARI_DATASETS_PATH, else Minari's
    default (~/.minari/datasets)."""
    if root is not None:
        return Path(root)
    env = os.environ.get("MINARI_DATASETS_PATH")
    return Path(env) if env else Path.home() / ".minari" / "datasets"


def check_policy_for_world(spec: str, env_id: str) -> None:
    """ValueError unless ``spec`` names a policy (`agents.evaluate.check_policy_spec`) that
    can act in world ``env_id`` (`agents.benchmark.world_refusal`: a learned policy's
    observations and actions must be the world's)."""
    from agents.benchmark import world_refusal
    from agents.evaluate import check_policy_spec

    check_policy_spec(spec)
    why = world_refusal(spec, env_id)
    if why is not None:
        raise ValueError(f"{spec!r} cannot act in {env_id}: {why}")


@dataclass(frozen=True)
class DatasetRequest:
    """What a dataset is built from (checked by `check_request`).

    Attributes:
        policy: the policy spec (`agents.evaluate.make_policy`).
        env_id: the registered world (`massprops_env.worlds.WORLDS`).
        seeds: (START, COUNT): the episodes fly seeds START .. START + COUNT - 1.
        ref_max: ``ref_max_score``'s policy spec (None: `default_ref_max`).
        dataset_id: the Minari id (None: `default_dataset_id`).
        root: the datasets' folder (None: `datasets_root`'s default).
        trust_pickle: load a learned policy's pickled files (`agents.evaluate.make_policy`).
    """

    policy: str
    env_id: str
    seeds: tuple[int, int]
    ref_max: str | None = None
    dataset_id: str | None = None
    root: str | Path | None = None
    trust_pickle: bool = False

    def resolved(self) -> DatasetRequest:
        """The request with every default filled in and the world's canonical id."""
        from massprops_env.worlds import world

        env_id = world(self.env_id).env_id
        return dataclasses.replace(
            self,
            env_id=env_id,
            ref_max=self.ref_max or default_ref_max(env_id),
            dataset_id=self.dataset_id or default_dataset_id(env_id, self.policy),
            root=datasets_root(self.root),
        )

    @property
    def folder(self) -> Path:
        """The datasets' folder (`datasets_root`)."""
        return datasets_root(self.root)

    @property
    def path(self) -> Path:
        """The dataset's own folder (of a resolved request)."""
        return self.folder / str(self.dataset_id)


def check_request(request: DatasetRequest) -> DatasetRequest:
    """The resolved request (`DatasetRequest.resolved`), or a ValueError naming what is
    wrong, before any work: an unknown world, a bad seed block, a malformed dataset id, a
    datasets' folder that is a file, a dataset that exists already, a policy (or
    ``ref_max``) that is unknown or cannot fly the world; ImportError if Minari is not
    installed."""
    from massprops_env.worlds import world

    world(request.env_id)
    start, count = request.seeds
    if int(start) < 0 or int(count) < 1:
        raise ValueError(f"seeds {request.seeds!r}: expected START >= 0 and COUNT >= 1")
    resolved = request.resolved()
    check_dataset_id(str(resolved.dataset_id))
    if resolved.folder.exists() and not resolved.folder.is_dir():
        raise ValueError(f"the datasets' folder {resolved.folder} is a file")
    if resolved.path.exists():
        raise ValueError(
            f"dataset {resolved.dataset_id} exists already at {resolved.path}: choose another "
            "id or folder, or delete it"
        )
    if resolved.ref_max == DEFAULT_REF_MIN:
        raise ValueError(
            f"ref_max {DEFAULT_REF_MIN!r} is the ref_min policy: the normalized returns would "
            "divide by zero; name another reference design"
        )
    for spec in (resolved.policy, resolved.ref_max):
        check_policy_for_world(str(spec), resolved.env_id)
    try:
        import minari  # noqa: F401
    except ImportError as error:
        raise ImportError(
            f"writing a Minari dataset needs the dataset extra (pip install "
            f"'massprops[dataset]'): {error}"
        ) from error
    return resolved


# ----------------------------------------------------------------------------------------------
# Building the dataset
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetSummary:
    """What `build_dataset` wrote.

    Attributes:
        dataset_id: the Minari id (``minari.load_dataset(dataset_id)`` with
            MINARI_DATASETS_PATH set to ``root``).
        root: the datasets' folder; the dataset is in ``root / dataset_id``.
        env_id: the world.
        policy: the policy spec.
        seeds: (START, COUNT).
        total_episodes, total_steps: the dataset's episodes and steps.
        mean_return: the policy's mean return.
        ref_min_score: the triple spin-up's mean return on the same seeds.
        ref_max_score: the ``ref_max`` policy's mean return on the same seeds.
        ref_max: the ``ref_max`` policy spec.
    """

    dataset_id: str
    root: Path
    env_id: str
    policy: str
    seeds: tuple[int, int]
    total_episodes: int
    total_steps: int
    mean_return: float
    ref_min_score: float
    ref_max_score: float
    ref_max: str

    def as_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["root"] = str(self.root)
        out["seeds"] = list(self.seeds)
        return out


def build_dataset(
    request: DatasetRequest,
    progress: Callable[[int, int, str], None] | None = None,
) -> DatasetSummary:
    """Fly ``request``'s policy on its world and seeds, the triple spin-up and the
    ``ref_max`` policy on the same (each once: a policy named twice flies once), and write
    the policy's episodes as a Minari dataset with the two mean returns as its reference
    scores (see the module docstring). ``progress(done, total, label)``: before the first
    rollout and after each. ValueError / ImportError from `check_request` before any work."""
    request = check_request(request)
    from agents.benchmark import policy_kwargs
    from agents.evaluate import make_policy, policy_name

    specs = list(dict.fromkeys([request.policy, DEFAULT_REF_MIN, str(request.ref_max)]))
    report = progress or (lambda done, total, label: None)
    report(0, len(specs), "")
    flown: dict[str, RecordedEpisodes] = {}
    for spec in specs:
        kwargs = policy_kwargs(spec, request.env_id)
        policy = make_policy(spec, request.env_id, kwargs, trust_pickle=request.trust_pickle)
        flown[spec] = record_episodes(policy, kwargs, request.seeds)
        report(len(flown), len(specs), policy_name(spec))
    episodes = flown[request.policy]
    ref_min = float(np.mean(flown[DEFAULT_REF_MIN].returns))
    ref_max = float(np.mean(flown[str(request.ref_max)].returns))
    write_dataset(
        episodes,
        request,
        policy_kwargs(request.policy, request.env_id),
        ref_scores=(ref_min, ref_max),
        metadata={
            "massprops_world": request.env_id,
            "massprops_policy": request.policy,
            "massprops_seeds": [int(s) for s in request.seeds],
            "ref_min_policy": DEFAULT_REF_MIN,
            "ref_max_policy": str(request.ref_max),
        },
    )
    return DatasetSummary(
        dataset_id=str(request.dataset_id),
        root=request.folder,
        env_id=request.env_id,
        policy=request.policy,
        seeds=(int(request.seeds[0]), int(request.seeds[1])),
        total_episodes=len(episodes.rewards),
        total_steps=episodes.total_steps,
        mean_return=float(np.mean(episodes.returns)),
        ref_min_score=ref_min,
        ref_max_score=ref_max,
        ref_max=str(request.ref_max),
    )


@contextmanager
def minari_root(root: Path) -> Iterator[None]:
    """MINARI_DATASETS_PATH set to ``root`` inside the block (Minari reads it on every call),
    restored after."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def write_dataset(
    episodes: RecordedEpisodes,
    request: DatasetRequest,
    env_kwargs: dict[str, Any],
    ref_scores: tuple[float, float],
    metadata: dict[str, Any] | None = None,
):
    """Write ``episodes`` (of a resolved ``request``'s policy, flown on env kwargs
    ``env_kwargs`` of its world) as the Minari dataset ``request.dataset_id`` under
    ``request.folder`` (arrow storage; its env spec the world's with ``env_kwargs``), with
    ``ref_scores`` = (ref_min_score, ref_max_score), each episode's metadata
    (`RecordedEpisodes.episode_metadata`) and ``metadata`` added to the dataset's; returns
    the `minari.MinariDataset`."""
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    import massprops_env
    from agents.evaluate import policy_name

    spec = dataclasses.replace(gym.spec(request.env_id), kwargs=dict(env_kwargs))
    buffers = [
        EpisodeBuffer(
            id=i,
            seed=int(episodes.seeds[i]),
            observations=episodes.observations[i],
            actions=episodes.actions[i],
            rewards=list(episodes.rewards[i]),
            terminations=list(episodes.terminations[i]),
            truncations=list(episodes.truncations[i]),
            # plain lists: Minari's arrow storage cannot read back a 1-D array it wrote
            infos={key: values.tolist() for key, values in episodes.infos[i].items()},
        )
        for i in range(len(episodes.rewards))
    ]
    request.folder.mkdir(parents=True, exist_ok=True)
    with minari_root(request.folder), warnings.catch_warnings():
        # no contact address or code link to give; every other field is set
        warnings.filterwarnings("ignore", message="`(code_permalink|author_email)` is set to None")
        dataset = minari.create_dataset_from_buffers(
            dataset_id=str(request.dataset_id),
            buffer=buffers,
            env=spec,
            eval_env=spec,
            algorithm_name=f"massprops {policy_name(request.policy)}",
            author=AUTHOR,
            ref_min_score=float(ref_scores[0]),
            ref_max_score=float(ref_scores[1]),
            num_episodes_average_score=len(buffers),
            description=dataset_description(request, ref_scores),
            requirements=[f"massprops=={massprops_env.__version__}"],
            data_format="arrow",
        )
        dataset.storage.update_episode_metadata(episodes.episode_metadata(), range(len(buffers)))
        if metadata:
            dataset.storage.update_metadata(metadata)
    return dataset


def dataset_description(request: DatasetRequest, ref_scores: tuple[float, float]) -> str:
    """The dataset's description: what flew where, and what the reference scores are."""
    start, count = request.seeds
    return (
        f"Episodes of the policy {request.policy} in the massprops world {request.env_id} "
        f"(seeds {start}..{start + count - 1}, one episode each; SAFER jet-firing maneuvers "
        "for mass-property estimation). infos['cost'][t + 1]: step t's cost (1.0 when it "
        "passed the rate limit). Episode metadata: seed, eps_I (onboard LSE's final error, "
        "percent), theta_true. Reference scores are mean returns on the same seeds: "
        f"ref_min_score {ref_scores[0]:.6g} of the triple spin-up, ref_max_score "
        f"{ref_scores[1]:.6g} of {request.ref_max}."
    )
