"""``rl``: the RL-based planner (paper Appendix, Alg. rl; Leisiazar et al. 2025, extended
to back and side following), MCTS with learned value networks and a human-action prior.

Per control step (10 Hz) the shared modules give the target (visible, or lost); every
``replan_period_s`` (0.2 s, the release's 5 Hz) the planner:

1. appends the target's position to its 15-point history and evaluates the LSTM prior
   (left / straight / right) on it (:mod:`~followbench_planners.rl.models`);
2. builds the costmap from the scan and the visible people (:mod:`~followbench_planners.rl.costmap`);
3. searches a fixed number of simulations over robot and target moves
   (:func:`~followbench_planners.rl.mcts.search`), scoring nodes with the follow reward and
   the value network of the follow mode and (nearest trained) distance;
4. commands the most visited root action (held until the next replanning).

While the target is not visible its state is propagated every step from the last sighting
along the prior-blended direction at the last seen speed (the paper: "propagated from
motion history using an LSTM-based human-action prior"; released ``runtime/strict_visible.py``).

Sources: *paper* = Appendix Alg. rl and Tab. appendixHyperparams; *released* =
MedlarTea/follow-bench ``socialRPF/follow_ahead_reaction/`` (``runtime/base.py``,
``runtime/plan_a.py``, ``runtime/fixed_speed.py``, ``runtime/fair_adapter.py``,
``mcts/*.py``); docs/planners-rl.md lists every parameter and fix.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from followbench.errors import FollowbenchError
from followbench.params import ParamSpec
from followbench.types import FloatArray, Observation
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception
from followbench_planners.rl.costmap import Costmap, CostmapConfig
from followbench_planners.rl.mcts import ROBOT_ACTIONS, TreeConfig, action_command, search
from followbench_planners.rl.models import HISTORY, ActionPrior, ValueNet, load_prior, load_value
from followbench_planners.rl.task import mirror_right, task_mode, value_features

__all__ = ["RL_PARAMS", "RLPlanner"]

#: s; the window of ``human_speed=recent``
RECENT_SPEED_S = 3.0

_REL = "released MedlarTea/follow-bench follow_ahead_reaction"

RL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="simulations",
        type="int",
        default=200,
        low=1,
        high=100000,
        help="MCTS simulations (leaf expansions) per replanning, a fixed budget (ours: the release searched "
        "0.15 s of wall time, paper Tab. appendixHyperparams tau, so its decisions depended on the machine)",
    ),
    ParamSpec(
        name="wave",
        type="int",
        default=8,
        low=1,
        high=256,
        help="leaves expanded per vectorised batch (ours; 1 = the sequential search)",
    ),
    ParamSpec(
        name="replan_period_s",
        type="float",
        default=0.2,
        low=0.01,
        high=5.0,
        help=f"s; replanning period, the action is held in between ({_REL} runtime/base.py: 5 Hz)",
    ),
    ParamSpec(
        name="tree_dt_s",
        type="float",
        default=0.2,
        low=0.01,
        high=2.0,
        help="s; duration of one robot or target move in the tree (paper Tab. appendixHyperparams dt)",
    ),
    ParamSpec(
        name="gamma",
        type="float",
        default=0.9,
        low=0.0,
        high=1.0,
        help="discount of the backed-up values and of the value term (paper Tab. appendixHyperparams)",
    ),
    ParamSpec(
        name="ucb_c",
        type="float",
        default=2.0,
        low=0.0,
        high=100.0,
        help=f"UCB exploration constant ({_REL} mcts/search.py c_param)",
    ),
    ParamSpec(
        name="value_scale",
        type="float",
        default=0.1,
        low=0.0,
        high=10.0,
        help=f"leaf score r + gamma * value_scale * V ({_REL} mcts/search.py: V / 10)",
    ),
    ParamSpec(
        name="v_mps",
        type="float",
        default=1.0,
        low=0.05,
        high=5.0,
        help=f"m/s; speed of the straight/left/right actions ({_REL} runtime/fixed_speed.py)",
    ),
    ParamSpec(
        name="fast_factor",
        type="float",
        default=1.5,
        low=1.0,
        high=5.0,
        help=f"speed factor of the fast actions ({_REL} runtime/fixed_speed.py: 1.5 m/s)",
    ),
    ParamSpec(
        name="w_degps",
        type="float",
        default=45.0,
        low=1.0,
        high=360.0,
        help=f"deg/s; turn rate of the left/right actions ({_REL} runtime/base.py command_from_action)",
    ),
    ParamSpec(
        name="tree_motion",
        type="str",
        default="unicycle",
        choices=("unicycle", "released"),
        help="robot moves in the tree: unicycle = the executed command (w_degps * dt, acceleration limit; ours); "
        "released = the heading jumps by the action's 45 deg every move while the robot turns at 45 deg/s",
        released="released",
    ),
    ParamSpec(
        name="stop_action",
        type="bool",
        default=True,
        help="stop is one of the searched actions (ours, the paper's 7 actions); false = released: 6 moving "
        "actions, stop only when nothing is admissible",
        released=False,
    ),
    ParamSpec(
        name="reverse",
        type="str",
        default="give_way",
        choices=("give_way", "never", "always"),
        help="reversing moves (back, back-left, back-right at the fast speed, at most the robot's -v_min) join the "
        "searched actions: while the shared give-way check fires (the target walks into the robot; ours, "
        "docs/planners.md 'Giving way'), never (released: forward moves only) or always",
        released="never",
    ),
    ParamSpec(
        name="target_collision",
        type="bool",
        default=True,
        help="with avoid_target, the tree treats the target as a disk of robot circumradius + target radius + "
        "target_margin_m: robot moves into it are inadmissible, target moves into the robot are collisions "
        "scored collision_value (ours); false = released: only the safety zone (0.45 m behind a back-followed "
        "target, 0.43 m beside a side-followed one) keeps the robot off the target",
        released=False,
    ),
    ParamSpec(
        name="collision_value",
        type="float",
        default=-20.0,
        low=-1000.0,
        high=0.0,
        help="score of a tree node where the target walks into the robot (ours): below any follow reward "
        "(down to about -9 for a robot on the wrong side of the target) plus the scaled value",
    ),
    ParamSpec(
        name="human_turn_deg",
        type="float",
        default=10.0,
        low=0.0,
        high=90.0,
        help=f"deg; heading change of the target's left/right move per tree step ({_REL} human_angle)",
    ),
    ParamSpec(
        name="human_speed",
        type="str",
        default="observed",
        choices=("observed", "recent", "fixed"),
        help="target speed in the tree: its last measured speed (ours), the highest measured over the last "
        "3 s (recent: a target that stops and turns round walks on at its speed; ours) or human_speed_mps "
        "(released plan_a.py)",
        released="fixed",
    ),
    ParamSpec(
        name="give_way_speed",
        type="bool",
        default=True,
        help="while the shared give-way check fires (the target walks at the robot), the tree walks the target "
        "at its highest measured speed over the last 3 s: a target that has just turned round speeds up to "
        "its walking speed, not the low speed measured while it turned (ours; false = released: human_speed)",
        released=False,
    ),
    ParamSpec(
        name="human_speed_mps",
        type="float",
        default=0.6,
        low=0.0,
        high=5.0,
        help=f"m/s; target speed in the tree with human_speed=fixed ({_REL} runtime/plan_a.py)",
    ),
    ParamSpec(
        name="human_turn",
        type="str",
        default="observed",
        choices=("observed", "none"),
        help="target moves in the tree: left/straight/right by human_turn_deg on top of its measured turn rate "
        "(over the last replanning period, at most human_turn_rate_max_degps; ours) or around its current "
        "heading only (none, released mcts/navi_state.py)",
        released="none",
    ),
    ParamSpec(
        name="human_turn_rate_max_degps",
        type="float",
        default=180.0,
        low=0.0,
        high=1000.0,
        help="deg/s; bound of the measured target turn rate carried on in the tree (human_turn=observed; ours)",
    ),
    ParamSpec(
        name="face_weight",
        type="float",
        default=1.0,
        low=0.0,
        high=100.0,
        help="weight of the heading term of a node's reward: face_weight x (bearing of the target seen from the "
        "robot) / pi, scaled by min(1, distance to the desired pose / face_range_m) "
        "(ours; 0 = released: the reward and the value networks barely depend on the robot's heading)",
        released=0.0,
    ),
    ParamSpec(
        name="face_range_m",
        type="float",
        default=1.5,
        low=0.01,
        high=20.0,
        help="m; distance to the desired pose from which the heading term has its full weight (ours)",
    ),
    ParamSpec(
        name="human_selection",
        type="str",
        default="expectation",
        choices=("expectation", "ucb_prior"),
        help="target nodes: visit moves in proportion to the prior, an expectation (ours); ucb_prior = UCB x "
        "prior (released mcts/search.py), which favours unlikely moves when values are negative",
        released="ucb_prior",
    ),
    ParamSpec(
        name="value_input",
        type="str",
        default="human_frame",
        choices=("human_frame", "world_frame"),
        help="value network input: target-frame errors (paper: human-centred frame; released task_error) or "
        "the world-frame relative vector (released default relative_pose)",
        released="world_frame",
    ),
    ParamSpec(
        name="backup",
        type="str",
        default="weighted",
        choices=("weighted", "return", "released"),
        help="node value: the discount-weighted mean of the scores below it (ours), the mean discounted return "
        "of the paths to them, or released mcts/nodes.py: discounted sums / visits, which falls with depth",
        released="released",
    ),
    ParamSpec(
        name="safety_back_m",
        type="float",
        default=0.8,
        low=0.0,
        high=5.0,
        help=f"m; safety-zone radius, back following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="safety_back_offset_m",
        type="float",
        default=0.35,
        low=0.0,
        high=5.0,
        help=f"m; safety-zone centre ahead of the target, back following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="safety_side_m",
        type="float",
        default=0.5,
        low=0.0,
        high=5.0,
        help=f"m; safety-zone radius, side following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="safety_side_offset_m",
        type="float",
        default=0.25,
        low=0.0,
        high=5.0,
        help=f"m; safety-zone centre ahead of the target, side following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="reaction_back_m",
        type="float",
        default=1.05,
        low=0.0,
        high=5.0,
        help=f"m; reaction-zone radius, back following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="reaction_back_offset_m",
        type="float",
        default=0.40,
        low=0.0,
        high=5.0,
        help=f"m; reaction-zone centre ahead of the target, back following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="reaction_side_m",
        type="float",
        default=0.8,
        low=0.0,
        high=5.0,
        help=f"m; reaction-zone radius, side following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="reaction_side_offset_m",
        type="float",
        default=0.3,
        low=0.0,
        high=5.0,
        help=f"m; reaction-zone centre ahead of the target, side following ({_REL} runtime/base.py)",
    ),
    ParamSpec(
        name="reaction_penalty",
        type="float",
        default=0.5,
        low=0.0,
        high=100.0,
        help="score subtracted from a node whose robot is inside the reaction zone (ours; the release "
        "declares the zone but never reads it)",
        released=0.0,
    ),
    ParamSpec(
        name="escape",
        type="bool",
        default=True,
        help="a robot inside the safety zone or an occupied cell may take the moves that get it out (ours); "
        "false = released: every such move is inadmissible",
        released=False,
    ),
    ParamSpec(
        name="costmap_resolution_m",
        type="float",
        default=0.1,
        low=0.02,
        high=1.0,
        help=f"m; costmap cell ({_REL} runtime/framework.py)",
    ),
    ParamSpec(
        name="inflation_m",
        type="float",
        default=0.55,
        low=0.0,
        high=3.0,
        help=f"m; costmap inflation ({_REL} runtime/framework.py)",
    ),
    ParamSpec(
        name="probe_lookahead",
        type="float",
        default=7.0,
        low=1.0,
        high=20.0,
        help=f"a move is probed along this many times its length ({_REL} mcts/nodes.py any_obs)",
    ),
    ParamSpec(
        name="yaw_rate_limit_degps",
        type="float",
        default=0.0,
        low=0.0,
        high=10000.0,
        help=f"deg/s; the target heading used follows the measured one at most this fast, 0 = at once (ours: a "
        f"target that turns round walks at the robot while the limited heading still points sideways; {_REL} "
        "runtime/base.py: 10 deg per 0.1 s step)",
        released=100.0,
    ),
    ParamSpec(
        name="yaw_quantization_deg",
        type="float",
        default=0.0,
        low=0.0,
        high=90.0,
        help="deg; the target heading is rounded toward zero to this step, 0 = off (ours; released "
        "quantize_human_yaw 20 deg moves the following pose by up to 0.5 m at 1.5 m)",
        released=20.0,
    ),
    ParamSpec(
        name="prior_min_history",
        type="int",
        default=4,
        low=2,
        high=HISTORY,
        help=f"positions needed before the prior is evaluated (shorter histories are padded; {_REL} "
        "history_bootstrap_min_points); before that the target goes straight",
    ),
    ParamSpec(
        name="weights",
        type="str",
        default="",
        help="folder of retrained models (python -m followbench_planners.rl.train --out DIR); empty = the "
        "shipped ones (followbench_planners/rl/weights)",
    ),
    ParamSpec(
        name="execute",
        type="str",
        default="planned",
        choices=("planned", "previous"),
        help="command of a replanning step: the action just planned (ours) or the previous plan's "
        "(released: the command is taken before the search, one step late)",
        released="previous",
    ),
)


class _TaskValue:
    """The value network of a task: ``__call__(states (B, 6))``; for human-frame inputs also
    ``from_errors`` (the search's :func:`~followbench_planners.rl.task.local_errors`; the right
    side's errors mirrored: lateral and yaw errors change sign)."""

    __slots__ = ("distance_m", "from_errors", "from_features", "kind", "mode", "net", "right")

    def __init__(self, net: ValueNet, mode: str, distance_m: float, kind: str, right: bool) -> None:
        self.net, self.mode, self.distance_m, self.kind, self.right = net, mode, distance_m, kind, right
        self.from_errors = self._from_errors if kind == "human_frame" else None
        self.from_features = self._from_features if kind == "human_frame" else None

    def __call__(self, six: FloatArray) -> FloatArray:
        s = mirror_right(six) if self.right else six
        out: FloatArray = self.net(value_features(s, self.mode, self.distance_m, self.kind))
        return out

    def _from_errors(self, errors: tuple[FloatArray, ...]) -> FloatArray:
        _, _, lon_err, lat_err, yaw_err = errors
        if self.right:
            lat_err, yaw_err = -lat_err, -yaw_err
        out: FloatArray = self.net(np.stack((lon_err, lat_err, yaw_err), axis=-1))
        return out

    def _from_features(self, feats: FloatArray) -> FloatArray:
        """Values (float32) of the errors ``[lon_err, lat_err, yaw_err]`` ``(B, 3)`` (the array
        is the caller's scratch: the right side's signs are flipped in place)."""
        if self.right:
            feats[:, 1:] *= -1.0
        out: FloatArray = self.net.float32(feats)
        return out


def _single_threaded() -> None:
    """One intra-op thread for torch and for numpy's BLAS in this (worker) process: the
    search's small matrix products are 8-30x slower with two BLAS threads on a 2-core
    machine that is busy with other workers."""
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - the registry requires torch
        pass
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1, user_api="blas")
    except ImportError:  # pragma: no cover - scikit-learn brings threadpoolctl
        pass


class RLPlanner(FollowingPlanner):
    """MCTS over 7 discrete actions with A2C value networks and an LSTM target-move prior."""

    name: ClassVar[str] = "rl"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "RL-based: MCTS with A2C value networks and an LSTM human-action prior"
    params: ClassVar[tuple[ParamSpec, ...]] = COMMON_PARAMS + RL_PARAMS

    def on_reset(self) -> None:
        assert self.context is not None
        follow = self.context.follow
        if follow.mode == "front":
            raise FollowbenchError("rl: value networks exist for back and side following only (not front)")
        _single_threaded()
        p = self.p
        self._weights: Path | None = None
        if p["weights"]:
            self._weights = Path(p["weights"]).expanduser()
            if not self._weights.is_dir():
                raise FollowbenchError(f"rl: weights folder {p['weights']!r} does not exist")
        self._prior_net: ActionPrior = load_prior(self._weights)
        self._values: dict[str, ValueNet] = {}
        # load the episode's value network now (reset() has no per-call time limit, plan() does)
        self._value_fn("back" if follow.mode == "back" else "left_side", follow.distance_m)
        rs = self.context.robot
        self._tree_base = dict(
            simulations=p["simulations"],
            wave=p["wave"],
            dt_s=p["tree_dt_s"],
            gamma=p["gamma"],
            ucb_c=p["ucb_c"],
            collision_value=p["collision_value"],
            value_scale=p["value_scale"],
            v_mps=p["v_mps"],
            fast_factor=p["fast_factor"],
            w_radps=math.radians(p["w_degps"]),
            a_max_mps2=rs.a_max_mps2,
            motion=p["tree_motion"],
            stop_action=p["stop_action"],
            human_turn_rad=math.radians(p["human_turn_deg"]),
            face_weight=p["face_weight"],
            face_range_m=p["face_range_m"],
            human_selection=p["human_selection"],
            backup=p["backup"],
            reaction_penalty=p["reaction_penalty"],
            escape=p["escape"],
            probe_lookahead=p["probe_lookahead"],
        )
        self._cmd_cfg = TreeConfig(**self._tree_base)  # type: ignore[arg-type]
        self._costmap_cfg = CostmapConfig(resolution_m=p["costmap_resolution_m"], inflation_m=p["inflation_m"])
        self._history: deque[tuple[float, float]] = deque(maxlen=HISTORY)
        self._last_plan_t: float | None = None
        self._action: int | None = None  # the held action (None: stop)
        self._est: list[float] | None = None  # target x, y, heading used (m, m, rad)
        self._speed = 0.0
        self._speeds: deque[tuple[float, float]] = deque(maxlen=64)  # (t, measured speed) of visible steps
        self._yaw_rate = 0.0  # rad/s, measured target turn rate (0 while not visible)
        self._yaw_hist: deque[tuple[float, float]] = deque(maxlen=8)  # (t, measured heading) of visible steps
        self._path: FloatArray | None = None
        self._info: dict[str, float] = {}

    # ------------------------------------------------------------------ target state

    def _heading(self, measured: float, dt: float) -> float:
        """The heading used: rate-limited toward the measured one, optionally quantised."""
        prev = self._est[2] if self._est is not None else measured
        if self.p["yaw_rate_limit_degps"] <= 0.0:
            return self._quantize(measured)
        lim = math.radians(self.p["yaw_rate_limit_degps"]) * dt
        d = (measured - prev + math.pi) % (2.0 * math.pi) - math.pi
        return self._quantize(prev + max(-lim, min(lim, d)))

    def _quantize(self, yaw: float) -> float:
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        q = math.radians(self.p["yaw_quantization_deg"])
        if q <= 0.0:
            return yaw
        return math.copysign((abs(yaw) // q) * q, yaw)

    def _tree_speed(self, t: float, give_way: bool) -> float:
        """The target's speed in the tree (m/s), per ``human_speed`` and ``give_way_speed``."""
        mode = self.p["human_speed"]
        if give_way and self.p["give_way_speed"] and mode != "fixed":
            mode = "recent"
        if mode == "fixed":
            return float(self.p["human_speed_mps"])
        if mode == "recent":
            recent = [v for tk, v in self._speeds if t - tk <= RECENT_SPEED_S + 1e-9]
            return max([self._speed, *recent])
        return self._speed

    def _update_yaw_rate(self, t: float, measured: float) -> None:
        """The target's turn rate over the last replanning period from its measured headings
        (0 while it walks slower than 0.2 m/s, whose heading is noise), bounded."""
        if self._speed < 0.2:
            self._yaw_hist.clear()
            self._yaw_rate = 0.0
            return
        self._yaw_hist.append((t, measured))
        period = self.p["replan_period_s"]
        t0, h0 = self._yaw_hist[0]
        for tk, hk in self._yaw_hist:
            if t - tk >= period - 1e-6:
                t0, h0 = tk, hk
        if t - t0 <= 1e-9:
            self._yaw_rate = 0.0
            return
        rate = ((measured - h0 + math.pi) % (2.0 * math.pi) - math.pi) / (t - t0)
        lim = math.radians(self.p["human_turn_rate_max_degps"])
        self._yaw_rate = max(-lim, min(lim, rate))

    def prior(self) -> FloatArray:
        """The target-move prior (left, straight, right) of the current history."""
        h = list(self._history)
        if len(h) < self.p["prior_min_history"]:
            return np.array([0.0, 1.0, 0.0])
        hist = np.array(h)
        if len(hist) < HISTORY:
            # released bootstrap: extend backwards at the mean step
            step = (hist[-1] - hist[0]) / (len(hist) - 1)
            pad = hist[0] - step * np.arange(HISTORY - len(hist), 0, -1)[:, None]
            hist = np.vstack((pad, hist))
        return self._prior_net(hist)

    def _propagate(self, dt: float) -> None:
        """Advance the estimate of a target out of sight by one control step."""
        assert self._est is not None
        p = self.prior()
        turn = math.radians(self.p["human_turn_deg"]) * dt / self.p["tree_dt_s"]
        x, y, psi = self._est
        bx = p[0] * math.cos(psi + turn) + p[1] * math.cos(psi) + p[2] * math.cos(psi - turn)
        by = p[0] * math.sin(psi + turn) + p[1] * math.sin(psi) + p[2] * math.sin(psi - turn)
        if math.hypot(bx, by) < 1e-9:
            bx, by = math.cos(psi), math.sin(psi)
        yaw = math.atan2(by, bx)
        step = self._speed * dt
        self._est = [x + step * math.cos(yaw), y + step * math.sin(yaw), self._quantize(yaw)]

    # ------------------------------------------------------------------ control

    def _value_fn(self, mode: str, distance_m: float) -> _TaskValue:
        right = mode == "right_side"
        vmode = "left_side" if right else mode
        kind = self.p["value_input"]
        key = f"{kind}/{vmode}/{distance_m}"
        net = self._values.get(key)
        if net is None:
            net = self._values[key] = load_value(kind, vmode, distance_m, self._weights)
        return _TaskValue(net, vmode, distance_m, kind, right)

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        assert self.context is not None
        dt = obs.dt_s
        if per.target_visible and per.target_position is not None:
            tvel = per.target_velocity if per.target_velocity is not None else np.zeros(2)
            self._speed = float(math.hypot(tvel[0], tvel[1]))
            self._speeds.append((obs.t_s, self._speed))
            measured = per.target_heading if per.target_heading is not None else 0.0
            self._update_yaw_rate(obs.t_s, measured)
            self._est = [float(per.target_position[0]), float(per.target_position[1]), self._heading(measured, dt)]
        elif self._est is not None:
            self._yaw_rate = 0.0
            self._yaw_hist.clear()
            self._propagate(dt)
        elif per.target_position is not None:
            self._est = [float(per.target_position[0]), float(per.target_position[1]), per.target_heading or 0.0]
        else:
            return ControlOutput(0.0, 0.0)
        t = obs.t_s
        replan = self._last_plan_t is None or t - self._last_plan_t >= self.p["replan_period_s"] - 1e-6
        if replan:
            self._last_plan_t = t
            previous = self._action
            planned = self._plan(obs, per)
            self._action = planned
            act = previous if self.p["execute"] == "previous" else planned
        else:
            act = self._action
        v, w = action_command(self._cmd_cfg, act) if act is not None else (0.0, 0.0)
        info = dict(self._info)
        info["replanned"] = 1.0 if replan else 0.0
        return ControlOutput(v, w, path=self._path, info=info)

    def _plan(self, obs: Observation, per: Perception) -> int | None:
        assert self._est is not None and self.context is not None
        p = self.p
        self._history.append((self._est[0], self._est[1]))
        prior = self.prior()
        follow = obs.follow
        side = per.goal.side if per.goal is not None else None
        mode = task_mode(follow.mode, side if follow.mode == "side" else None)
        back = mode == "back"
        rb = obs.robot
        cm = Costmap.build(
            np.array([rb.x, rb.y]),
            per.points,
            np.asarray(per.humans.positions, float),
            np.asarray(per.humans.radii, float),
            range_max_m=obs.scan.range_max_m,
            config=self._costmap_cfg,
        )
        cfg = TreeConfig(
            **self._tree_base,  # type: ignore[arg-type]
            human_speed_mps=self._tree_speed(obs.t_s, per.give_way),
            human_yaw_rate_radps=self._yaw_rate if p["human_turn"] == "observed" else 0.0,
            safety_r_m=p["safety_back_m"] if back else p["safety_side_m"],
            safety_a_m=p["safety_back_offset_m"] if back else p["safety_side_offset_m"],
            reaction_r_m=p["reaction_back_m"] if back else p["reaction_side_m"],
            reaction_a_m=p["reaction_back_offset_m"] if back else p["reaction_side_offset_m"],
        )
        rs = self.context.robot
        rev = p["reverse"] == "always" or (p["reverse"] == "give_way" and per.give_way)
        rev_mps = min(p["v_mps"] * p["fast_factor"], -rs.v_min_mps)
        disk = p["target_collision"] and p["avoid_target"]
        cfg = replace(
            cfg,
            reverse=rev and rev_mps > 0.0,
            # giving way, the robot gets out of the target's path whichever way it then faces
            face_weight=0.0 if per.give_way else cfg.face_weight,
            reverse_mps=rev_mps,
            collision_radius_m=rs.circumradius_m + per.target_radius + p["target_margin_m"] if disk else 0.0,
        )
        root = np.array([rb.x, rb.y, rb.theta, rb.v, *self._est])
        res = search(
            root,
            cfg,
            mode=mode,
            distance_m=follow.distance_m,
            value_fn=self._value_fn(mode, follow.distance_m),
            prior=prior,
            costmap=cm,
        )
        self._path = res.path if len(res.path) > 1 else None
        chosen = res.action
        self._info = {
            "simulations": float(res.simulations),
            "nodes": float(res.nodes),
            "dead_ends": float(res.dead_ends),
            "tree_collisions": float(res.collisions),
            "reverse": 1.0 if cfg.reverse else 0.0,
            "depth": float(res.depth),
            "no_admissible": 0.0 if chosen is not None else 1.0,
            "action": float(chosen if chosen is not None else -1),
            "target_turn_rate_degps": math.degrees(cfg.human_yaw_rate_radps),
            "prior_left": float(prior[0]),
            "prior_straight": float(prior[1]),
            "prior_right": float(prior[2]),
        }
        if chosen is None:
            return None
        if not p["stop_action"] and ROBOT_ACTIONS[chosen] == "stop":  # pragma: no cover - not in the tree
            return None
        return chosen
