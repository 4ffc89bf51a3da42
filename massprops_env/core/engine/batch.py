"""`EpisodeBatch`: B SAFER episodes stepped together, the engine under the single env (B = 1)
and the vector env (B = N), so that their numbers cannot drift apart.

The batch builds the kernel's state (`state`) once, draws each episode's plant, noise and
errors at reset, steps every body through the compiled kernel (`kernel`), and answers the
env's questions between steps: the action masks, the info (`info`) and the recording
(`recording`). Its numbers come from `params.EpisodeParams` (SI units).

Reward (see the env's docstring): with c = log10 cond(Phi) capped at ``log10_cond_cap`` and
e = log10 eps clipped to [floor, cap] (both at their caps while Phi is rank-deficient),

    r_t = cond_weight (c_{t-1} - c_t) + error_weight (e_{t-1} - e_t)
          - propellant_cost * jet-seconds_t - rate_limit_penalty * [rate limit exceeded],

so an episode's return is cond_weight (c_0 - c_T) + error_weight (e_0 - e_T) minus the costs.
With the "crlb" reward, e is log10 of the Cramér–Rao bound of the data so far
(`information.relative_bounds` of the Fisher information, which the step accumulates sample by
sample from the sensitivities of `dynamics.rk4_sensitivity_sample`) and the cond term is left
out: the return is error_weight (e_0 - e_T) minus the costs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import get_num_threads

from massprops_env.core.engine import kernel  # looked up per call: the bench times its steps
from massprops_env.core.engine.info import (
    INFO_JETS_ALLOWED,
    N_INFO_SCALARS,
    info_scalars,
    posterior_info,
    present_info_scalars,
    scalar_info,
)
from massprops_env.core.engine.kernel import (
    CHUNKS_PER_THREAD,
    PARALLEL_STEP_MIN_BATCH,
    jets_allowed_of,
    restart_bodies,
)
from massprops_env.core.engine.observation import observation_names
from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.engine.posterior import (
    information_state,
    posterior_tables,
    posterior_units,
    set_vectors,
)
from massprops_env.core.engine.recording import EpisodeRecording
from massprops_env.core.engine.shield import COAST_ROW, PlantEnvelope, RateShield
from massprops_env.core.engine.state import (
    FLAG_DROPPED,
    FLAG_RATE_LIMIT,
    EngineState,
    KernelGroups,
    body_state,
    initial_estimates,
    per_body,
    record_state,
    step_consts,
    step_outputs,
    step_tables,
    truth_state,
)
from massprops_env.core.estimation.lse import EstimatorBatch
from massprops_env.core.information.running_posterior import unit_factors
from massprops_env.core.physics.gyro import gyro_noise
from massprops_env.core.physics.jet_select import AXES, build_action_table
from massprops_env.core.physics.params import MassProperties, inertia_to_theta
from massprops_env.core.physics.safer import ROTATION_AXES
from massprops_env.core.world.calibration import jet_geometry
from massprops_env.core.world.errors import (
    EpisodeErrors,
    draw_errors,
    quantize,
    true_jet_vectors,
)
from massprops_env.core.world.population import CrewPopulation


@dataclass(frozen=True, eq=False)
class StepOutput:
    """What a step (or reset) of B bodies gives: arrays with leading axis B (the info comes
    from `EpisodeBatch.info` or `EpisodeBatch.info_one`)."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


class EpisodeBatch:
    """The state of B episodes and the step that advances them.

    The state lives in the kernel's named groups (`BodyState` ``body``, the estimator's
    ``estimator.state``, `Estimates` ``estimates``, `InformationState` ``information``,
    `TruthState` ``truth``, `RecordState` ``record``; see `state`), built once
    here; the attributes below name their arrays for the Python side.

    With ``params.rate_shield`` the engine holds a `shield.RateShield` (``shield``) over the
    configured plants (``params.plant``'s `PlantEnvelope`, built once here). Before every
    step it masks, from each simulated body's |H| = |I w| and |w| (``inertia``, ``w_true``),
    the commands that could take any of those plants past the rate limit; a body whose action
    is masked flies a coast instead, and ``shielded`` (B,) says which did in the last step.

    ``episode_cost`` (B,) is each episode's cost so far: the sum of its steps' ``cost`` (the
    info's, `info.INFO_SCALARS`). Passing the rate limit ends an episode, so that sum is the
    last step's cost, read from its flags rather than kept.

    Args:
        params: what the episodes are (validated).
        batch: number of bodies B.
        parallel_min_batch: batches at least this large are stepped on all threads
            (`kernel.step_parallel`), smaller ones on the caller's (`kernel.step_serial`);
            the attribute of that name may be changed between steps.
    """

    def __init__(
        self, params: EpisodeParams, batch: int, parallel_min_batch: int = PARALLEL_STEP_MIN_BATCH
    ):
        self.params = params
        self.batch = int(batch)
        self.parallel_min_batch = int(parallel_min_batch)
        self._settings(params)
        self._build_groups(params, self.batch)
        self._build_episode_side(params, self.batch)
        self._bind()
        self._name_arrays()

    def _settings(self, params: EpisodeParams) -> None:
        """What the episodes share: the model, the action table, the estimator and the
        plants."""
        self.model = params.model
        self.gyro = self.model.gyro
        self.table = build_action_table(params.action_mode, self.model)
        self.spec = params.estimator
        self.distribution = params.plants
        self.population = params.population
        self.plant_list = params.plant_list
        self.samples_per_step = params.samples_per_step
        self.rate_limit = params.rate_limit
        self.obs_size = len(observation_names(params))
        self.units = posterior_units(params, self.table)
        self._info_present = present_info_scalars(params)
        self._axis_jets = np.array([2 if a in ROTATION_AXES else 1 for a in AXES])
        self._jet_positions = np.array([jet.position for jet in self.model.jets])
        self._jet_directions = np.array([jet.direction for jet in self.model.jets])

    def _build_groups(self, params: EpisodeParams, b: int) -> None:
        """The kernel's groups of B = ``b`` bodies (`state.KernelGroups`), all at rest."""
        self.consts = step_consts(params)
        self.tables = step_tables(params, self.table, posterior_tables(self.units, params))
        self.body = body_state(params, b)
        self.estimator = EstimatorBatch(self.spec, b, self.gyro.dt, np.zeros((b, 3)))
        self.estimates = initial_estimates(self.spec, b)
        self.information = information_state(params, b, self.units)
        self.truth = truth_state(params, b, self.table.n_actions)
        self.record = record_state(params, b)
        self.out = step_outputs(params, b, self.obs_size)
        self.fired = self.out.fired  # jets fired in the last step
        # Last step's [rate limit exceeded, time up, firing refused, jet-select dropped part].
        self.flags = self.out.flags
        self.samples = self.out.samples  # the last interval's gyro samples

    def _build_episode_side(self, params: EpisodeParams, b: int) -> None:
        """What the Python side keeps per body: the first gyro samples, the drawn errors, and
        the rate shield over the configured plants with which bodies it coasted last step."""
        self.initial_sample = np.zeros((b, 3))
        self.errors: list[EpisodeErrors | None] = [None] * b
        self.shield = None
        if params.rate_shield:
            self.shield = RateShield.build(
                self.model,
                self.table,
                self.plant_envelope(),
                params.errors,
                params.rate_limit,
                params.decision_interval,
                params.episode_duration,
            )
        self.shielded = np.zeros(b, dtype=bool)
        self._shield_cache: np.ndarray | None = None  # every body's mask until a step or reset
        self._everyone = np.arange(b)

    def _name_arrays(self) -> None:
        """The groups' arrays by name (the same arrays)."""
        self.theta_scale = self.tables.theta_scale
        (
            self.inertia,
            self.inertia_inv,
            self.com,
            self.theta_true,
            self.noise,
            self.w_true,
            self.steps,
            self.jet_seconds,
            self.peak_rate,
            self.score,
            self.rates_obs,
        ) = self.body
        self.theta_hat, self.theta_sd, self.sv, self.cond, self.status, self.eps = self.estimates
        self.sens_momentum, self.sens, self.fisher, self.crlb = self.information[:4]
        self.true_moment, self.true_force, self.gyro_matrix, self.torque = self.truth

    def _bind(self) -> None:
        """(Re)build the compiled `EngineState` from the groups (after replacing one)."""
        groups = self.kernel_groups()
        self.state = EngineState(groups, kernel.new_step_work(groups))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["state"]  # the compiled struct does not pickle; its groups do
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    # ------------------------------------------------------------------ reset
    def draw_plant(self, rng: np.random.Generator, plant=None) -> tuple[np.ndarray, np.ndarray]:
        """(inertia, c.m.) of a new episode's plant: ``plant`` if given ("nominal",
        "randomized", "population", "list" or a MassProperties), else the params' choice.
        A draw takes its numbers from ``rng`` only: "randomized" and "population" draw the
        plant, "list" one index (uniform); "nominal" and a MassProperties draw nothing."""
        plant = self.params.plant if plant is None else plant
        if isinstance(plant, MassProperties):
            return plant.inertia, plant.com
        if plant == "nominal":
            return self.model.nominal.inertia, self.model.nominal.com
        if plant == "randomized":
            return self.distribution.sample_arrays(rng)
        if plant == "population":
            return self._crew_population().sample_arrays(rng)
        if plant == "list" and self.plant_list:
            chosen = self.plant_list[int(rng.integers(len(self.plant_list)))]
            return chosen.inertia, chosen.com
        raise ValueError(
            "plant must be 'nominal', 'randomized', 'population', 'list' (with a plant list) "
            f"or a MassProperties, got {plant!r}"
        )

    def _crew_population(self) -> CrewPopulation:
        if self.population is None:
            raise ValueError(
                'plant="population": these episodes have no crew population (EpisodeParams'
                ".population)"
            )
        return self.population

    def plant_envelope(self, plant=None) -> PlantEnvelope:
        """What the rate shield knows of a plant choice (``plant`` as in `draw_plant`; the
        params' by default): its `PlantEnvelope`. ValueError naming it if its plants are not
        provably positive definite."""
        plant = self.params.plant if plant is None else plant
        if isinstance(plant, MassProperties):
            return PlantEnvelope.from_plants([plant], name="reset plant")
        if plant == "nominal":
            return PlantEnvelope.from_plants([self.model.nominal], name="nominal plant")
        if plant == "randomized":
            return PlantEnvelope.from_distribution(self.distribution, name="randomized plants")
        if plant == "population":
            return PlantEnvelope.from_population(self._crew_population(), name="crew population")
        if plant == "list" and self.plant_list:
            return PlantEnvelope.from_plants(self.plant_list, name="plant list")
        raise ValueError(
            "plant must be 'nominal', 'randomized', 'population', 'list' (with a plant list) "
            f"or a MassProperties, got {plant!r}"
        )

    def _check_shielded_plant(self, plant) -> None:
        """With the shield on, a plant asked for at reset must be one its guarantee covers."""
        if (
            self.shield is None
            or plant is None
            or (isinstance(plant, str) and plant == self.params.plant)
        ):
            return
        if not self.shield.envelope.covers(self.plant_envelope(plant)):
            envelope = self.shield.envelope
            name = plant if isinstance(plant, str) else "a MassProperties"
            raise ValueError(
                f"reset plant {name!r} is outside the rate shield's plants ({envelope.name}: "
                f"smallest principal moment >= {envelope.lambda_min:.6g} kg m^2, c.m. in "
                f"{envelope.com_lo.tolist()} .. {envelope.com_hi.tolist()} m), so the shield "
                "could not guarantee the rate limit for it; configure the shield over it"
            )

    def reset(
        self, index: Sequence[int], rngs: Sequence[np.random.Generator], plants=None
    ) -> StepOutput:
        """Start new episodes for the bodies ``index``, each drawing from its own ``rngs[i]``.

        Draw order per body (a seed reproduces it): the plant, then the gyro's first sample,
        then the gyro noise of the whole episode, then (only if any is on) the true plant's
        errors (`errors.draw_errors`).
        """
        index = np.asarray(index, dtype=np.int64)
        plants = [None] * index.size if plants is None else list(plants)
        if len(plants) != index.size:
            raise ValueError(
                f"reset needs one plant (or None) per body: {len(plants)} for {index.size} bodies"
            )
        if self.shield is not None:
            checked: list = []
            for plant in plants:
                if not any(plant is c for c in checked):
                    self._check_shielded_plant(plant)
                    checked.append(plant)
        initial = np.zeros((index.size, 3))
        self._shield_cache = None
        for i, b in enumerate(index):
            self.inertia[b], self.com[b] = self.draw_plant(rngs[i], plants[i])
            initial[i] = gyro_noise(rngs[i], (3,), self.gyro)
            self.noise[b] = gyro_noise(rngs[i], self.noise.shape[1:], self.gyro)
            if self.params.errors.any:
                initial[i] = self._apply_errors(b, rngs[i], initial[i])
        self.inertia_inv[index] = np.linalg.inv(self.inertia[index])
        self.theta_true[index, :6] = inertia_to_theta(self.inertia[index])
        if self.spec.estimate_com:
            self.theta_true[index, 6:] = self.com[index]
        if self.params.posterior:
            self._posterior_constants(index)
        self.initial_sample[index] = initial
        obs = np.empty((index.size, self.obs_size), dtype=np.float32)
        restart_bodies(self.state, index, initial, obs)
        self.fired[index] = 0
        self.flags[index] = False
        self.shielded[index] = False
        zeros = np.zeros(index.size)
        return StepOutput(obs, zeros, zeros.astype(bool), zeros.astype(bool))

    def _posterior_constants(self, index: np.ndarray) -> None:
        """The new episodes' constants of the posterior bound: each response unit's W at the
        body's true c.m. (`running_posterior.unit_factors`), and each jet set's true moment
        about the true c.m. and force (the drawn jets', else the nominal ones)."""
        units, information = self.units, self.information
        geometry = jet_geometry(self.model)
        for b in index:
            com = self.com[b]
            information.unit_factor[b] = unit_factors(
                self.params.priors, geometry, com, units.unit_jets
            )
            errors = self.errors[b]
            if errors is not None and self.params.errors.jets:
                moments, forces = true_jet_vectors(self._jet_positions, self.model.thrust, errors)
            else:
                forces = geometry.forces
                moments = np.cross(geometry.positions, forces)
            information.set_moment[b], information.set_force[b] = set_vectors(
                units, moments, forces, com
            )

    def _apply_errors(self, b: int, rng: np.random.Generator, initial: np.ndarray) -> np.ndarray:
        """Draw body ``b``'s errors into its true jets, gyro and torque; its first gyro
        sample (taken at rest, so only bias, noise and rounding) with them."""
        errors = draw_errors(self.params.errors, rng, self._jet_directions)
        self.errors[b] = errors
        if self.params.errors.jets:
            jet_moments, jet_forces = true_jet_vectors(
                self._jet_positions, self.model.thrust, errors
            )
            self.true_moment[b], self.true_force[b] = self.table.true_vectors(
                jet_moments, jet_forces
            )
        self.gyro_matrix[b] = errors.gyro_matrix
        self.torque[b] = errors.torque
        self.noise[b] += errors.gyro_bias
        return quantize(initial + errors.gyro_bias, errors.quantization)

    # ------------------------------------------------------------------ step
    def step(self, actions, hold: np.ndarray | None = None) -> StepOutput:
        """Advance all B bodies by one decision interval under ``actions`` (B,) or (B, 6).

        ``hold``: indices of bodies that keep their state (a NEXT_STEP autoreset's reset
        step); their outputs are then meaningless. The step's info is then `info` (batched,
        or one body's).

        With the rate shield, a body whose action the shield masks (`shield_masks`) flies a
        coast instead (``shielded``).
        """
        rows = self.table.flat_index(actions)
        if self.shield is not None:
            allowed = self.shield.allows(self.shield_masks(), actions)
            np.logical_not(allowed, out=self.shielded)
            rows = np.where(allowed, rows, COAST_ROW)
        b = self.batch
        held = None
        if hold is not None and len(hold):
            # Every per-body array the kernel may write, saved for the held rows (the kernel
            # steps all B bodies; one that is held is simply put back afterwards).
            held = [(a, a[hold].copy()) for a in self._state_arrays()]
        self._shield_cache = None
        if b >= self.parallel_min_batch:
            kernel.step_parallel(self.state, rows, min(b, CHUNKS_PER_THREAD * get_num_threads()))
        else:
            kernel.step_serial(self.state, rows)
        self.flags[:, FLAG_DROPPED] = self.table.rule_dropped[rows]
        if held is not None:
            for array, saved in held:
                array[hold] = saved
            self.shielded[hold] = False
        return StepOutput(
            self.out.obs.copy(),
            self.out.reward.copy(),
            self.flags[:, 0].copy(),
            self.flags[:, 1].copy(),
        )

    @property
    def episode_cost(self) -> np.ndarray:
        """Each episode's cost so far (B,): 1 if its last step passed the rate limit, which
        ended it, else 0 (a reset or held body's flags are clear)."""
        return self.flags[:, FLAG_RATE_LIMIT].astype(float)

    def kernel_groups(self) -> KernelGroups:
        """The groups the compiled step takes (`kernel.step_chunk`): the `state.KernelGroups`
        of this batch, the same as `state`'s."""
        return KernelGroups(
            self.consts,
            self.tables,
            self.body,
            self.estimator.state,
            self.estimates,
            self.information,
            self.truth,
            self.record,
            self.out,
        )

    def _state_arrays(self) -> list[np.ndarray]:
        """Every per-body array a step writes."""
        groups = (self.body, self.estimator.state, self.estimates, self.information, self.record)
        arrays = [a for group in groups for a in group if per_body(a, self.batch)]
        return [*arrays, *self.out]

    def jets_allowed(self, index=None) -> np.ndarray:
        """Jets the remaining propellant allows for one interval, 0-4, of the bodies
        ``index`` (all by default) (n,)."""
        index = self._everyone if index is None else np.asarray(index, dtype=np.int64)
        return jets_allowed_of(self.state, np.atleast_1d(index))

    def action_masks(self, index=None) -> np.ndarray:
        """Valid actions given the propellant left and, with the rate shield, the shield's
        mask too (both must allow an action): (n, 13) for discrete, (n, 18) for
        multidiscrete (per-axis masks concatenated, the form sb3_contrib.MaskablePPO takes),
        of the bodies ``index`` (all by default)."""
        return self._masks(self.jets_allowed(index), index)

    def _masks(self, allowed: np.ndarray, index) -> np.ndarray:
        """`action_masks` of the bodies ``index`` (None: all) whose propellant allows
        ``allowed`` (n,) jets."""
        if self.table.mode == "discrete":
            mask = self.table.requested_jets[None, :] <= allowed[:, None]
        else:
            ok = self._axis_jets[None, :] <= allowed[:, None]
            mask = np.stack([np.ones_like(ok), ok, ok], axis=-1).reshape(allowed.size, 18)
        if self.shield is not None:
            mask &= self.shield_masks(index)
        return mask

    def shield_masks(self, index=None) -> np.ndarray:
        """The rate shield's mask alone before the next interval, of the bodies ``index``
        (all by default): (n, 13) or (n, 18) bool, from each body's |H| = |I w| (N m s), |w|
        (rad/s), the jets the propellant allows and the time left in its episode
        (`shield.RateShield.masks`). Computed for every body at once and kept until the
        next `step` or `reset` (the only calls that change the state it reads)."""
        if self.shield is None:
            raise ValueError("these episodes have no rate shield (params.rate_shield)")
        if self._shield_cache is None:
            w = self.w_true
            h_norm = np.linalg.norm(np.einsum("bij,bj->bi", self.inertia, w), axis=1)
            steps_left = np.maximum(self.params.max_steps - self.steps, 0)
            self._shield_cache = self.shield.masks(
                h_norm,
                np.linalg.norm(w, axis=1),
                self.jets_allowed(),
                steps_left * self.params.decision_interval,
            )
        if index is None:
            return self._shield_cache.copy()
        return self._shield_cache[np.atleast_1d(np.asarray(index, dtype=np.int64))]

    def actions_allowed(self, candidates, index=None) -> np.ndarray:
        """Whether the propellant and the rate shield (if on) allow each of C candidate
        actions ((C,) discrete, (C, 6) multidiscrete) for the bodies ``index`` (all by
        default): (n, C) bool (a multidiscrete action is allowed if each axis's choice is)."""
        mask = self.action_masks(index)
        if self.table.mode == "discrete":
            return mask[:, np.asarray(candidates, dtype=np.int64).reshape(-1)]
        candidates = np.asarray(candidates, dtype=np.int64).reshape(-1, len(AXES))
        columns = 3 * np.arange(len(AXES))[None, :] + candidates  # (C, 6)
        return np.all(mask[:, columns], axis=2)

    def rank_deficient(self) -> np.ndarray:
        """Phi's numerical rank is below the parameter count (B,)."""
        return self.sv[:, -1] <= self.spec.rank_tol * self.sv[:, 0]

    def info(self, index) -> dict:
        """The last step's (or reset's) info: of the bodies ``index`` as batched fresh
        arrays, or of one body (an int ``index``) as Python scalars and fresh arrays (the
        single env's), from the one table of entries `info.INFO_SCALARS` (gathered by one
        compiled call) and the per-body arrays."""
        one = isinstance(index, (int, np.integer))
        at = np.array([index], dtype=np.int64) if one else np.asarray(index, dtype=np.int64)
        values = np.empty((at.size, N_INFO_SCALARS))
        info_scalars(self.state, at, values)
        mask = self._masks(values[:, INFO_JETS_ALLOWED].astype(np.int64), at)
        info = scalar_info(values, self._info_present, one)
        if one:
            b = int(index)
            arrays = (self.theta_hat[b].copy(), self.theta_sd[b].copy(), self.theta_true[b].copy())
            mask = mask[0]
        else:
            arrays = (self.theta_hat[at], self.theta_sd[at], self.theta_true[at])
        info["theta_hat"], info["theta_sd"], info["theta_true"] = arrays
        # The earlier names of the same arrays, kept for one minor version.
        info["estimate"], info["estimate_sd"], info["true_theta"] = arrays
        info["action_mask"] = mask
        if self.shield is not None:
            info["shielded"] = bool(self.shielded[at[0]]) if one else self.shielded[at]
        if self.params.posterior:
            figures, rank = self.information.posterior[at], self.information.posterior_rank[at]
            info.update(posterior_info(figures, rank, self.spec.estimate_com, one))
        return info

    def info_one(self, b: int) -> dict:
        """Body ``b``'s `info` (Python scalars and fresh arrays)."""
        return self.info(int(b))

    def recording(self, b: int) -> EpisodeRecording:
        """Body ``b``'s episode so far: its gyro samples, commands and true plant (the
        params must keep the record)."""
        if not self.params.record_episode:
            raise ValueError("this engine keeps no record of its episodes (params.record_episode)")
        steps = int(self.steps[b])
        k = self.samples_per_step
        measured = np.concatenate(
            [self.initial_sample[b][None], self.record.samples[b, :steps].reshape(-1, 3)]
        )
        commands = np.repeat(self.record.commands[b, :steps], k, axis=0)  # per sample
        true = np.repeat(self.record.true_commands[b, :steps], k, axis=0)
        return EpisodeRecording(
            measured=measured,
            moment_origin=commands[:, 0].copy(),
            force=commands[:, 1].copy(),
            inertia=self.inertia[b].copy(),
            com=self.com[b].copy(),
            dt=self.gyro.dt,
            noise_sd=self.gyro.noise_sd,
            n_substeps=self.params.n_substeps,
            estimate_com=self.spec.estimate_com,
            true_moment_origin=true[:, 0].copy(),
            true_force=true[:, 1].copy(),
            errors=self.errors[b],
        )
