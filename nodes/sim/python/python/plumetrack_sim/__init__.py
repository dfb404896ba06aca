"""plumetrack_sim: plume_sim's in-plume smoke tracking task for Python.

``PlumeTrackEnv`` (a ``gymnasium.Env``, registered as ``"PlumeTrack-v0"`` when gymnasium is
installed) wraps the Rust ``plume_sim::env::TrackingEnv`` in ``_native``; see ``plumetrack_sim.env``
for the observation, actions, reward and ends. Built by ``scripts/setup.sh`` (maturin).

    import gymnasium, plumetrack_sim
    env = gymnasium.make("PlumeTrack-v0", obs_size=64, scenarios=["S"])
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(0)

``reward(eh, ev, action)`` is the reward table; ``ACTION_NAMES``, ``SCENARIOS``, ``OPTION_NAMES``
and ``default_params()`` describe the actions, wind scenarios and constructor options.
"""

from ._native import (
    ACTION_NAMES,
    N_ACTIONS,
    OPTION_NAMES,
    SCENARIOS,
    TrackingEnv,
    default_params,
    reduce_mask,
    reward,
)

__all__ = ["ACTION_NAMES", "N_ACTIONS", "OPTION_NAMES", "SCENARIOS", "TrackingEnv", "default_params", "reduce_mask", "reward", "ENV_ID"]

#: The gymnasium id of PlumeTrackEnv.
ENV_ID = "PlumeTrack-v0"

try:
    import gymnasium
except ImportError:  # the native class works without gymnasium
    gymnasium = None

if gymnasium is not None:
    from .env import PlumeTrackEnv

    __all__.append("PlumeTrackEnv")
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="plumetrack_sim.env:PlumeTrackEnv")
