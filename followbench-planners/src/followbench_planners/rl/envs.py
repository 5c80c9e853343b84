"""Training environments of the value networks (need gymnasium: ``followbench-planners[train]``).

* :class:`AbstractFollowEnv`: the release's abstract follow task (MedlarTea/follow-bench,
  ``socialRPF/follow_ahead_reaction/training/nav_env_follow.py``, ``FollowTaskEnv``): a 10 m
  obstacle-free square, a target that steps 0.5 m per step and turns by 0, +-22.5 or
  +-45 deg at random, a robot that steps 0.5 or 1.0 m along one of 8 headings (16
  actions; relative to the target's heading with target-frame observations, which carry
  nothing else), 100 steps, starting near the desired pose; reward
  :func:`~followbench_planners.rl.task.follow_reward` of the pose after the robot's step.
* :class:`SimFollowEnv`: the follow task on followbench's own simulator through the
  Gymnasium environment ``followbench/Follow-v0`` (:mod:`followbench.rl`): the target
  walks a scenario's route (the target-trajectory scenarios by default), the robot takes
  the planner's 7 actions, each held for ``hold`` control steps (2 x 0.1 s = the tree's
  0.2 s), with the real acceleration limits, and a collision ends the episode with
  ``-collision_penalty``. Its observation and reward come from Follow-v0's observation
  vector alone (the target's position and velocity in the robot frame), i.e. from what a
  planner sees.

Both observe :func:`~followbench_planners.rl.task.value_features` (3 numbers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from followbench.errors import FollowbenchError
from followbench.types import FloatArray
from followbench_planners.rl.mcts import ROBOT_ACTIONS, TreeConfig, action_command
from followbench_planners.rl.task import desired_local_point, follow_reward, value_features

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise FollowbenchError(
        "training the rl planner's value networks needs gymnasium: pip install 'followbench-planners[train]'"
    ) from exc

__all__ = ["TRAJECTORY_SCENARIOS", "AbstractFollowEnv", "SimFollowEnv", "abstract_vec_env", "sim_state_from_obs"]

ObsArray = np.ndarray

TRAJECTORY_SCENARIOS: tuple[str, ...] = (
    "two-triangle",
    "two-square",
    "u-turn",
    "figure-eight",
    "l-turn-30",
    "l-turn-45",
    "l-turn-60",
    "back-and-forth",
)


class AbstractFollowEnv(gym.Env[ObsArray, np.int64]):
    """The release's abstract follow task (see the module docstring); ``value_input`` picks
    the observation (human_frame / world_frame)."""

    metadata: dict[str, Any] = {"render_modes": []}
    _HEADINGS = np.array([0.0, 7, 2, 3, 4, 5, 6, 1]) * (math.pi / 4)  # the release's action -> heading table
    _START_HEADINGS = np.arange(8) * (math.pi / 4)
    _HUMAN_TURNS = np.array([0.0, math.pi / 8, -math.pi / 8, math.pi / 4, -math.pi / 4])

    def __init__(
        self, mode: str = "back", distance_m: float = 1.5, *, value_input: str = "human_frame", max_steps: int = 100
    ) -> None:
        super().__init__()
        self.mode, self.distance_m, self.value_input = mode, float(distance_m), value_input
        self.max_steps = int(max_steps)
        self.world_m = 10.0
        self.init_min = max(0.5, self.distance_m - 0.5)
        self.init_max = self.distance_m + 1.0
        self.action_space = spaces.Discrete(16)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self._s = np.zeros(6)
        self._k = 0

    def _obs(self) -> ObsArray:
        return value_features(self._s, self.mode, self.distance_m, self.value_input).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsArray, dict]:
        super().reset(seed=seed)
        rng = self.np_random
        margin = self.init_max + 1.0 + 0.5
        lo, hi = margin, max(self.world_m - margin, margin + 1e-6)
        h = rng.uniform(lo, hi, size=2)
        dlon, dlat = desired_local_point(self.mode, self.distance_m)
        radius = rng.uniform(0.0, max(0.6, self.init_max - self.init_min))
        ang = rng.uniform(-math.pi, math.pi)
        off = np.array([dlon + radius * math.cos(ang), dlat + radius * math.sin(ang)])
        r = np.clip(h + off, 0.0, self.world_m)
        self._s = np.array([r[0], r[1], rng.choice(self._START_HEADINGS), h[0], h[1], 0.0])
        self._k = 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[ObsArray, float, bool, bool, dict]:
        a = int(action)
        s = self._s
        head = float(self._HEADINGS[a % 8])
        if self.value_input == "human_frame":
            # the observation is in the target's frame, so the step directions are too (ours;
            # the release's 8 world headings cannot be chosen from target-frame errors)
            head += float(s[5])
        step = 0.5 if a < 8 else 1.0
        s[2] = head
        s[0:2] = np.clip(s[0:2] + step * np.array([math.cos(head), math.sin(head)]), 0.0, self.world_m)
        reward = float(follow_reward(s, self.mode, self.distance_m))
        psi = (s[5] + float(self.np_random.choice(self._HUMAN_TURNS)) + math.pi) % (2 * math.pi) - math.pi
        s[5] = psi
        s[3:5] = np.clip(s[3:5] + 0.5 * np.array([math.cos(psi), math.sin(psi)]), 0.0, self.world_m)
        self._k += 1
        return self._obs(), reward, False, self._k >= self.max_steps, {}


def abstract_vec_env(
    mode: str, distance_m: float, n_envs: int, *, value_input: str = "human_frame", seed: int = 0
) -> Any:
    """``n_envs`` copies of :class:`AbstractFollowEnv` stepped together in numpy, as a
    stable-baselines3 ``VecEnv`` (auto-reset, ``terminal_observation`` and
    ``TimeLimit.truncated`` in the infos, episode statistics from ``VecMonitor``): the same
    task, one vectorised step instead of ``n_envs`` Python ones."""
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor

    class _Vec(VecEnv):  # type: ignore[misc]
        def __init__(self) -> None:
            self.proto = AbstractFollowEnv(mode, distance_m, value_input=value_input)
            super().__init__(n_envs, self.proto.observation_space, self.proto.action_space)
            self.rng = np.random.default_rng(seed)
            self.s = np.zeros((n_envs, 6))
            self.k = np.zeros(n_envs, np.int64)
            self._actions = np.zeros(n_envs, np.int64)

        def _reset_rows(self, rows: Any) -> None:
            p, rng, m = self.proto, self.rng, int(np.count_nonzero(rows)) if rows.dtype == bool else len(rows)
            margin = p.init_max + 1.0 + 0.5
            lo, hi = margin, max(p.world_m - margin, margin + 1e-6)
            h = rng.uniform(lo, hi, size=(m, 2))
            dlon, dlat = desired_local_point(p.mode, p.distance_m)
            radius = rng.uniform(0.0, max(0.6, p.init_max - p.init_min), size=m)
            ang = rng.uniform(-math.pi, math.pi, size=m)
            r = np.clip(h + np.column_stack((dlon + radius * np.cos(ang), dlat + radius * np.sin(ang))), 0.0, p.world_m)
            th = rng.choice(p._START_HEADINGS, size=m)
            self.s[rows] = np.column_stack((r, th, h, np.zeros(m)))
            self.k[rows] = 0

        def _obs(self) -> Any:
            return value_features(self.s, mode, distance_m, value_input).astype(np.float32)

        def reset(self) -> Any:
            self._reset_rows(np.ones(n_envs, dtype=bool))
            return self._obs()

        def step_async(self, actions: Any) -> None:
            self._actions = np.asarray(actions, np.int64).reshape(n_envs)

        def step_wait(self) -> Any:
            p, s, a = self.proto, self.s, self._actions
            head = p._HEADINGS[a % 8]
            if value_input == "human_frame":
                head = head + s[:, 5]
            step = np.where(a < 8, 0.5, 1.0)
            s[:, 2] = head
            s[:, 0:2] = np.clip(
                s[:, 0:2] + step[:, None] * np.column_stack((np.cos(head), np.sin(head))), 0.0, p.world_m
            )
            reward = follow_reward(s, mode, distance_m).astype(np.float32)
            psi = (s[:, 5] + self.rng.choice(p._HUMAN_TURNS, size=n_envs) + math.pi) % (2 * math.pi) - math.pi
            s[:, 5] = psi
            s[:, 3:5] = np.clip(s[:, 3:5] + 0.5 * np.column_stack((np.cos(psi), np.sin(psi))), 0.0, p.world_m)
            self.k += 1
            done = self.k >= p.max_steps
            obs = self._obs()
            infos: list[dict[str, Any]] = [{} for _ in range(n_envs)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i] = {"terminal_observation": obs[i].copy(), "TimeLimit.truncated": True}
                self._reset_rows(done)
                obs = self._obs()
            return obs, reward, done, infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(self.proto, attr_name)] * n_envs

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self.proto, attr_name, value)

        def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
            return [getattr(self.proto, method_name)(*args, **kwargs)] * n_envs

        def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
            return [False] * n_envs

    return VecMonitor(_Vec())


def sim_state_from_obs(vec: FloatArray, beams: int, range_m: float, v_max: float) -> tuple[FloatArray, bool]:
    """From a Follow-v0 observation vector: the state ``[rx, ry, rθ, hx, hy, hψ]`` in the
    target's frame (target at the origin heading +x; robot pose relative to it) and whether
    the target was visible. The target's heading is that of its velocity (robot frame)."""
    b = beams
    vis = vec[b] > 0.5
    tx, ty = float(vec[b + 1]) * range_m, float(vec[b + 2]) * range_m
    vx, vy = float(vec[b + 3]) * v_max, float(vec[b + 4]) * v_max
    psi = math.atan2(vy, vx) if math.hypot(vx, vy) >= 0.01 else math.atan2(ty, tx)
    c, s = math.cos(psi), math.sin(psi)
    # the robot (robot-frame origin) seen from the target, in the target frame
    lon, lat = -(c * tx + s * ty), -(-s * tx + c * ty)
    return np.array([lon, lat, -psi, 0.0, 0.0, 0.0]), bool(vis)


class SimFollowEnv(gym.Env[ObsArray, np.int64]):
    """The follow task on ``followbench/Follow-v0`` (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        mode: str = "back",
        distance_m: float = 1.5,
        *,
        scenarios: Sequence[str] = TRAJECTORY_SCENARIOS,
        hold: int = 2,
        collision_penalty: float = 10.0,
        tree: TreeConfig | None = None,
    ) -> None:
        super().__init__()
        import followbench.rl  # noqa: F401  (registers followbench/Follow-v0)

        if mode not in ("back", "left_side"):
            raise FollowbenchError(f"SimFollowEnv trains back or left_side, got {mode!r}")
        follow = {"follow": "back" if mode == "back" else "side", "distance": float(distance_m), "side": "left"}
        self.mode, self.distance_m = mode, float(distance_m)
        self.envs = [gym.make("followbench/Follow-v0", scenario=s, scenario_params=follow) for s in scenarios]
        self.hold = int(hold)
        self.collision_penalty = float(collision_penalty)
        self.tree = tree or TreeConfig()
        self.action_space = spaces.Discrete(len(ROBOT_ACTIONS))
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self._env: Any = None
        self._state = np.zeros(6)

    def _read(self, vec: FloatArray) -> ObsArray:
        inner = self._env.unwrapped
        world = inner.world
        st, _ = sim_state_from_obs(vec, world.lidar.beams, world.lidar.range_max_m, world.robot.v_max_mps)
        self._state = st
        return value_features(st, self.mode, self.distance_m, "human_frame").astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsArray, dict]:
        super().reset(seed=seed)
        rng = self.np_random
        self._env = self.envs[int(rng.integers(len(self.envs)))]
        vec, info = self._env.reset(seed=int(rng.integers(0, 2**31 - 1)))
        return self._read(vec), info

    def step(self, action: Any) -> tuple[ObsArray, float, bool, bool, dict]:
        v, w = action_command(self.tree, int(action))
        inner = self._env.unwrapped
        rs = inner.world.robot
        a = np.array([2.0 * (v - rs.v_min_mps) / (rs.v_max_mps - rs.v_min_mps) - 1.0, w / rs.w_max_radps])
        terminated = truncated = False
        info: dict[str, Any] = {}
        vec = None
        collided = False
        for _ in range(self.hold):
            vec, _, terminated, truncated, info = self._env.step(a)
            collided = collided or bool(info.get("collisions"))
            if terminated or truncated:
                break
        assert vec is not None
        obs = self._read(vec)
        reward = float(follow_reward(self._state, self.mode, self.distance_m))
        if collided:
            reward -= self.collision_penalty
        return obs, reward, bool(terminated), bool(truncated), info
