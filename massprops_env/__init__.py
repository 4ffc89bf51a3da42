"""massprops_env: SAFER mass-property estimation as Gymnasium environments.

Importing the package registers ``MassProps/SaferInertia-v0`` (inertia, c.m. known) and
``MassProps/SaferMassProps-v0`` (inertia and c.m.); ``gym.make("massprops_env:<id>")`` imports
it on its own. Registration is cheap: the numerical core loads when an env is made.
"""

import os

# numba's OpenMP workers spin after every parallel step by default, which starves whatever runs
# next on this 2-core machine (PPO's update, a second process): let them sleep instead. Set
# before numba starts its threads; an explicit OMP_WAIT_POLICY in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from gymnasium.envs.registration import register, registry

from massprops_env.config import ENV_DEFAULTS, FULL_ENV_ID, INERTIA_ENV_ID

__all__ = ["ENV_DEFAULTS", "FULL_ENV_ID", "INERTIA_ENV_ID"]

for _env_id, _config in ENV_DEFAULTS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="massprops_env.env:SaferEnv",
            vector_entry_point="massprops_env.vector_env:SaferVectorEnv",
            max_episode_steps=_config.max_episode_steps,
            kwargs=_config.as_kwargs(),
        )
