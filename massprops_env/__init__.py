"""massprops_env: SAFER mass-property estimation as Gymnasium environments.

Importing the package registers one id per world of `massprops_env.worlds` (the docs'
environment table):

- ``MassProps/SaferInertia-v0`` (inertia, c.m. known) and ``MassProps/SaferMassProps-v0``
  (inertia and c.m.): the paper's ideal world;
- ``MassProps/SaferInertiaCrew-v0`` and ``MassProps/SaferMassPropsCrew-v0``: the crew
  population, the rate shield on, the Cramér–Rao reward;
- ``MassProps/SaferInertiaFlight-v0`` and ``MassProps/SaferMassPropsFlight-v0``: the real
  jetpack's errors, the posterior reward.

``gym.make("massprops_env:<id>")`` imports the package on its own. Registration is cheap: the
numerical core loads when an env is made, and importing the package changes nothing else in
the process (no environment variable, no thread setting).
"""

from gymnasium.envs.registration import register, registry

from massprops_env.config import ENV_DEFAULTS, FULL_ENV_ID, INERTIA_ENV_ID

__version__ = "0.3.0"
__all__ = ["ENV_DEFAULTS", "FULL_ENV_ID", "INERTIA_ENV_ID", "__version__"]

for _env_id, _config in ENV_DEFAULTS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="massprops_env.env:SaferEnv",
            vector_entry_point="massprops_env.vector_env:SaferVectorEnv",
            max_episode_steps=_config.max_episode_steps,
            kwargs=_config.as_kwargs(),
        )
