"""A Gymnasium environment on the simulated Grizzly (``pip install ./python[gym]``).

:class:`GrizzlyPathEnv` (registered as ``fastslow/GrizzlyPath-v0``) lets RL and safe-RL baselines
drive the same simulated robot, course, disturbance and noise as fastslow's controller:

- **observation** (``float32``, shape (8,)): the *measured* state ``[x, y, θ, v, ω]`` (the
  localisation and odometry noise of the simulator; the true state is never observed), then the
  path errors of the measured pose ``e_c`` (m, left positive) and ``e_heading`` (rad), and the
  progress ``d / L`` along the path (0 at the start, 1 at the end);
- **action** (``float32``, shape (2,)): the commands ``[v_cmd, ω_cmd]`` within the actuator
  limits (``|v_cmd| ≤ 3`` m/s, ``|ω_cmd| ≤ 1.5`` rad/s by default); the plant also applies its
  rate limits (2.5 m/s², 5 rad/s²), so the applied command can differ (``info['applied']``);
- **reward**: the negative tracking cost of the MPC's stage cost (19) on the true errors after
  the step, ``−½(w_c e_c² + w_h e_heading² + w_s (v − v_ref)²)`` with the paper's weights
  (200, 200, 2) by default and ``v_ref`` the desired speed capped so the turn-rate reference
  stays below 90 % of ``ω_max`` (as the MPC does); leaving the track (``|e_c| > off_track``)
  terminates the episode with ``−off_track_penalty``;
- **constraint**: ``info['constraint_violation']`` is ``|e_c| > e_c_max`` (true error, 2 m by
  default) and ``info['cost']`` is the same as 0.0/1.0, the convention of safe-RL libraries;
- **episode**: ends (``terminated``) at the end of the course or off the track; truncated after
  ``max_steps`` steps;
- **seeding**: ``reset(seed=s)`` seeds the environment's generator, which draws the simulator's
  seed: the same seed gives the same episode for the same actions.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional, Tuple, Union

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "fastslow.gym needs gymnasium: pip install ./python[gym] (or pip install gymnasium)"
    ) from e

from . import Simulator

__all__ = ["GrizzlyPathEnv"]

ENV_ID = "fastslow/GrizzlyPath-v0"


class GrizzlyPathEnv(gymnasium.Env):
    """Path following with the simulated Grizzly (see the module docs for the spaces, reward
    and constraint).

    Args:
        course: ``circle``, ``fig4`` or ``offroad``.
        config: the simulator's configuration (a configuration name or a dict of plant keys,
            as :class:`fastslow.Simulator`), e.g. the paper's ice patch:
            ``{'disturbance': {'from_vertex': 100, 'omega_factor': 0.5}}``.
        desired_speed: speed reference (m/s).
        e_c_max: the contouring constraint (m).
        off_track: lateral error (m) that ends the episode.
        off_track_penalty: reward given when leaving the track.
        max_steps: steps before truncation (0.1 s each).
        weights: ``(w_c, w_h, w_s)`` of the tracking cost.
        render_mode: only ``None`` (no rendering).
    """

    metadata: Dict[str, Any] = {"render_modes": [], "render_fps": 10}

    def __init__(
        self,
        course: str = "circle",
        config: Union[None, str, Mapping[str, Any]] = None,
        desired_speed: float = 2.0,
        e_c_max: float = 2.0,
        off_track: float = 5.0,
        off_track_penalty: float = 1000.0,
        max_steps: int = 1000,
        weights: Tuple[float, float, float] = (200.0, 200.0, 2.0),
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("GrizzlyPathEnv has no render modes (render_mode must be None)")
        if not (desired_speed > 0 and e_c_max > 0 and off_track > 0 and max_steps > 0):
            raise ValueError("desired_speed, e_c_max, off_track and max_steps must be positive")
        self.render_mode = None
        self._sim = Simulator(course, config, seed=0)
        lim = self._sim.limits
        self._omega_max = lim["omega_max"]
        self.action_space = spaces.Box(
            low=np.array([-lim["v_max"], -lim["omega_max"]], dtype=np.float32),
            high=np.array([lim["v_max"], lim["omega_max"]], dtype=np.float32),
            dtype=np.float32,
        )
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(8,), dtype=np.float32
        )
        self.desired_speed = float(desired_speed)
        self.e_c_max = float(e_c_max)
        self.off_track = float(off_track)
        self.off_track_penalty = float(off_track_penalty)
        self.max_steps = int(max_steps)
        self.weights = tuple(float(w) for w in weights)
        self._steps = 0

    @property
    def simulator(self) -> Simulator:
        """The underlying simulator (true state, lateral error, ... for analysis)."""
        return self._sim

    def _obs(self) -> np.ndarray:
        m = self._sim.measurement
        e = self._sim.path_errors(measured=True)
        frac = e["d"] / self._sim.path_length
        return np.array([*m, e["e_c"], e["e_heading"], frac], dtype=np.float32)

    def _v_ref(self, d: float) -> float:
        kappa = abs(self._sim.path_point(d)["curvature"])
        if kappa > 1e-9:
            return min(self.desired_speed, 0.9 * self._omega_max / kappa)
        return self.desired_speed

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start a new episode at the start of the course, at rest."""
        super().reset(seed=seed)
        plant_seed = int(self.np_random.integers(0, 2**63 - 1))
        self._sim.reset(seed=plant_seed)
        self._steps = 0
        return self._obs(), {"plant_seed": plant_seed}

    def step(
        self, action: np.ndarray
    ) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Apply ``action = [v_cmd, ω_cmd]`` (clipped to the action space) for 0.1 s."""
        a = np.clip(
            np.asarray(action, dtype=np.float64).reshape(2),
            self.action_space.low,
            self.action_space.high,
        )
        info_step = self._sim.step(float(a[0]), float(a[1]))
        self._steps += 1
        e = self._sim.path_errors()
        v = float(self._sim.true_state[3])
        w_c, w_h, w_s = self.weights
        v_ref = self._v_ref(e["d"])
        tracking = 0.5 * (
            w_c * e["e_c"] ** 2 + w_h * e["e_heading"] ** 2 + w_s * (v - v_ref) ** 2
        )
        off = abs(e["e_c"]) > self.off_track
        finished = self._sim.finished
        reward = -self.off_track_penalty if off else -tracking
        violation = abs(e["e_c"]) > self.e_c_max
        info = {
            "e_c": e["e_c"],
            "e_heading": e["e_heading"],
            "progress": e["d"],
            "vertex": self._sim.vertex,
            "v_ref": v_ref,
            "tracking_cost": tracking,
            "constraint_violation": bool(violation),
            "cost": 1.0 if violation else 0.0,
            "applied": info_step["applied"],
            "finished": finished,
        }
        terminated = bool(finished or off)
        truncated = bool(self._steps >= self.max_steps and not terminated)
        if not math.isfinite(reward):  # pragma: no cover - the simulator keeps states finite
            reward = -self.off_track_penalty
        return self._obs(), float(reward), terminated, truncated, info


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="fastslow.gym:GrizzlyPathEnv")
