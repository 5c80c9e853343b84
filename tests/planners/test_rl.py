"""The RL-based planner (``rl``): task geometry, costmap, MCTS, learned models, training, contract."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from followbench.testing import PlannerContractTests  # noqa: E402
from followbench.types import FollowConfig, Person, RobotState  # noqa: E402
from followbench_planners.rl import models  # noqa: E402
from followbench_planners.rl.costmap import Costmap, disc_offsets  # noqa: E402
from followbench_planners.rl.mcts import ROBOT_ACTIONS, TreeConfig, action_command, search  # noqa: E402
from followbench_planners.rl.planner import RLPlanner  # noqa: E402
from followbench_planners.rl.task import (  # noqa: E402
    facing_penalty,
    follow_reward,
    local_errors,
    mirror_right,
    value_features,
    zone_margin,
)
from followbench_planners.rl.training import prior_dataset, train_prior, train_value_a2c  # noqa: E402

from .helpers import context, observation, scan_of_segments  # noqa: E402

# ----------------------------------------------------------------------------- task geometry


def test_follow_reward_at_the_desired_back_pose_is_hand_worked() -> None:
    # target at the origin heading +x, robot 1.5 m behind facing the same way: r_d = 0.5 * 0.5,
    # halved + 0.5; bearing error 0 -> r_o = 1; yaw bonus 0.08; inside the success box +0.25
    s = np.array([-1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert float(follow_reward(s, "back", 1.5)) == pytest.approx(0.625000001 + 1.0 + 0.08 + 0.25)
    # 0.5 m too close, beside the desired line: worse
    assert follow_reward(np.array([-1.0, 0.3, 0.0, 0.0, 0.0, 0.0]), "back", 1.5) < follow_reward(s, "back", 1.5)


def test_local_errors_and_features_are_in_the_target_frame() -> None:
    # target at (2, 1) heading +y; robot 1.5 m to its left, i.e. at (0.5, 1)
    s = np.array([0.5, 1.0, math.pi / 2, 2.0, 1.0, math.pi / 2])
    dist, diff, lon_err, lat_err, yaw_err = local_errors(s, "left_side", 1.5)
    assert (float(dist), float(diff), float(lon_err), float(lat_err), float(yaw_err)) == pytest.approx(
        (1.5, 0.0, 0.0, 0.0, 0.0), abs=1e-12
    )
    assert value_features(s, "left_side", 1.5, "human_frame") == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert value_features(s, "left_side", 1.5, "world_frame") == pytest.approx([-1.5, 0.0, 0.0], abs=1e-12)
    # the mirrored right-side pose has the same (zero) errors
    right = np.array([3.5, 1.0, math.pi / 2 + 0.2, 2.0, 1.0, math.pi / 2])
    m = mirror_right(right)
    assert m[:2] == pytest.approx([0.5, 1.0]) and m[2] == pytest.approx(math.pi / 2 - 0.2)
    assert value_features(m, "left_side", 1.5, "human_frame") == pytest.approx([0.0, 0.0, -0.2], abs=1e-12)


def test_zone_margin_is_the_offset_circle() -> None:
    # back zone r 0.8 centred 0.35 ahead: behind the target the boundary is 0.8 - 0.35 = 0.45 m
    # away, beside it sqrt(0.8^2 - 0.35^2), ahead 0.8 + 0.35
    t = [0.0, 0.0, 0.0]
    states = np.array([[-1.0, 0.0, 0.0, *t], [0.0, 1.0, 0.0, *t], [1.0, 0.0, 0.0, *t]])
    got = zone_margin(states, 0.8, 0.35)
    assert got == pytest.approx([1.0 - 0.45, 1.0 - math.sqrt(0.64 - 0.1225), 1.0 - 1.15])


# ----------------------------------------------------------------------------- costmap


def test_facing_penalty_is_the_bearing_of_the_target_scaled_by_the_gap_to_the_pose() -> None:
    # robot at the origin facing +x; rel = robot - target; errors = (lon_err, lat_err) of the desired pose
    z = np.zeros(1)
    behind = facing_penalty(np.array([2.0]), z, z, np.array([3.0]), z, 2.0, 1.5)  # target 2 m behind, pose 3 m away
    assert behind == pytest.approx([2.0])  # weight x pi / pi x min(1, 3 / 1.5)
    ahead = facing_penalty(np.array([-2.0]), z, z, np.array([3.0]), z, 2.0, 1.5)
    assert ahead == pytest.approx([0.0])
    # the target to the left (90 deg), 0.75 m from the desired pose: half the weight times half
    left = facing_penalty(z, np.array([-2.0]), z, np.array([0.45]), np.array([0.6]), 2.0, 1.5)
    assert left == pytest.approx([2.0 * 0.5 * 0.5])
    # at the desired pose it vanishes whatever the bearing (side following has the target at 90 deg)
    assert facing_penalty(z, np.array([-1.5]), z, z, z, 2.0, 1.5) == pytest.approx([0.0])


def test_costmap_inflates_points_and_probes_moves() -> None:
    assert disc_offsets(2, 6).max() == 8 and len(disc_offsets(1, 0)) == 5
    wall = np.column_stack((np.full(41, 2.0), np.linspace(-2.0, 2.0, 41)))
    cm = Costmap.build(np.zeros(2), wall, np.zeros((0, 2)), np.zeros(0), range_max_m=5.0)
    # 0.2 m point discs + 0.6 m inflation (the release's ceil(0.15 / 0.1), ceil(0.55 / 0.1) cells)
    assert cm.occupied(np.array([[1.2, 0.0], [1.1, 0.0], [2.8, 0.0], [2.9, 0.0]])).tolist() == [
        True,
        False,
        True,
        False,
    ]
    start = np.zeros((3, 2))
    end = np.array([[0.2, 0.0], [-0.2, 0.0], [0.0, 0.2]])
    # the probe reaches 7 x 0.2 = 1.4 m ahead: toward the wall it is blocked
    assert cm.blocked(start, end).tolist() == [True, False, False]
    # inside the margin: only the move that gets out is admissible (escape), none without it
    inside = np.full((2, 2), [1.5, 0.0])
    out = inside + np.array([[-0.2, 0.0], [0.0, 0.2]])
    assert cm.blocked(inside, out).tolist() == [False, True]
    assert cm.blocked(inside, out, escape=False).tolist() == [True, True]
    # a visible human is a disc of r + 0.15 m, inflated
    cm2 = Costmap.build(np.zeros(2), np.zeros((0, 2)), np.array([[0.0, 2.0]]), np.array([0.3]), range_max_m=5.0)
    assert cm2.occupied(np.array([[0.0, 0.95], [0.0, 0.8]])).tolist() == [True, False]


# ----------------------------------------------------------------------------- MCTS


def _search(value, *, motion="unicycle", simulations=120, root=None, costmap=None, prior=(0.1, 0.8, 0.1), **kw):
    cfg = TreeConfig(simulations=simulations, value_scale=1.0, motion=motion, reaction_penalty=0.0, **kw)
    root = np.array([0.0, 0.0, 0.0, 1.0, 5.0, 0.0, 0.0]) if root is None else root
    return search(root, cfg, mode="back", distance_m=1.5, value_fn=value, prior=np.array(prior), costmap=costmap), cfg


@pytest.mark.parametrize("motion", ["unicycle", "released"])
def test_mcts_with_a_known_value_picks_the_obviously_best_action(motion: str) -> None:
    # V rewards the robot's y (left of its heading) a hundred times more than the follow reward
    res, _ = _search(lambda s: 100.0 * s[:, 1], motion=motion)
    assert ROBOT_ACTIONS[res.action] == "fast_left", res.visits
    res, _ = _search(lambda s: -100.0 * s[:, 1], motion=motion)
    assert ROBOT_ACTIONS[res.action] == "fast_right", res.visits
    # V punishes any forward motion: stopping (the robot is at rest) is best
    rest = np.array([0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    res, _ = _search(lambda s: -100.0 * np.abs(s[:, 0]) - 100.0 * np.abs(s[:, 1]), motion=motion, root=rest)
    assert ROBOT_ACTIONS[res.action] == "stop", res.visits
    assert res.simulations == 120 and res.visits.sum() > 0


def test_mcts_is_deterministic_and_spends_exactly_its_budget() -> None:
    def value(s: np.ndarray) -> np.ndarray:
        return np.sin(3.0 * s[:, 0]) + np.cos(2.0 * s[:, 1])

    a, _ = _search(value, simulations=77, wave=5)
    b, _ = _search(value, simulations=77, wave=5)
    assert a.simulations == b.simulations == 77
    assert a.action == b.action and np.array_equal(a.visits, b.visits) and a.nodes == b.nodes
    seq, _ = _search(value, simulations=77, wave=1)
    assert seq.simulations == 77


def test_mcts_never_enters_the_safety_zone_or_an_obstacle() -> None:
    # the robot at rest, the target 0.48 m ahead (back zone: its boundary is 0.45 m behind it): every
    # move (0.04 m in the first 0.2 s at 2 m/s^2) enters the zone, so only stopping is admissible,
    # however much V likes going forward
    root = np.array([0.0, 0.0, 0.0, 0.0, 0.48, 0.0, 0.0])
    res, _ = _search(lambda s: 100.0 * s[:, 0], root=root, human_speed_mps=0.0)
    assert ROBOT_ACTIONS[res.action] == "stop"
    assert res.visits[:6].sum() == 0 and np.all(np.isnan(res.values[:6]))
    # ... and a robot too fast to stop outside it has no admissible move at all
    fast = np.array([0.0, 0.0, 0.0, 1.5, 0.7, 0.0, 0.0])
    res, _ = _search(lambda s: 100.0 * s[:, 0], root=fast, human_speed_mps=0.0)
    assert res.action is None and res.dead_ends == 1
    # a wall 2 m ahead of a robot at 1 m/s (inflated from 1.2 m): the probes of the moving actions
    # (7 x 0.2-0.26 m) hit it, stopping (0.12 m) does not
    wall = np.column_stack((np.full(41, 2.0), np.linspace(-2.0, 2.0, 41)))
    cm = Costmap.build(np.zeros(2), wall, np.zeros((0, 2)), np.zeros(0), range_max_m=5.0)
    far = np.array([0.0, 0.0, 0.0, 1.0, -3.0, 0.0, math.pi])
    res, _ = _search(lambda s: 100.0 * s[:, 0], root=far, costmap=cm)
    assert ROBOT_ACTIONS[res.action] == "stop", res.visits


def test_mcts_dead_end_when_boxed_in() -> None:
    # walls all around at 0.7 m: every move (and standing) is inside the inflated margin
    ang = np.linspace(-math.pi, math.pi, 200, endpoint=False)
    ring = 0.7 * np.column_stack((np.cos(ang), np.sin(ang)))
    cm = Costmap.build(np.zeros(2), ring, np.zeros((0, 2)), np.zeros(0), range_max_m=5.0)
    res, _ = _search(lambda s: 0.0 * s[:, 0], costmap=cm, escape=False, simulations=10)
    assert res.action is None and res.dead_ends >= 1


def test_backups_on_a_hand_built_chain() -> None:
    from followbench_planners.rl import mcts

    def chain(backup: str) -> tuple[mcts._Tree, mcts._Context]:
        # root (reward 0) -> a (own score 4, reward 1): a's two children scored 3 and 5 (total 8)
        t = mcts._Tree(np.zeros(7), 4)
        t.n = 2
        t.parent[1], t.visits[1], t.value[1], t.weight[1], t.reward[1] = 0, 1.0, 4.0, 1.0, 1.0
        cfg = TreeConfig(gamma=0.5, backup=backup)
        return t, mcts._Context(cfg, "back", 1.5, lambda s: 0.0 * s[:, 0], np.array([0.2, 0.6, 0.2]), None)

    def backup(t: mcts._Tree, ctx: mcts._Context) -> None:
        mcts._backup_all(t, ctx, [1], [2.0], [8.0], [], {1: [0, 1]})

    t, ctx = chain("released")  # released: discounted sums over visits
    backup(t, ctx)
    assert (t.visits[1], t.value[1], t.visits[0], t.value[0]) == (3.0, 4.0 + 4.0, 3.0, 2.0)
    t, ctx = chain("weighted")  # mean = (4 + 0.5 * 8) / (1 + 0.5 * 2)
    backup(t, ctx)
    assert t.value[1] / t.weight[1] == pytest.approx(8.0 / 2.0)
    assert t.value[0] / t.weight[0] == pytest.approx((0.25 * 8.0) / (1.0 + 0.25 * 2.0))
    t, ctx = chain("return")  # a: 2 * 1 + 0.5 * 8 = 6 added; root: 0 + 0.5 * 6
    backup(t, ctx)
    assert (t.value[1], t.value[0]) == (4.0 + 6.0, 3.0)


def test_the_array_search_equals_the_reference_search() -> None:
    # tests/planners/rl_reference_mcts.py is the search before the array rewrite (Python lists per
    # node): with the options it lacks switched off, both give the same tree on random positions
    from . import rl_reference_mcts as ref

    rng = np.random.default_rng(0)
    net = models.load_value("human_frame", "left_side", 1.5)
    from followbench_planners.rl.planner import _TaskValue

    class Float64Value:
        # the network in float64 for both searches: the float32 network's last bits depend on the
        # batch a row is evaluated in, and the two searches batch differently
        def __init__(self, right: bool) -> None:
            self.tv = _TaskValue(net, "left_side", 1.5, "human_frame", right)

        def __call__(self, s: np.ndarray) -> np.ndarray:
            s = mirror_right(s) if self.tv.right else s
            return net.float64(value_features(s, "left_side", 1.5, "human_frame"))

    for trial in range(12):
        mode = ("back", "left_side", "right_side")[trial % 3]
        tv = Float64Value(mode == "right_side")
        root = np.array([0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0, 1.5), *rng.uniform(-2.5, 2.5, 2), 0.3])
        kw = dict(
            simulations=int(rng.integers(20, 90)),
            wave=int(rng.integers(1, 10)),
            backup=("weighted", "released", "return")[trial % 3],
            human_selection=("expectation", "ucb_prior")[trial % 2],
            stop_action=bool(trial % 4),
            motion=("unicycle", "released")[int(trial % 5 == 0)],
            human_speed_mps=float(rng.uniform(0, 1.5)),
            escape=bool(trial % 3),
        )
        pts = rng.uniform(-3, 3, (30, 2))
        cm = Costmap.build(np.zeros(2), pts, np.zeros((0, 2)), np.zeros(0), range_max_m=5.0) if trial % 2 else None
        a = dict(mode=mode, distance_m=1.5, value_fn=tv, prior=rng.dirichlet([1.0, 1.0, 1.0]), costmap=cm)
        want = ref.search(root, ref.TreeConfig(**kw), **a)
        got = search(root, TreeConfig(**kw), **a)
        k = len(want.visits)
        assert got.action == want.action and np.array_equal(got.visits[:k], want.visits), (trial, kw)
        assert got.values[:k] == pytest.approx(want.values, abs=1e-12, nan_ok=True)
        assert (got.nodes, got.dead_ends, got.depth) == (want.nodes, want.dead_ends, want.depth)
        assert np.array_equal(got.path, want.path)


def test_the_tree_treats_the_target_as_a_disk_and_gives_way() -> None:
    # the target 1.3 m ahead walks at the robot (at rest) at 1.5 m/s: with the disk (robot 0.445 + target 0.3 +
    # margin 0.2 m) every forward line ends in a collision or a dead end (scored -20); reversing gets out of its way
    root = np.array([0.0, 0.0, 0.0, 0.0, 1.3, 0.0, math.pi])
    flat = lambda s: 0.0 * s[:, 0]  # noqa: E731
    kw = dict(human_speed_mps=1.5, collision_radius_m=0.945, dead_end_value=-20.0, simulations=150)
    fwd, _ = _search(flat, root=root, **kw)
    assert fwd.dead_ends > 0 and np.nanmax(fwd.values) < -10.0
    rev, _ = _search(flat, root=root, reverse=True, reverse_mps=1.5, **kw)
    assert rev.collisions > 0
    assert ROBOT_ACTIONS[rev.action].startswith("reverse"), rev.visits
    # without the disk (the release) a target move is never a collision: the target walks into the safety zone
    # (0.45 m in front of its face) around the robot, which cannot leave it forwards, so the lines dead-end
    rel, _ = _search(flat, root=root, human_speed_mps=1.5, simulations=150)
    assert rel.collisions == 0 and rel.dead_ends > 0
    # a robot move into the disk is inadmissible: 1.17 m behind a standing target at 1 m/s, fast straight
    # (0.24 m in 0.2 s) ends 0.93 m from it, inside the disk; straight (0.2 m) ends 0.97 m away, outside
    near = np.array([0.0, 0.0, 0.0, 1.0, 1.17, 0.0, 0.0])
    res, _ = _search(flat, root=near, human_speed_mps=0.0, collision_radius_m=0.945)
    assert res.visits[ROBOT_ACTIONS.index("fast_straight")] == 0 and ROBOT_ACTIONS[res.action] != "fast_straight"
    assert res.visits[ROBOT_ACTIONS.index("straight")] > 0


def test_action_commands() -> None:
    cfg = TreeConfig()
    assert action_command(cfg, ROBOT_ACTIONS.index("fast_left")) == pytest.approx((1.5, math.radians(45)))
    assert action_command(cfg, ROBOT_ACTIONS.index("right")) == pytest.approx((1.0, -math.radians(45)))
    assert action_command(cfg, ROBOT_ACTIONS.index("stop")) == (0.0, 0.0)
    assert TreeConfig(stop_action=False).n_actions == 6
    rev = TreeConfig(reverse=True, reverse_mps=1.5)
    assert rev.n_actions == 10
    assert action_command(rev, ROBOT_ACTIONS.index("reverse_left")) == pytest.approx((-1.5, math.radians(45)))


# ----------------------------------------------------------------------------- learned models


def _walker(turn_degps: float, speed: float = 1.2, n: int = models.HISTORY, heading: float = 0.7) -> np.ndarray:
    pts, x, y, h = [], 3.0, -2.0, heading
    for _ in range(n):
        pts.append((x, y))
        h += math.radians(turn_degps) * 0.2
        x, y = x + speed * 0.2 * math.cos(h), y + speed * 0.2 * math.sin(h)
    return np.array(pts)


def test_the_prior_sums_to_one_and_prefers_the_observed_turn() -> None:
    prior = models.load_prior()
    rng = np.random.default_rng(0)
    hist = np.cumsum(rng.normal(0.0, 0.2, (50, models.HISTORY, 2)), axis=1)
    p = prior(hist)
    assert p.shape == (50, 3) and np.all(p >= 0) and np.allclose(p.sum(axis=1), 1.0)
    for heading in (0.0, 2.0, -2.5):  # wherever the walker heads (canonical frame)
        # turning at 60 deg/s = 12 deg per 0.2 s step (the labels' threshold is 5 deg)
        left, straight, right = (prior(_walker(t, heading=heading)) for t in (60.0, 0.0, -60.0))
        assert np.argmax(left) == 0 and np.argmax(right) == 2 and np.argmax(straight) == 1, (left, straight, right)


def test_numpy_forward_equals_torch() -> None:
    state = torch.load(models.weights_dir() / models.PRIOR_FILE, weights_only=True)
    net = models.PriorLSTM()
    net.load_state_dict(state)
    hist = np.stack([_walker(t) for t in (-30.0, 0.0, 25.0)])
    x = models.canonical_history(hist)
    with torch.no_grad():
        want = torch.softmax(net(torch.tensor(x, dtype=torch.float32)), dim=1).numpy()
    assert models.load_prior()(hist) == pytest.approx(want, abs=1e-5)
    name = models.value_file("human_frame", "back", 1.5)
    crit = models.ValueMLP()
    crit.load_state_dict(torch.load(models.weights_dir() / name, weights_only=True))
    f = np.random.default_rng(1).normal(0.0, 1.0, (9, 3))
    with torch.no_grad():
        want_v = crit(torch.tensor(f, dtype=torch.float32)).numpy()[:, 0]
    value = models.load_value("human_frame", "back", 1.5)
    assert value(f) == pytest.approx(want_v, rel=1e-5, abs=1e-4)  # the search's float32 numpy network
    assert value.float64(f) == pytest.approx(want_v, rel=1e-5, abs=1e-4)
    assert value(f) == pytest.approx(value.float64(f), abs=1e-5)
    assert value.float32(f).dtype == np.float32 and value(f).dtype == np.float64


def test_the_search_evaluation_equals_the_task_functions() -> None:
    # the search's fused evaluation of child states (errors, reward less the reaction penalty,
    # clearance) against task.py's local_errors / follow_reward / zone_margin, on random states
    from followbench_planners.rl import mcts

    rng = np.random.default_rng(3)
    # [rx, ry, rθ, rv, hx, hy, hψ]
    x = np.column_stack((rng.uniform(-4, 4, (4000, 3)), rng.uniform(0, 1.5, 4000), rng.uniform(-4, 4, (4000, 3))))
    six = x[:, [0, 1, 2, 4, 5, 6]]
    for mode, d in (("back", 1.5), ("left_side", 1.0), ("right_side", 2.5), ("back", 0.6)):
        cfg = TreeConfig(collision_radius_m=0.9, safety_r_m=0.8, safety_a_m=0.35, reaction_r_m=1.05, reaction_a_m=0.4)
        ctx = mcts._Context(cfg, mode, d, lambda s: 0.0 * s[:, 0], np.array([0.2, 0.6, 0.2]), None)
        errors, reward, clear = ctx.evaluate(x)
        want = local_errors(six, mode, d)
        for got_e, want_e in zip(errors, want, strict=True):
            assert np.array_equal(got_e, want_e)
        inside = zone_margin(six, 1.05, 0.4) <= 0.0
        assert reward == pytest.approx(follow_reward(six, mode, d) - 0.5 * inside, abs=1e-12)
        # with the heading term (face_weight) the reward is less the facing penalty
        fcfg = TreeConfig(face_weight=1.5, face_range_m=1.2, collision_radius_m=0.9)
        fctx = mcts._Context(fcfg, mode, d, lambda s: 0.0 * s[:, 0], np.array([0.2, 0.6, 0.2]), None)
        _, freward, _ = fctx.evaluate(x)
        pen = facing_penalty(six[:, 0] - six[:, 3], six[:, 1] - six[:, 4], six[:, 2], want[2], want[3], 1.5, 1.2)
        assert freward == pytest.approx(follow_reward(six, mode, d) - 0.5 * inside - pen, abs=1e-12)
        want_clear = np.minimum(zone_margin(six, 0.8, 0.35), want[0] - 0.9)
        assert clear == pytest.approx(want_clear, abs=1e-12)


def test_the_search_shortcut_equals_the_value_of_the_states() -> None:
    # the planner feeds the search's own target-frame errors to the network; right side mirrored
    from followbench_planners.rl.planner import _TaskValue

    net = models.load_value("human_frame", "left_side", 1.5)
    s = np.random.default_rng(0).normal(0.0, 2.0, (50, 6))
    for right, mode in ((False, "left_side"), (True, "right_side")):
        tv = _TaskValue(net, "left_side", 1.5, "human_frame", right)
        assert tv.from_errors is not None
        assert tv.from_errors(local_errors(s, mode, 1.5)) == pytest.approx(tv(s), abs=1e-5)
        assert tv.from_features is not None
        feats = np.stack(local_errors(s, mode, 1.5)[2:], axis=-1).astype(np.float32)
        assert tv.from_features(feats) == pytest.approx(tv(s), abs=1e-5)


def test_every_shipped_value_network_loads_and_gives_finite_values() -> None:
    man = models.manifest()
    feats = np.random.default_rng(2).normal(0.0, 2.0, (64, 3))
    names = []
    for value_input in ("human_frame", "world_frame"):
        for mode in models.VALUE_MODES:
            for d in models.DISTANCES:
                net = models.load_value(value_input, mode, d)
                v = net(feats)
                assert v.shape == (64,) and np.all(np.isfinite(v)), net.name
                assert float(np.std(v)) > 0.0, net.name  # a trained network, not a constant
                names.append(net.name)
                assert net.name in man["values"], net.name
                rec = man["values"][net.name]
                assert math.isfinite(rec["final_value_loss"]) and rec["steps"] > 0
    assert len(set(names)) == 16
    assert man["prior"]["final_val_loss"] < man["prior"]["initial_loss"]
    assert man["runs"] and "python -m followbench_planners.rl.train" in man["runs"][-1]["command"]
    assert "torch" in man["runs"][-1]["versions"]
    # the nearest trained distance serves the others
    assert models.load_value("human_frame", "back", 1.7).name == models.value_file("human_frame", "back", 1.5)


def test_a_tiny_prior_training_run_lowers_its_loss() -> None:
    trajs = [_walker(t, n=32, heading=h) for t in (-40.0, -10.0, 0.0, 10.0, 40.0) for h in (0.0, 1.5, 3.0)]
    x, y = prior_dataset(trajs, rng=np.random.default_rng(0))
    assert set(np.unique(y)) == {0, 1, 2} and x.shape[1:] == (models.HISTORY, 2)
    state, rec = train_prior(x, y, seed=0, epochs=5, batch=64, lr=1e-2)
    assert rec["final_train_loss"] < 0.8 * rec["initial_loss"], rec
    assert set(state) >= {"lstm.weight_ih_l0", "fc.weight"}


def test_the_tree_task_moves_like_the_tree_and_a_tiny_run_lowers_its_loss() -> None:
    from followbench_planners.rl.training import TreeBatch

    env = TreeBatch("back", 1.5, 4, seed=0)
    obs = env.reset()
    assert obs.shape == (4, 3) and np.all(np.abs(obs[:, :2]) <= 3.0 + 1e-9)
    env.s[:, :] = [-1.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    env.speed[:] = 0.0
    env.rate[:] = 0.0
    _, _, done = env.step(np.array([2, 5, 6, 0]))  # fast straight, straight, stop, fast left from 1 m/s
    assert not done.any()
    # speeds after 0.2 s: 1.4 (accelerating at 2 m/s^2), 1.0, 0.6 (braking), 1.4
    assert env.s[:, 3] == pytest.approx([1.4, 1.0, 0.6, 1.4])
    assert env.s[1, 0] - env.s[1, 4] == pytest.approx(-1.5 + 0.2)
    assert env.s[3, 2] == pytest.approx(math.radians(9.0))
    _, rec = train_value_a2c("back", 1.5, task="tree", steps=4000, seed=0, n_envs=8, gamma=0.5, learning_rate=1e-3)
    assert rec["env"] == "tree" and rec["final_value_loss"] < rec["initial_value_loss"], rec


def test_a_tiny_a2c_run_lowers_its_value_loss() -> None:
    # our vectorised A2C on the abstract task: 100 updates of 16 x 5 steps (a short horizon,
    # gamma 0.9, so that the returns settle within the run)
    state, rec = train_value_a2c("back", 1.5, steps=8000, seed=0, n_envs=16, gamma=0.9, learning_rate=1e-3)
    curve = rec["value_loss_curve"]
    assert rec["updates"] == 100 and len(curve) == 20
    assert np.mean(curve[-3:]) < 0.8 * np.mean(curve[:3]), curve
    net = models.ValueNet({k: v.double().numpy() for k, v in state.items()})
    assert np.all(np.isfinite(net(np.zeros((2, 3)))))
    # the same seed gives the same critic
    again, _ = train_value_a2c("back", 1.5, steps=800, seed=0, n_envs=16, gamma=0.9, learning_rate=1e-3)
    once, _ = train_value_a2c("back", 1.5, steps=800, seed=0, n_envs=16, gamma=0.9, learning_rate=1e-3)
    assert all(torch.equal(again[k], once[k]) for k in once)


@pytest.mark.slow
def test_a_tiny_sb3_value_training_run_lowers_its_loss() -> None:
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("gymnasium")
    from followbench_planners.rl.training import train_value

    state, rec = train_value("abstract", "back", 1.5, steps=3000, seed=0, gamma=0.5, learning_rate=1e-3)
    assert rec["final_value_loss"] < rec["initial_value_loss"], rec
    net = models.ValueNet({k: v.double().numpy() for k, v in state.items()})
    assert np.all(np.isfinite(net(np.zeros((2, 3)))))


# ----------------------------------------------------------------------------- planner


def _plan(planner: RLPlanner, observations, follow: FollowConfig | None = None):  # type: ignore[no-untyped-def]
    planner.reset(context(follow), np.random.default_rng(0))
    return [planner.plan(o) for o in observations]


def test_planner_replans_at_5_hz_and_holds_the_action() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    obs = [observation(robot, Person(id=0, x=1.5 + 0.1 * k, y=0.0, vx=1.0), step=k) for k in range(6)]
    cmds = _plan(RLPlanner(simulations=30), obs)
    flags = [c.debug.info["replanned"] for c in cmds]
    assert flags == [1.0, 0.0, 1.0, 0.0, 1.0, 0.0]
    assert (cmds[1].v, cmds[1].w) == (cmds[0].v, cmds[0].w)
    assert cmds[0].debug.info["simulations"] == 30.0


def test_planner_drives_after_a_target_walking_away_and_avoids_a_wall() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    cmd = _plan(RLPlanner(), [observation(robot, Person(id=0, x=3.0, y=0.0, vx=1.2))])[0]
    assert cmd.v > 0.0  # it drives after the target (which way it steers is the search's close call)
    assert cmd.debug.path is not None and cmd.debug.path[-1, 0] > 0.0
    # a wall ahead blocks straight moves (its probe reaches 7 x the move)
    scan = scan_of_segments(robot, [((1.2, -3.0), (1.2, 3.0))])
    cmd = _plan(RLPlanner(), [observation(robot, Person(id=0, x=3.0, y=0.5, vx=0.0), scan=scan)])[0]
    assert ROBOT_ACTIONS[int(cmd.debug.info["action"])] not in ("fast_straight", "straight")


def test_a_target_behind_the_robot_makes_it_turn_toward_the_target(monkeypatch: pytest.MonkeyPatch) -> None:
    # the target walks away (-x) 3 m off; the robot drives at 1 m/s with the target 90 or 120 deg to its
    # left or right (behind it): with the heading term both replannings turn it toward the target's side;
    # released (face_weight=0) it drives on (straight) at 120 deg, away from the target
    def turns(face: float, bearing_deg: float, sign: float) -> list[float]:
        robot = RobotState(x=0.0, y=0.0, theta=math.pi - sign * math.radians(bearing_deg), v=1.0)
        obs = [observation(robot, Person(id=0, x=-3.0 - 0.1 * k, y=0.0, vx=-1.0), step=k) for k in range(3)]
        return [sign * c.w for c in _plan(RLPlanner(face_weight=face), obs)[::2]]

    for bearing in (90.0, 120.0):
        for sign in (1.0, -1.0):
            assert all(w > 0.0 for w in turns(1.0, bearing, sign)), (bearing, sign)
    assert all(w <= 0.0 for w in turns(0.0, 120.0, 1.0) + turns(0.0, 120.0, -1.0))
    # at rest facing straight away: turning toward the target now scores more than standing still;
    # released, every move's mean value lies within 0.05 of the others, turning no better than stopping
    import followbench_planners.rl.planner as rl_planner

    values = []
    real = rl_planner.search

    def spy(*a, **kw):  # type: ignore[no-untyped-def]
        res = real(*a, **kw)
        values.append(res.values[:7].copy())
        return res

    monkeypatch.setattr(rl_planner, "search", spy)
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=0.0)
    _plan(RLPlanner(face_weight=0.0), [observation(robot, Person(id=0, x=-3.0, y=0.4, vx=-1.0))])
    _plan(RLPlanner(), [observation(robot, Person(id=0, x=-3.0, y=0.4, vx=-1.0))])
    stop, left = ROBOT_ACTIONS.index("stop"), ROBOT_ACTIONS.index("left")
    assert np.ptp(values[0]) < 0.05 and values[0][left] <= values[0][stop] + 0.01
    assert values[1][left] > values[1][stop]


def test_the_tree_carries_the_measured_target_turn_rate_on() -> None:
    # a target walking a circle at 1.2 m/s and 60 deg/s, seen for 1 s: the estimate is its turn rate
    robot = RobotState(x=-1.5, y=0.0, theta=0.0, v=1.0)
    w, v = math.radians(60.0), 1.2
    obs = []
    for k in range(11):
        psi = w * 0.1 * k
        x, y = v / w * math.sin(psi), v / w * (1.0 - math.cos(psi))
        obs.append(observation(robot, Person(id=0, x=x, y=y, vx=v * math.cos(psi), vy=v * math.sin(psi)), step=k))
    got = _plan(RLPlanner(simulations=20), obs)[-1].debug.info["target_turn_rate_degps"]
    assert got == pytest.approx(60.0, abs=1.0)
    capped = _plan(RLPlanner(simulations=20, human_turn_rate_max_degps=30.0), obs)[-1]
    assert capped.debug.info["target_turn_rate_degps"] == pytest.approx(30.0)
    assert _plan(RLPlanner(simulations=20, human_turn="none"), obs)[-1].debug.info["target_turn_rate_degps"] == 0.0
    # in the tree: with the rate, the target's children turn by rate x dt on top of their +-10 deg move
    from followbench_planners.rl import mcts

    cfg = TreeConfig(human_yaw_rate_radps=w, human_speed_mps=1.0)
    ctx = mcts._Context(cfg, "back", 1.5, lambda s: 0.0 * s[:, 0], np.array([0.2, 0.6, 0.2]), None)
    t = mcts._Tree(np.array([-1.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 64)
    mcts._expand(t, [0], [[0]], ctx)  # the robot's moves
    mcts._expand(t, [1], [[0, 1]], ctx)  # the target's moves below the first
    psi = t.x[t.first[1] : t.first[1] + 3, 6]
    turn = math.radians(10.0)
    assert psi == pytest.approx([turn + 0.2 * w, -turn + 0.2 * w, 0.2 * w])


def test_giving_way_the_tree_walks_the_target_at_its_recent_speed() -> None:
    planner = RLPlanner(simulations=20)
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=0.0)
    # the target walked at 1.4 m/s, stopped and turned round: now 0.3 m/s toward the robot
    obs = [observation(robot, Person(id=0, x=3.0 + 0.14 * k, y=0.0, vx=1.4), step=k) for k in range(10)]
    obs.append(observation(robot, Person(id=0, x=4.2, y=0.0, vx=-0.3), step=10))
    _plan(planner, obs)
    assert planner._tree_speed(1.0, give_way=False) == pytest.approx(0.3)
    assert planner._tree_speed(1.0, give_way=True) == pytest.approx(1.4)
    off = RLPlanner(simulations=20, give_way_speed=False)
    _plan(off, obs)
    assert off._tree_speed(1.0, give_way=True) == pytest.approx(0.3)


def test_planner_right_side_mirrors_left_side() -> None:
    # the robot 1.2 m too far out to the side, level with the target walking +x at 1 m/s
    robot_l = RobotState(x=0.0, y=2.7, theta=0.0, v=1.0)
    robot_r = RobotState(x=0.0, y=-2.7, theta=0.0, v=1.0)
    tgt = Person(id=0, x=0.0, y=0.0, vx=1.0)
    left = _plan(RLPlanner(), [observation(robot_l, tgt, follow=FollowConfig(mode="side"))], FollowConfig(mode="side"))
    fr = FollowConfig(mode="side", side="right")
    right = _plan(RLPlanner(), [observation(robot_r, tgt, follow=fr)], fr)
    # the mirrored situation gets the mirrored command
    assert right[0].v == pytest.approx(left[0].v) and right[0].w == pytest.approx(-left[0].w)


def test_planner_rejects_front_following_and_a_missing_weights_folder() -> None:
    from followbench.errors import FollowbenchError

    with pytest.raises(FollowbenchError, match="front"):
        RLPlanner().reset(context(FollowConfig(mode="front")), np.random.default_rng(0))
    with pytest.raises(FollowbenchError, match="does not exist"):
        RLPlanner(weights="/nonexistent/rl-weights").reset(context(), np.random.default_rng(0))


def test_compat_released_values_are_valid() -> None:
    from followbench.params import compat_values

    rel = compat_values(RLPlanner.params, "released")
    assert rel["tree_motion"] == "released" and rel["human_selection"] == "ucb_prior" and rel["stop_action"] is False
    assert rel["face_weight"] == 0.0 and rel["human_turn"] == "none" and rel["give_way_speed"] is False
    planner = RLPlanner(**rel, simulations=20)
    robot = RobotState(x=0.0, y=0.0, theta=0.0, v=1.0)
    cmds = _plan(planner, [observation(robot, Person(id=0, x=2.0, y=0.0, vx=1.0), step=k) for k in range(3)])
    assert (cmds[0].v, cmds[0].w) == (0.0, 0.0)  # released: the first command precedes the first plan


class TestRLContract(PlannerContractTests):
    def make_planner(self):  # type: ignore[no-untyped-def]
        return RLPlanner(simulations=20)


def test_without_torch_the_planner_is_listed_unavailable_with_its_install_hint() -> None:
    # torch import blocked: the registry lists rl as unavailable with the hint, `fb list planners` too
    code = (
        "import sys, json; sys.modules['torch'] = None\n"
        "from followbench.plugins import get_registry\n"
        "print(json.dumps(get_registry().get('planner', 'rl').unavailable_reason()))\n"
        "from followbench.cli.main import main\n"
        "main(['list', 'planners'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    lines = out.stdout.strip().splitlines()
    reason = json.loads(lines[0])
    assert reason is not None and "torch" in reason and "pip install 'followbench-planners[torch]'" in reason
    line = next(ln for ln in lines if ln.startswith("rl "))
    assert "unavailable" in line, out.stdout
