"""A Gymnasium environment over the reference simulator, for learned following policies.

    pip install "followbench-core[rl]"        # gymnasium

    import gymnasium as gym
    import followbench.rl                     # registers "followbench/Follow-v0"

    env = gym.make("followbench/Follow-v0", scenario="corridor", scenario_params={"humans": 10})
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

One episode is one scenario instance: ``reset(seed=s)`` builds the scenario for seed ``s``
(the same world, crowd and sensor noise as ``fb run --seed s``); ``reset()`` without a
seed draws the next instance seed from the environment's ``np_random``. The episode
length is the benchmark protocol's N_max (``2 N_min`` with humans, ``N_min`` without;
``max_steps`` overrides it); a collision ends it (``terminated``) when the world stops on
collisions, as every bundled scenario does.

The agent sees what a planner sees (:class:`~followbench.types.Observation`), never the
ground truth, flattened into one ``float32`` vector (:data:`OBS_FIELDS`, in order):

* ``scan``: the LiDAR ranges divided by the maximum range (1 = no return), ``beams`` values;
* ``target``: visible (0/1), then the target's position (m, robot frame, / range) and
  velocity (m/s, robot frame, / the robot's v_max) as last seen, and the time since it was
  last seen (s / 10, at most 1); all zero before the first sighting;
* ``robot``: the executed v / v_max and w / w_max;
* ``follow``: the following distance (m / range), side following (0/1), left (+1) / right
  (-1) / adaptive (0).

Actions are in [-1, 1]^2 and map linearly onto the robot's limits: ``v`` onto
[v_min, v_max], ``w`` onto [-w_max, w_max]. The simulator still applies the acceleration
limits.

The reward is a shaping of the paper's criteria, not part of the benchmark (the benchmark
scores episodes with :mod:`followbench.metrics`, whatever trained the policy); pass
``reward_fn`` to use your own. :func:`follow_reward`: ``-w_dist |d - d_follow|`` (d the
robot-target centre distance), ``+w_visible`` while the target is visible and
``-w_visible`` while not, ``-w_collision`` on a collision.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from followbench.errors import FollowbenchError
from followbench.runner import episode_length, make_world
from followbench.sim.simulator import ReferenceSimulator
from followbench.types import FloatArray, Observation, StepResult, WorldSpec

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise FollowbenchError(
        "followbench.rl needs gymnasium: pip install 'followbench-core[rl]' (or pip install gymnasium)"
    ) from exc

__all__ = ["ENV_ID", "OBS_FIELDS", "FollowEnv", "RewardFn", "follow_reward"]

ENV_ID = "followbench/Follow-v0"

#: (name, width) of the observation vector's fields, in order; ``scan`` has one value per beam.
OBS_FIELDS: tuple[tuple[str, int], ...] = (("scan", -1), ("target", 6), ("robot", 2), ("follow", 3))

#: ``reward_fn(env, previous, result) -> float``: previous and new simulator step results.
RewardFn = Callable[["FollowEnv", StepResult, StepResult], float]

ObsArray = npt.NDArray[np.float32]

_SEEN_SCALE_S = 10.0
_FAR = 1e3  # observation bound of the unbounded fields


def follow_reward(
    env: FollowEnv,
    previous: StepResult,
    result: StepResult,
    *,
    w_dist: float = 0.1,
    w_visible: float = 0.05,
    w_collision: float = 10.0,
) -> float:
    """Default shaping: stay at the following distance, keep the target in sight, never collide."""
    st = result.state
    d = math.hypot(st.target.x - st.robot.x, st.target.y - st.robot.y)
    r = -w_dist * abs(d - env.world.follow.distance_m)
    r += w_visible if st.target_visible else -w_visible
    if st.collisions:
        r -= w_collision
    return r


class FollowEnv(gym.Env[ObsArray, ObsArray]):
    """One registered scenario as a Gymnasium environment (see the module docstring).

    ``scenario``/``scenario_params``: a registered scenario and its parameters (validated as
    by ``fb run``); ``max_steps``: the episode length (default: the protocol's N_max);
    ``reward_fn``: see :data:`RewardFn`; ``render_mode``: ``"rgb_array"`` for
    :meth:`render` frames (matplotlib, slow: for videos, not training).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "corridor",
        scenario_params: Mapping[str, Any] | None = None,
        *,
        max_steps: int | None = None,
        reward_fn: RewardFn | None = None,
        render_mode: str | None = None,
        simulator: Any = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise FollowbenchError(f"render_mode {render_mode!r} is not supported (choose from: rgb_array)")
        if max_steps is not None and max_steps < 1:
            raise FollowbenchError(f"max_steps must be >= 1, got {max_steps}")
        self.scenario = scenario
        self.scenario_params = dict(scenario_params or {})
        self.max_steps = max_steps
        self.reward_fn: RewardFn = reward_fn or follow_reward
        self.render_mode = render_mode
        self.sim = simulator if simulator is not None else ReferenceSimulator()
        # seed 0's instance fixes the spaces (beam count and robot limits do not depend on the seed)
        self.world: WorldSpec = make_world(scenario, self.scenario_params, 0).obj
        rs, beams = self.world.robot, self.world.lidar.beams
        self._v_lo, self._v_hi, self._w_max = rs.v_min_mps, rs.v_max_mps, rs.w_max_radps
        self._beams = int(beams)
        n = self._beams + sum(w for _, w in OBS_FIELDS if w > 0)
        # bounds: [0, 1] for the scan, flags and the time since seen; +-_FAR for the target's
        # last-seen position and velocity (not bounded by the sensor once it is out of sight)
        lo, hi = np.full(n, -_FAR, np.float32), np.full(n, _FAR, np.float32)
        b = self._beams
        lo[: b + 1] = 0.0
        hi[: b + 1] = 1.0
        lo[b + 5], hi[b + 5] = 0.0, 1.0
        lo[b + 6 : b + 8], hi[b + 6 : b + 8] = (min(-1.0, rs.v_min_mps / rs.v_max_mps), -1.0), (1.0, 1.0)
        lo[b + 8 :], hi[b + 8 :] = (0.0, 0.0, -1.0), (_FAR, 1.0, 1.0)
        self._n_obs = n
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._last: StepResult | None = None
        self._k = 0
        self._limit = 0
        self._seen: tuple[float, ...] | None = None  # target (x, y, vx, vy) world frame, t_s when last seen
        self.episode_seed: int | None = None

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsArray, dict]:
        super().reset(seed=seed)
        ep = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.episode_seed = ep
        self.world = make_world(self.scenario, self.scenario_params, ep).obj
        self._limit = episode_length(self.world, ep, self.max_steps)[0]
        self._k = 0
        self._seen = None
        self._last = self.sim.reset(self.world, ep)
        return self._observe(self._last.observation), self._info(self._last)

    def step(self, action: Any) -> tuple[ObsArray, float, bool, bool, dict]:
        if self._last is None:
            raise FollowbenchError("FollowEnv.step() called before reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise FollowbenchError(f"action must be 2 finite numbers in [-1, 1], got {action!r}")
        v, w = self.command(a)
        prev = self._last
        res = self.sim.step(v, w)
        self._last = res
        self._k += 1
        reward = float(self.reward_fn(self, prev, res))
        terminated = bool(res.state.collisions) and self.world.stop_on_collision
        truncated = not terminated and self._k >= self._limit
        return self._observe(res.observation), reward, terminated, truncated, self._info(res)

    def render(self) -> Any:
        if self.render_mode != "rgb_array" or self._last is None:
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from followbench.sim.render import draw_world

        x0, y0, x1, y1 = self.world.bounds
        h = min(max(8.0 * (y1 - y0) / max(x1 - x0, 1e-9), 2.5), 8.0)
        fig = Figure(figsize=(9.0, h + 0.6), dpi=80)  # no pyplot: no global figure state
        canvas = FigureCanvasAgg(fig)
        draw_world(fig.add_subplot(), self.world, state=self._last.state, scan=self._last.observation.scan)
        fig.tight_layout()
        canvas.draw()
        frame = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
        return frame

    # ------------------------------------------------------------------ helpers

    def command(self, action: FloatArray) -> tuple[float, float]:
        """The (v m/s, w rad/s) an action in [-1, 1]^2 stands for (clipped into the box)."""
        av, aw = (min(max(float(x), -1.0), 1.0) for x in action)
        return self._v_lo + 0.5 * (av + 1.0) * (self._v_hi - self._v_lo), aw * self._w_max

    def _observe(self, obs: Observation) -> ObsArray:
        rng_m = obs.scan.range_max_m
        rb, rs = obs.robot, self.world.robot
        out = np.zeros(self._n_obs, dtype=np.float32)
        b = self._beams
        out[:b] = np.minimum(np.asarray(obs.scan.ranges, float), rng_m) / rng_m
        tg = obs.target
        if tg is not None:
            self._seen = (tg.x, tg.y, tg.vx, tg.vy, obs.t_s)
        if self._seen is not None:
            x, y, vx, vy, t_seen = self._seen
            c, s = math.cos(rb.theta), math.sin(rb.theta)
            dx, dy = x - rb.x, y - rb.y
            out[b : b + 6] = (
                1.0 if tg is not None else 0.0,
                (c * dx + s * dy) / rng_m,
                (-s * dx + c * dy) / rng_m,
                (c * vx + s * vy) / rs.v_max_mps,
                (-s * vx + c * vy) / rs.v_max_mps,
                min((obs.t_s - t_seen) / _SEEN_SCALE_S, 1.0),
            )
        out[b + 6 : b + 8] = (rb.v / rs.v_max_mps, rb.w / rs.w_max_radps)
        f = obs.follow
        out[b + 8 : b + 11] = (
            f.distance_m / rng_m,
            1.0 if f.mode == "side" else 0.0,
            {"left": 1.0, "right": -1.0}.get(f.side, 0.0),
        )
        return out

    def _info(self, res: StepResult) -> dict[str, Any]:
        st = res.state
        return {
            "episode_seed": self.episode_seed,
            "step": st.step,
            "target_visible": st.target_visible,
            "distance_m": math.hypot(st.target.x - st.robot.x, st.target.y - st.robot.y),
            "collisions": tuple(c.kind for c in st.collisions),
            "max_steps": self._limit,
        }


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="followbench.rl:FollowEnv")
