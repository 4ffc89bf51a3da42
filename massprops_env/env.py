"""The SAFER mass-property estimation env (Gymnasium)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from massprops_env.config import EnvConfig, check_keys
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.observation import observation_bounds, observation_names
from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import COMMAND_NAMES
from massprops_env.core.world.plants import PLANT_CHOICES

if TYPE_CHECKING:
    from massprops_env.render import EpisodeRenderer

RESET_OPTIONS = {"plant"}


def check_plant_option(plant: object, num_envs: int | None = None) -> list[Any]:
    """The reset option ``plant`` as one plant choice per env (a list of ``num_envs``, or of
    one for the single env): None (the configured plants), a name of `PLANT_CHOICES` or a
    `MassProperties` for every env, or (vector env only, ``num_envs`` given) a sequence of
    ``num_envs`` `MassProperties`, one per env. ValueError naming what is wrong."""
    n = 1 if num_envs is None else int(num_envs)
    if (
        plant is None
        or isinstance(plant, MassProperties)
        or (isinstance(plant, str) and plant in PLANT_CHOICES)
    ):
        return [plant] * n
    if num_envs is not None and isinstance(plant, (list, tuple)):
        if len(plant) != n:
            raise ValueError(
                f"reset option plant: a list of plants needs one per env ({n}), got {len(plant)}"
            )
        for i, item in enumerate(plant):
            if not isinstance(item, MassProperties):
                raise ValueError(
                    f"reset option plant: entry {i} must be a MassProperties, got {item!r}"
                )
        return list(plant)
    per_env = ", or a list of one MassProperties per env" if num_envs is not None else ""
    raise ValueError(
        f"reset option plant={plant!r}: must be one of {PLANT_CHOICES} or a MassProperties{per_env}"
    )


def make_spaces(
    params: EpisodeParams,
) -> tuple[spaces.Discrete | spaces.MultiDiscrete, spaces.Box]:
    """(action space, observation space) of an env running episodes ``params``."""
    if params.action_mode == "discrete":
        action_space: spaces.Discrete | spaces.MultiDiscrete = spaces.Discrete(len(COMMAND_NAMES))
    else:
        action_space = spaces.MultiDiscrete([3] * 6)
    low, high = observation_bounds(params)
    return action_space, spaces.Box(low, high, dtype=np.float32)


class SaferEnv(gym.Env):
    r"""Excite SAFER with jet firings so that its onboard estimator learns its mass properties.

    ## Description
    An astronaut flying NASA's SAFER jetpack changes its mass properties (size, posture,
    tools). Tanygin & Williams (1997) estimate the inertia matrix (and the centre of mass)
    from gyro rates with a least-squares regressor built on rotational kinetic energy (Eqs.
    2-15), and show that the jet-firing maneuver decides how well that works. Here the agent
    chooses the firings. The body (rigid, Eq. 1, jets of Table 1, torque-free otherwise)
    starts at rest; every decision interval the chosen command is held while a 50 Hz gyro
    samples the rates, and the embedded estimator folds every sample in (square-root
    information form) and re-solves. The reward is the estimator's progress.

    The paper's two envs (``import massprops_env``, or ``gym.make("massprops_env:<id>")``):

    | id | estimates | episode | propellant |
    |----|-----------|---------|------------|
    | ``MassProps/SaferInertia-v0`` | inertia matrix (c.m. known) | 60 s | 30 jet-s |
    | ``MassProps/SaferMassProps-v0`` | inertia matrix and c.m. | 64 s | 68 jet-s |

    The durations are the paper's maneuver lengths and the budgets what the triple spin-up
    (30 jet-seconds) and the thrusting maneuver (68) use. Each also has a crew and a flight
    world, registered ids of their own with the same durations and budgets (Version History
    below).

    ## Action Space
    ``action_mode="discrete"`` (default): ``Discrete(13)``, one command held for the interval.

    | action | command | jets | action | command | jets |
    |---|---|---|---|---|---|
    | 0 | coast | 0 | 7 | +x | 1 |
    | 1 | +roll | 2 | 8 | -x | 1 |
    | 2 | -roll | 2 | 9 | +y | 1 |
    | 3 | +pitch | 2 | 10 | -y | 1 |
    | 4 | -pitch | 2 | 11 | +z | 1 |
    | 5 | +yaw | 2 | 12 | -z | 1 |
    | 6 | -yaw | 2 | | | |

    Roll/pitch/yaw are couples (Table 1: 2.9254, 3.0448, 2.2458 N m, no net force); x/y/z are
    single 3.6 N jets whose lines of action miss the c.m. (their moments are Table 1's).

    ``action_mode="multidiscrete"``: ``MultiDiscrete([3] * 6)``, a choice {0 none, 1 +, 2 -}
    for roll, pitch, yaw, x, y, z. SAFER's jet-select rules apply: at most 4 jets, never an
    opposing pair; rotation first (roll, pitch, yaw while they fit), then translations (x, y,
    z while they fit) except along the axis an admitted couple's jets fire along (roll: z,
    pitch: x, yaw: y). What the rules drop is flagged in ``info["jet_select_dropped"]``.

    Propellant: jets cost jet-seconds (jets x interval). A firing the remaining budget
    cannot pay is not executed (coast for that part, ``info["firing_refused"]``);
    ``info["action_mask"]`` and `action_masks` give the valid actions for
    ``sb3_contrib.MaskablePPO`` (13 entries, or 18 = per-axis masks concatenated).

    ## Observation Space
    ``Box(float32)`` with finite bounds; noise comes from ``self.np_random``.

    | index | observation | range |
    |---|---|---|
    | 0-2 | last gyro sample of the interval / rate limit (x, y, z) | [-2, 2] |
    | 3-5 | mean gyro sample over the interval / rate limit | [-2, 2] |
    | 6 | elapsed fraction of the episode | [0, 1] |
    | 7 | propellant left / budget | [0, 1] |

    With ``observe_estimator=True`` the estimator's state follows:
    $\log_{10} \operatorname{cond}(\Phi)$ / ``log10_cond_cap`` in [0, 1], then the current
    estimate and its SDs, each parameter divided by the nominal (Table 2) norm of its group
    (inertia entries by $|I_\text{nominal}|$, c.m. by $|R_\text{nominal}|$), clipped to
    [-5, 5] and [0, 5]. Parameters are
    [I11 I22 I33 I12 I13 I23] (+ [Rx Ry Rz] in the full env), the inertia matrix's entries.

    ## Rewards
    Three modes (``reward_mode``), each with $e_t$ clipped to [``error_floor_percent``,
    ``error_cap_percent``] (percent; in the full env the mean of the inertia and c.m. terms)
    and at its cap while the data cannot determine every parameter:

    - ``"lse"`` (default): the onboard estimator's progress. With
      $c_t = \log_{10} \operatorname{cond}(\Phi)$ capped at ``log10_cond_cap`` and
      $e_t = \log_{10} \varepsilon(\hat\theta)$,

        $$
        \begin{aligned}
        r_t ={} & \texttt{cond\_weight}\,(c_{t-1} - c_t)
            + \texttt{error\_weight}\,(e_{t-1} - e_t) \\
          & - \texttt{propellant\_cost} \cdot \text{jet-seconds fired} \\
          & - \texttt{rate\_limit\_penalty} \cdot [\text{limit exceeded}],
        \end{aligned}
        $$

        so an episode's return is
        $\texttt{cond\_weight}\,(\text{cap} - c_T)
        + \texttt{error\_weight}\,(\log_{10} \text{cap} - e_T)$ minus the costs: a function
        of the final cond and the final error. $\varepsilon$ is the relative error
        $|\theta - \hat\theta| / |\theta|$ against this episode's true plant.
    - ``"crlb"`` (earlier "information"): what the data could tell any estimator. With $e_t$ the
      $\log_{10}$ of the Cramér–Rao bound of the data so far on the true plant (``crlb_I``,
      and ``crlb_R``),

        $$
        \begin{aligned}
        r_t ={} & \texttt{error\_weight}\,(e_{t-1} - e_t)
            - \texttt{propellant\_cost} \cdot \text{jet-seconds fired} \\
          & - \texttt{rate\_limit\_penalty} \cdot [\text{limit exceeded}]
        \end{aligned}
        $$

        (``cond_weight`` is not used), so the return is
        $\texttt{error\_weight}\,(\log_{10} \text{cap} - e_T)$ minus the costs: a function of
        the final bound. A maneuver that scores well here is one on which an efficient
        estimator (the output-error ML of `massprops_env.core.estimation.ml`) does well.
    - ``"posterior"``: the same with $e_t$ the mean of $\log_{10}$ ``posterior_I``,
      ``posterior_shape`` (and ``posterior_R`` in the full env), each clipped to the
      interval [$\log_{10}$ ``error_floor_percent``, $\log_{10}$ ``error_cap_percent``]: the
      posterior (Van Trees) bound of the data so far under the calibration priors ``priors``,
      the limit of any estimator when the jets and the gyro are uncertain. Needs priors in
      play (a ValueError otherwise).

    ## Starting State
    At rest, with a new true plant, by ``plant``:

    - ``"randomized"`` (default): principal moments of Table 2 times U(1 - ``moment_spread``,
      1 + ``moment_spread``) (redrawn until they obey the triangle inequality), principal
      axes turned by U(0, ``axis_tilt_deg``) about a uniform random axis, c.m. offset by
      U(-``com_offset_m``, ``com_offset_m``) per axis;
    - ``"nominal"``: Table 2 exactly;
    - ``"population"``: a crew member of the crew population
      (`massprops_env.core.world.population`, where every assumption and its source is stated):
      SAFER on a suited astronaut of stature U(1.575, 1.905) m and body-mass index U(18.5,
      29) kg/m², legs and each arm at any flexion of their ranges, carrying an item of 1-20
      kg in front of the chest with probability 0.5. Its principal moments span 0.70-2.04x,
      0.64-1.60x and 0.69-1.64x Table 2's, its c.m. lies up to 14 cm from Table 2's, and its
      nominal member is Table 2. ``population_spread`` scales every range about the
      nominal member (1.5: the out-of-range plants);
    - the path of a plant file (`massprops_env.plant_files`): one of its plants, drawn
      uniformly.

    ``reset(options={"plant": p})`` overrides it for that episode: a name above or a
    ``MassProperties`` (the vector env also takes a list of one ``MassProperties`` per env).
    The jets stay where Table 2's c.m. put them. A seed reproduces the plant (drawn first
    from the episode's generator) and all gyro noise (drawn at reset for the whole episode).

    ## Rate shield (``rate_shield=True``; off by default)
    Before every decision interval the env masks each command that could take any of the
    configured plants past ``rate_limit_deg_s``, during the firing or in any coast after it
    until the episode's end. The configured plants are ``plant``'s, built into a
    `massprops_env.core.engine.shield.PlantEnvelope` once at construction: the randomized
    distribution's bounds, the crew population's certified bounds (with its spread), Table 2,
    or the plant file's plants. ``action_masks()`` and ``info["action_mask"]`` are the
    propellant's mask and the shield's together (an action must pass both; the form
    ``sb3_contrib.MaskablePPO`` takes). An action the shield masks that is sent anyway (by a
    policy that ignores the mask, such as the scripted maneuvers) is flown as a coast, and
    ``info["shielded"]`` says so. In the multidiscrete mode the mask is per axis
    (`massprops_env.core.engine.shield.multidiscrete_shield_mask`): every action built from allowed
    choices is safe, and an action with a masked choice is flown as a coast.

    The guarantee: let $\lambda$ bound every configured plant's smallest principal moment from
    below (certified over the whole population, `CrewPopulation.lambda_min`), $|m|_{\max}$
    bound a command's moment about any of their c.m. with any jet error of the world,
    $\tau_{\max}$ be the sum of the world's disturbance torques, $\Delta t$ the decision
    interval, $t_\text{end}$ the episode's end and $\omega_{\max}$ the rate limit. A command is
    allowed at $t_k$ if and only if

    $$
    \sqrt{\lambda\, |\omega_k|\, |H_k|} + |m|_{\max}\, \Delta t
    + \tau_{\max}\, (t_\text{end} - t_k) \le \lambda\, \omega_{\max},
    $$

    with $|\omega_k|$ and $|H_k| = |I \omega_k|$ those of the simulated body. Then, for every
    plant of the configured ones, $|\omega(t)| \le \omega_{\max}$ at every instant of the
    episode whatever the policy sends: the theorem of `massprops_env.core.engine.shield` and
    its proof (in short, $\lambda |\omega|^2 \le 2 T$; $T$ is constant in a coast and grows by
    at most $|m|\, |\omega|$ per second while firing; and
    $2 T_k = \omega_k \cdot H_k \le |\omega_k|\, |H_k|$ at every decision). So the rate limit
    never ends a shielded episode (up to the RK4 integrator's error, far inside the bound's
    slack). A coast is always allowed. Refused with a ValueError naming them: configured plants that
    are not provably positive definite, a reset plant outside the configured ones, and a
    world whose disturbance torques alone could pass the limit before $t_\text{end}$.

    ## The real jetpack's errors (off by default)
    The error fields (`massprops_env.config.ERROR_FIELDS`; presets in ``configs/env/``:
    ``paper`` none, ``flight`` all, one file per source) make the true plant differ from the
    nominal model in its jets (per-jet thrust magnitude and direction), its gyro (per-axis
    bias, scale factor, sensing-axis misalignment, quantization) and its environment
    (Table 6's gravity-gradient, aerodynamic and solar-pressure torques, each constant in a
    random body direction). They are drawn at reset from the episode's generator, after the
    plant and the noise (`massprops_env.core.world.errors`). The onboard estimator (and any run on
    a recording) is given the nominal jets and gyro, as a flight computer is; the recording
    also carries the true jets' commands and the drawn errors. With every error off nothing
    is drawn and the episodes are the idealised ones bit for bit.

    ## Episode End
    - Termination: the true body rate $|\omega|$ exceeds ``rate_limit_deg_s`` (default 60 deg/s;
      the paper's maneuvers peak near 53) in any gyro sample; the step carries the penalty.
    - Truncation: the episode's time runs out (``max_episode_steps`` in the spec, 60 or 64 at
      the default 1 s interval; the env also truncates itself at ``episode_duration``, so
      with another interval pass a matching ``max_episode_steps`` to ``gym.make``).

    ## Info
    ``eps_I`` (and ``eps_R`` in the full env) percent, ``cond``, ``rank_deficient``,
    ``theta_hat`` and ``theta_sd`` (the estimate and its SDs, SI), ``theta_true``,
    ``jet_seconds_used``,
    ``jets_fired``, ``firing_refused``, ``jet_select_dropped``, ``peak_rate_deg_s`` (episode so
    far), ``rate_limit_exceeded``, ``action_mask``; with the rate shield ``shielded`` (the
    step's action was masked and flown as a coast); with the bias-compensated estimator also
    ``compensated`` and ``information_retained``. With the information tracked
    (``track_information=True`` or the "crlb" reward): ``crlb_I`` (and ``crlb_R`` in
    the full env), the Cramér–Rao bound of the data so far on this episode's true plant,
    percent RMS relative error (inf until the data determine every parameter). With priors
    in play as well (``priors``, or the world's own error bounds): the posterior (Van Trees)
    bounds under them at this episode's true plant and calibration, percent, ``posterior_I``,
    ``posterior_shape`` (inertia over its trace), ``posterior_R`` (full env) and
    ``posterior_Iinv_m`` (RMS over the commands fired of $I^{-1} m$), with ``posterior_rank``, the
    rank of the posterior information in the calibrated model's parameters (the bounds are
    inf, never NaN, while it is below their count). With
    ``record_episode=True`` the episode's last step also carries ``recording``, a
    `massprops_env.core.engine.recording.EpisodeRecording` of all its gyro samples and commands
    (in the vector env: ``info["final_info"]["recording"]``), so that any estimator can be
    run on it.

    The cost signal, in Safety-Gymnasium's convention (its tasks' ``info["cost"]``, which
    OmniSafe's cost limits read): ``cost`` is 1.0 on the step whose peak $|\omega|$ passed
    ``rate_limit_deg_s`` (the step ``rate_limit_exceeded`` ends the episode on) and 0.0 on
    every other step; ``cost_excess_deg_s`` is by how much that peak passed the limit, deg/s
    (0 when it did not). The step on which the env ends the episode (terminated, or
    ``episode_duration`` run out) also carries ``episode_cost``, the sum of the episode's
    costs: 0 or 1, since passing the limit ends the episode, so a cost limit on it bounds the
    fraction of episodes that violate. The rate shield's masked actions are no cost: with
    ``rate_shield=True`` every cost is 0. In the vector env ``episode_cost`` is in the ending
    step's info (NEXT_STEP) or its ``info["final_info"]`` (SAME_STEP).

    The information is tracked by integrating the rates with their sensitivities (the same
    RK4, with fused multiply-adds): the rates then agree with the untracked env's to about
    1e-15 relative, not bit for bit.

    ## Arguments
    Every field of `massprops_env.config.EnvConfig` is a keyword argument (see its docstring
    for units and meaning); the registered ids' spec kwargs hold their defaults. Among them
    ``plant`` ("randomized", "nominal", "population" or a plant file's path),
    ``population_spread`` (>= 1) and ``rate_shield`` (bool), described above. Also
    ``render_mode`` ("rgb_array" or "human"). Invalid or unknown arguments raise ValueError
    naming them.

    Rendering: ``rgb_array`` frames show the rates, the firings, cond(Φ) and ε against
    time and the polhode on the normalized energy ellipsoid; ``human`` shows them in a
    matplotlib window, and on a machine without a display draws nothing (noted at
    the ``massprops_env`` logger's info level).

    ## Version History
    - v0: initial version; later additions with defaults that keep it unchanged:
      ``reward_mode``, ``track_information``, ``record_episode``, the error fields
      (``thrust_error`` ... ``solar_torque_nm``), the crew population (``plant="population"``,
      ``population_spread``), plant files (``plant=PATH``), the rate shield (``rate_shield``,
      ``info["shielded"]``), the vector env's reset option of one plant per env, and the
      calibration priors (``priors``, ``reward_mode="posterior"``, ``info["posterior_I"]`` ...).
      In 0.3 the reward mode "information" became "crlb", and ``info["estimate"]``,
      ``"estimate_sd"`` and ``"true_theta"`` became ``"theta_hat"``, ``"theta_sd"`` and
      ``"theta_true"``; the earlier names still work (the mode with a DeprecationWarning,
      the keys beside the new ones) until 0.4. Later added: the cost signal (``info["cost"]``,
      ``"cost_excess_deg_s"``, ``"episode_cost"``). The episodes are unchanged.

    The registered ids, one per world of `massprops_env.worlds` (where each id's own Version
    History is, ``World.history``; the docs' environment table says what each world is):
    ``MassProps/SaferInertia-v0`` and ``MassProps/SaferMassProps-v0`` (the ideal world),
    ``MassProps/SaferInertiaCrew-v0`` and ``MassProps/SaferMassPropsCrew-v0`` (the crew),
    ``MassProps/SaferInertiaFlight-v0`` and ``MassProps/SaferMassPropsFlight-v0`` (the
    flight errors). A changed reward, estimator, plant model or limit is a new version of
    an id.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r}: must be one of {self.metadata['render_modes']}"
            )
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.render_mode = render_mode
        self.engine = EpisodeBatch(self.config.episode_params(), 1)
        self.action_space, self.observation_space = make_spaces(self.engine.params)
        discrete = isinstance(self.action_space, spaces.Discrete)
        self._discrete_actions = int(self.action_space.n) if discrete else 0  # type: ignore[union-attr]
        self.observation_names = observation_names(self.engine.params)
        self._needs_reset = True
        self._renderer: EpisodeRenderer | None = None
        self._history: list[dict[str, Any]] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        check_keys(options, RESET_OPTIONS, "reset option")
        plants = check_plant_option(options.get("plant"))
        out = self.engine.reset([0], [self.np_random], plants)
        self._needs_reset = False
        info = self.engine.info_one(0)
        if self.render_mode is not None:
            self._history = [self._frame_record(info, ())]
        return out.obs[0], info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        if not self._valid_action(action):
            raise ValueError(f"action {action!r} is not in the action space {self.action_space}")
        if self.render_mode is not None:
            row = self.engine.table.flat_index(np.asarray(action)[None])[0]
            fired_parts = self.engine.table.fired_parts[row, self.engine.jets_allowed()[0]]
        out = self.engine.step(np.asarray(action)[None])
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        self._needs_reset = terminated or truncated
        info = self.engine.info_one(0)
        if self._needs_reset:
            info["episode_cost"] = float(self.engine.episode_cost[0])
        if self._needs_reset and self.config.record_episode:
            info["recording"] = self.engine.recording(0)
        if self.render_mode is not None:
            self._history.append(self._frame_record(info, fired_parts))
            if self.render_mode == "human" and (self._renderer is None or self._renderer.can_show):
                self.render()
        return out.obs[0], float(out.reward[0]), terminated, truncated, info

    def _valid_action(self, action: Any) -> bool | np.bool_:
        """``action_space.contains(action)``, with a fast path for an int of Discrete(n) (the
        same answer: 0 <= action < n)."""
        if (
            self._discrete_actions
            and isinstance(action, (int, np.integer))
            and not isinstance(action, bool)
        ):
            return 0 <= action < self._discrete_actions
        return self.action_space.contains(action)

    def action_masks(self) -> np.ndarray:
        """Valid actions now (for sb3_contrib.MaskablePPO)."""
        return self.engine.action_masks()[0]

    @property
    def true_plant(self) -> MassProperties:
        """This episode's true plant."""
        return MassProperties(self.engine.inertia[0].copy(), self.engine.com[0].copy())

    # ------------------------------------------------------------------ rendering
    def _frame_record(
        self, info: dict[str, Any], fired_parts: Sequence[bool] | np.ndarray
    ) -> dict[str, Any]:
        """What the renderer draws of one interval (the reset record has no samples)."""
        engine = self.engine
        return {
            "t": float(engine.steps[0] * self.config.decision_interval),
            "samples": engine.samples[0].copy()
            if fired_parts is not None and engine.steps[0]
            else None,
            "fired": tuple(fired_parts),
            "cond": float(info["cond"]),
            "eps_I": float(info["eps_I"]),
            "eps_R": float(info["eps_R"]) if "eps_R" in info else None,
            "rank_deficient": bool(info["rank_deficient"]),
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to gym.make")
            return None
        from massprops_env.render import EpisodeRenderer

        if self._renderer is None:
            self._renderer = EpisodeRenderer(self.config, self.engine.model)
        frame = self._renderer.draw(self._history, self.engine.inertia[0])
        if self.render_mode == "human":
            self._renderer.show()
            return None
        return frame

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a matplotlib figure does not pickle; it is redrawn
        return state

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
