"""PlumeTrackEnv: plume_sim's in-plume smoke tracking task as a ``gymnasium.Env``.

The physics, camera, mask, reward and episode ends are the Rust ``plume_sim::env::TrackingEnv``
(the same code the simulator node runs); this class only turns its bytes into numpy arrays.

Build and install (into the project's ``.venv``)::

    scripts/setup.sh        # or: VIRTUAL_ENV=$PWD/.venv .venv/bin/maturin develop --release \\
                            #         -m nodes/sim/python/Cargo.toml

Use::

    import gymnasium, plumetrack_sim
    env = gymnasium.make("PlumeTrack-v0", obs_size=64, frame_stack=2, scenarios=["UL", "UH"])
    obs, info = env.reset(seed=7)       # obs: uint8 (frame_stack, obs_size, obs_size), 0 or 255
    obs, reward, terminated, truncated, info = env.step(plumetrack_sim.ACTION_NAMES.index("left"))

or ``plumetrack_sim.PlumeTrackEnv(seed=0, render_mode=None, **options)`` directly.

- Options: any field of plume_sim's ``EnvParams`` (``plumetrack_sim.OPTION_NAMES``, defaults in
  ``plumetrack_sim.default_params()``): obs_size, render_side, frame_stack, noise, dt_s,
  forward_mps, lateral_mps, hard_factor, lateral_max_mps, vertical_mps, lost_forward_mps,
  lost_timeout_s, max_episode_s, min_height_m, min_area_fraction, mask_threshold_kgpm2, scenarios,
  randomise, randomise_wind, source_reached_m, outside_timeout_s, outside_threshold_kgpm2.
  ``noise`` is a dict of perception's errors given to the rendered mask (miss_prob,
  boundary_px_mean, boundary_px_sd, shift_px_sd, latency_s; all 0 by default). An unknown option (or noise key) raises ``TypeError``/``ValueError`` naming it; a bad
  value ``ValueError``.
- Actions (``Discrete(7)``, plume_msgs/ControllerAction numbering): 0 none, 1 up, 2 hard left,
  3 left, 4 right, 5 hard right, 6 down.
- Observation: the gimbal camera's dense-smoke mask rendered at ``render_side`` (320: perception's
  ``smoke/mask``), with ``noise`` applied, reduced to ``obs_size`` by ``plumetrack_sim.reduce_mask``
  (the DRL controller's own reduction of ``smoke/mask``); the newest of the stack last; while smoke
  is lost the last mask with smoke is kept. ``TrackingEnv.rendered_mask()`` gives the mask before
  its reduction.
- Reward: DESIGN §3's region table (``plumetrack_sim.reward(eh, ev, action)``), 0 while smoke is lost.
- Ends: terminated when smoke has been lost longer than ``lost_timeout_s`` (``info["end"] ==
  "smoke_lost"``), when ``outside_timeout_s`` > 0 and the vehicle has been outside the plume
  longer than that (``"outside_plume"``: the vertical column density at its position under
  ``outside_threshold_kgpm2``, the observer's test at one point; 0, the default, never) or the
  source is reached (``"source_reached"``); truncated at ``max_episode_s`` (``"time_limit"``).
  No TimeLimit wrapper is needed.
- info: eh, ev, cx, cy, area_px, segment_valid, smoke_visible, lost_s, inside_plume, outside_s,
  time_s, position (ENU m), scenario, end.
- ``render()``: the newest mask as a (obs_size, obs_size) uint8 array; with
  ``render_mode="rgb_array"`` as (obs_size, obs_size, 3).
- ``step`` releases the GIL, so several environments can be stepped from threads.
"""

from __future__ import annotations

import operator
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _native


class PlumeTrackEnv(gymnasium.Env):
    """The in-plume tracking task (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, seed: int = 0, **options: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._env = _native.TrackingEnv(seed=seed, **options)
        self.params: dict[str, Any] = self._env.params
        self._shape = tuple(self._env.observation_shape)
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.params["dt_s"]))}
        self.observation_space = spaces.Box(0, 255, self._shape, np.uint8)
        self.action_space = spaces.Discrete(_native.N_ACTIONS)
        self._obs = self._to_array(self._env.observation())

    def _to_array(self, b: bytes) -> np.ndarray:
        return np.frombuffer(b, dtype=np.uint8).reshape(self._shape).copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"PlumeTrackEnv.reset takes no options (got {sorted(options)}); pass them to the constructor")
        self._obs = self._to_array(self._env.reset(seed))
        return self._obs.copy(), self._env.info()

    def step(self, action):
        if isinstance(action, np.ndarray) and action.size == 1:
            action = action.item()
        # operator.index: ints and numpy integers; a float or a str raises TypeError.
        obs, reward, terminated, truncated, info = self._env.step(operator.index(action))
        self._obs = self._to_array(obs)
        return self._obs.copy(), float(reward), bool(terminated), bool(truncated), info

    def mask(self) -> np.ndarray:
        """The newest mask of the observation, (obs_size, obs_size) uint8, 0 or 255."""
        return self._obs[-1].copy()

    def render(self):
        m = self.mask()
        if self.render_mode == "rgb_array":
            return np.repeat(m[:, :, None], 3, axis=2)
        return m

    def __repr__(self) -> str:
        return f"<PlumeTrackEnv {self._env!r}>"
