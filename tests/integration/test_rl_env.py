"""The Gymnasium environment (followbench.rl) over bundled scenarios."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("followbench_scenarios")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import followbench.rl as rl  # noqa: E402
from followbench.errors import FollowbenchError  # noqa: E402
from followbench.runner import make_world  # noqa: E402
from followbench.sim.simulator import ReferenceSimulator  # noqa: E402


def test_passes_gymnasium_env_checker() -> None:
    env = rl.FollowEnv("two-triangle", max_steps=30)
    check_env(env, skip_render_check=True)


def test_registered_and_made_by_id() -> None:
    env = gym.make(rl.ENV_ID, scenario="corridor", scenario_params={"humans": 4}, max_steps=5)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["episode_seed"] == 3 and info["max_steps"] == 5
    env.close()


def test_reset_with_a_seed_is_that_scenario_instance() -> None:
    """reset(seed=s) is the world of ``fb run --seed s``: the same first observation as the simulator's."""
    env = rl.FollowEnv("corridor", {"humans": 6}, max_steps=10)
    obs, _ = env.reset(seed=7)
    res = ReferenceSimulator().reset(make_world("corridor", {"humans": 6}, 7).obj, 7)
    ranges, rmax = np.asarray(res.observation.scan.ranges), res.observation.scan.range_max_m
    expect = (np.minimum(ranges, rmax) / rmax).astype(np.float32)
    assert np.array_equal(obs[: env._beams], expect)


def test_same_seed_same_episode_and_other_seed_other_world() -> None:
    def rollout(seed: int) -> list[np.ndarray]:
        env = rl.FollowEnv("corridor", {"humans": 6}, max_steps=25)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for k in range(25):
            obs, *_ = env.step(np.array([0.3, 0.2 * math.sin(0.3 * k)], np.float32))
            out.append(obs)
        return out

    a, b, c = rollout(1), rollout(1), rollout(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_unseeded_resets_draw_instances_from_np_random() -> None:
    env = rl.FollowEnv("corridor", {"humans": 4}, max_steps=3)
    env.reset(seed=11)
    seeds = []
    for _ in range(3):
        env.reset()
        seeds.append(env.episode_seed)
    env2 = rl.FollowEnv("corridor", {"humans": 4}, max_steps=3)
    env2.reset(seed=11)
    assert seeds == [env2.reset()[1]["episode_seed"] for _ in range(3)]
    assert len(set(seeds)) == 3


def test_actions_map_onto_the_robot_limits() -> None:
    env = rl.FollowEnv("two-triangle", max_steps=3)
    rs = env.world.robot
    assert env.command(np.array([1.0, 1.0])) == pytest.approx((rs.v_max_mps, rs.w_max_radps))
    assert env.command(np.array([-1.0, -1.0])) == pytest.approx((rs.v_min_mps, -rs.w_max_radps))
    assert env.command(np.array([0.0, 0.0])) == pytest.approx((0.5 * (rs.v_min_mps + rs.v_max_mps), 0.0))
    assert env.command(np.array([5.0, -5.0])) == pytest.approx((rs.v_max_mps, -rs.w_max_radps))  # clipped
    with pytest.raises(FollowbenchError, match=r"^action must be 2 finite numbers"):
        env.reset(seed=0)
        env.step(np.array([np.nan, 0.0]))


def test_target_fields_in_the_robot_frame() -> None:
    """Back following, no humans: at reset the target stands straight ahead at the following distance."""
    env = rl.FollowEnv("two-triangle", {"follow": "back", "distance": 1.5}, max_steps=3)
    obs, _ = env.reset(seed=0)
    b = env._beams
    visible, x, y, _, _, since = obs[b : b + 6]
    rng_m = env.world.lidar.range_max_m
    assert visible == 1.0 and since == 0.0
    assert math.hypot(x * rng_m, y * rng_m) == pytest.approx(1.5, abs=0.05)
    assert x > 0 and abs(y * rng_m) < 0.2  # ahead of the robot
    d, side, _ = obs[b + 8 : b + 11]
    assert d * rng_m == pytest.approx(1.5) and side == 0.0


def test_episode_ends_truncated_at_max_steps_or_terminated_by_a_collision() -> None:
    env = rl.FollowEnv("two-triangle", max_steps=8)
    env.reset(seed=0)
    flags = [env.step(np.array([-1.0, 0.0], np.float32))[2:4] for _ in range(8)]  # reverse, slowly
    assert flags[-1] == (False, True) and not any(t or u for t, u in flags[:-1])
    # full speed into the target standing ahead: a collision terminates the episode
    env = rl.FollowEnv("cluttered", {"humans": 0, "obstacles": 20}, max_steps=400)
    env.reset(seed=2)
    for _ in range(400):
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and info["collisions"], info
    assert reward < -5.0  # the collision penalty


def test_default_reward_prefers_the_following_distance() -> None:
    env = rl.FollowEnv("two-triangle", {"distance": 1.5}, max_steps=3)
    env.reset(seed=0)
    res = env._last
    assert res is not None
    at_pose = rl.follow_reward(env, res, res)
    assert at_pose == pytest.approx(0.05, abs=0.01)  # visible, at the distance, no collision


def test_bad_arguments_are_one_line_errors() -> None:
    with pytest.raises(FollowbenchError, match=r"^max_steps must be >= 1, got 0$"):
        rl.FollowEnv("corridor", max_steps=0)
    with pytest.raises(FollowbenchError, match="render_mode 'human' is not supported"):
        rl.FollowEnv("corridor", render_mode="human")
    with pytest.raises(FollowbenchError, match="unknown scenario 'coridor'"):
        rl.FollowEnv("coridor")
    with pytest.raises(FollowbenchError, match=r"^FollowEnv.step\(\) called before reset\(\)$"):
        rl.FollowEnv("corridor", max_steps=2).step(np.zeros(2))


def test_render_rgb_array_frame() -> None:
    env = rl.FollowEnv("corridor", {"humans": 3}, max_steps=2, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0


def test_observations_stay_in_the_space_over_a_random_episode() -> None:
    env = rl.FollowEnv("corridor", {"humans": 8}, max_steps=150)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=4)
    for _ in range(150):
        assert env.observation_space.contains(obs), obs
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
