"""Monte Carlo tree search over robot and human moves (paper Appendix, Alg. rl).

The tree alternates a robot move (one of the 7 actions, plus 3 reversing ones while the robot
gives way) and a target move (left, right, straight), each ``dt_s`` (0.2 s) long. A node holds
the state ``[rx, ry, rθ, rv, hx, hy, hψ]``. One *simulation* selects a leaf from the root and
expands it: all of its children at once, each scored by ``R = r + γ · value_scale · V`` (the
immediate follow reward plus the discounted, scaled value network; released
``mcts/search.py``, ``evaluate_node``: ``r + V / 10 · γ``) and backed up to every ancestor: a
node's visits count the evaluations below it and its value is, by default
(``backup="weighted"``), their discount-weighted mean ``Σ γ^k R / Σ γ^k``; ``backup="return"``
backs up discounted path returns ``r(node) + γ r(child) + ... + γ^k R``; ``backup="released"``
(``nodes.py``, ``backpropagate``) divides the discounted sums ``Σ γ^k R`` by the visits, so
the mean of a much-explored node falls with the depth of its subtree.

Selection (released ``compute_UCB``): at a robot node, the child with the highest ``Q + c
sqrt(ln N / n)`` (``c = 2``), with ``Q`` the child's mean; at a target node either the same UCB
*times the prior* of that move (``human_selection=ucb_prior``, released) or, by default
(``expectation``, ours), the move whose visit share lags its prior most (``argmax p_i (N + 1) -
n_i``): the target's moves are chance events, so a robot node's value becomes the prior-weighted expectation over them.

A robot move is admissible if the robot ends outside the target's safety zone, farther than
``collision_radius_m`` from the target (ours; 0 = off, the release) and the costmap probe of
the move is free (released ``nodes.py``, ``is_safe_to_pass``); with ``escape`` a robot already
inside the zone or the disk (or on an occupied cell) may take moves that get it out. A target
move that brings the target within ``collision_radius_m`` of the robot is a collision: a
terminal node scored ``collision_value`` (the target does not yield), re-backed-up whenever it
is selected again. A robot node whose every move is inadmissible is a dead end: its ancestors
get ``dead_end_value`` once and it is not selected again. The budget is a fixed number of
simulations, never wall time (the release searched for 0.15 s of wall time), so the result
depends on the inputs only.

Implementation: the tree is a set of preallocated numpy arrays (states, parents, first child,
visits, value sums, flags; children of a node are contiguous). Simulations run in waves of
``wave`` leaves: the scores of every node's children are computed for the whole tree in one
vectorised pass, the leaves are picked one after the other by walking those scores (a leaf
already picked, or a node whose selectable children all are, is skipped, so a wave picks
distinct leaves), then all are expanded together: one vectorised evaluation of their children's
motion, zones, costmap probes, rewards and values, and one vectorised back-up along their
paths. ``wave=1`` is the sequential search.

The most visited root move is the answer (ties: the higher mean value, then the order
straight, fast straight, left, right, fast left, fast right, stop, reverse, reverse left,
reverse right).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from followbench.types import BoolArray, FloatArray, IntArray
from followbench_planners.rl.costmap import Costmap
from followbench_planners.rl.task import MODE_OFFSET, facing_penalty

__all__ = ["HUMAN_ACTIONS", "ROBOT_ACTIONS", "SearchResult", "TreeConfig", "action_command", "search"]

#: robot actions in the release's order (``define_robot_actions``), then ``stop`` and the reversing
#: moves (searched only with ``TreeConfig.reverse``)
ROBOT_ACTIONS: tuple[str, ...] = (
    "fast_left",
    "fast_right",
    "fast_straight",
    "left",
    "right",
    "straight",
    "stop",
    "reverse_left",
    "reverse_right",
    "reverse",
)
#: target moves in the release's order (``define_human_actions``)
HUMAN_ACTIONS: tuple[str, ...] = ("left", "right", "straight")
_TURN = np.array([1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 0.0])
_HUMAN_TURN = np.array([1.0, -1.0, 0.0])
#: tie order of the final choice (position = rank)
_TIE_ORDER = (
    "straight",
    "fast_straight",
    "left",
    "right",
    "fast_left",
    "fast_right",
    "stop",
    "reverse",
    "reverse_left",
    "reverse_right",
)
_PREFERENCE = {a: i for i, a in enumerate(_TIE_ORDER)}

ValueFn = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True, slots=True, kw_only=True)
class TreeConfig:
    """Search parameters (see the planner's parameters for their sources)."""

    simulations: int = 200
    wave: int = 8
    dt_s: float = 0.2
    gamma: float = 0.9
    ucb_c: float = 2.0
    value_scale: float = 0.1
    v_mps: float = 1.0
    fast_factor: float = 1.5
    w_radps: float = math.radians(45.0)
    a_max_mps2: float = 2.0
    motion: str = "unicycle"
    released_turn_rad: float = math.radians(45.0)
    stop_action: bool = True
    reverse: bool = False
    reverse_mps: float = 1.0
    human_turn_rad: float = math.radians(10.0)
    human_speed_mps: float = 0.6
    human_yaw_rate_radps: float = 0.0
    face_weight: float = 0.0
    face_range_m: float = 1.5
    human_selection: str = "expectation"
    safety_r_m: float = 0.8
    safety_a_m: float = 0.35
    reaction_r_m: float = 1.05
    reaction_a_m: float = 0.40
    reaction_penalty: float = 0.5
    collision_radius_m: float = 0.0
    collision_value: float = -20.0
    escape: bool = True
    probe_lookahead: float = 7.0
    probe_samples: int = 5
    dead_end_value: float = -5.0
    backup: str = "weighted"

    @property
    def actions(self) -> tuple[int, ...]:
        """Indices into :data:`ROBOT_ACTIONS` of the searched robot moves, in child order."""
        acts = list(range(6))
        if self.stop_action:
            acts.append(6)
        if self.reverse:
            acts.extend((7, 8, 9))
        return tuple(acts)

    @property
    def n_actions(self) -> int:
        return len(self.actions)


def action_command(cfg: TreeConfig, action: int) -> tuple[float, float]:
    """The (v m/s, w rad/s) command of robot action ``action`` (released ``command_from_action``)."""
    name = ROBOT_ACTIONS[action]
    if name == "stop":
        return 0.0, 0.0
    if name.startswith("reverse"):
        v = -cfg.reverse_mps
    else:
        v = cfg.v_mps * (cfg.fast_factor if name.startswith("fast") else 1.0)
    return v, cfg.w_radps * float(_TURN[action])


def _speeds(cfg: TreeConfig) -> FloatArray:
    return np.array([action_command(cfg, a)[0] for a in cfg.actions])


@dataclass(slots=True)
class SearchResult:
    """The chosen root action (``None``: no admissible move), per-action root visits and
    mean values (indexed like :data:`ROBOT_ACTIONS`; moves not searched: 0 and NaN), the most
    visited line of robot positions (K, 2) and counters."""

    action: int | None
    visits: FloatArray
    values: FloatArray
    path: FloatArray
    simulations: int
    nodes: int
    dead_ends: int
    depth: int
    collisions: int = 0


class _Tree:
    """Flat node storage in preallocated arrays; the children of a node are contiguous, from
    ``first[node]`` (``-1``: not expanded), ``count[node]`` of them; ``firstl``/``countl``
    mirror ``first``/``count`` as Python lists for the selection walk. Robot and target moves
    alternate from the root (the robot's move), so a node at an odd depth is a target node."""

    __slots__ = (
        "clear",
        "count",
        "countl",
        "dead",
        "first",
        "firstl",
        "hpar",
        "maxdepth",
        "n",
        "ok",
        "parent",
        "prior",
        "reward",
        "score",
        "sel",
        "terminal",
        "value",
        "visits",
        "weight",
        "x",
    )

    def __init__(self, root: FloatArray, capacity: int) -> None:
        self.x = np.empty((capacity, 7))
        self.x[0] = root
        self.n = 1
        self.parent = np.full(capacity, -1, np.int64)
        self.first = np.full(capacity, -1, np.int64)
        self.count = np.zeros(capacity, np.int64)
        self.firstl = [-1] * capacity
        self.countl = [0] * capacity
        self.maxdepth = 0
        self.hpar = np.zeros(capacity, bool)  # the node is a target move (its parent is a target node)
        self.visits = np.zeros(capacity)
        self.visits[0] = 1.0
        self.value = np.zeros(capacity)
        self.weight = np.ones(capacity)  # discount weights of the evaluations counted (backup="weighted")
        self.ok = np.zeros(capacity, bool)
        self.ok[0] = True
        self.sel = np.zeros(capacity, bool)  # selectable: admissible and not a dead end
        self.sel[0] = True
        self.dead = np.zeros(capacity, bool)
        self.terminal: set[int] = set()  # target moves into the robot
        self.prior = np.ones(capacity)
        self.reward = np.zeros(capacity)  # the node's immediate reward (score without the value term)
        self.score = np.zeros(capacity)  # the node's own score R
        self.clear = np.zeros(capacity)  # robot clearance: min(safety-zone margin, gap to the collision disk)


def search(
    root_state: FloatArray,
    cfg: TreeConfig,
    *,
    mode: str,
    distance_m: float,
    value_fn: ValueFn,
    prior: FloatArray,
    costmap: Costmap | None,
) -> SearchResult:
    """Search from ``root_state`` ``[rx, ry, rθ, rv, hx, hy, hψ]`` with the robot to move.

    ``mode``/``distance_m``: the task (:mod:`~followbench_planners.rl.task`); ``value_fn``:
    states ``(B, 6)`` ``[rx, ry, rθ, hx, hy, hψ]`` -> values ``(B,)`` (if it has a method
    ``from_features``, that is called with the target-frame errors ``[lon_err, lat_err,
    yaw_err]`` ``(B, 3)`` of the states instead, which the search computes anyway, else
    ``from_errors`` with :func:`~followbench_planners.rl.task.local_errors`); ``prior``: the
    target's move probabilities (left, straight, right); ``costmap``: obstacles (``None``: none)."""
    na = cfg.n_actions
    cap = 1 + cfg.simulations * max(na, 3)
    t = _Tree(np.asarray(root_state, float), cap)
    ctx = _Context(cfg, mode, distance_m, value_fn, prior, costmap)
    t.clear[0] = ctx.evaluate(t.x[:1])[2][0]
    sims = dead_ends = collisions = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        while sims < cfg.simulations:
            scores = _child_scores(t, ctx)
            pending: set[int] = set()
            leaves: list[int] = []
            paths: list[list[int]] = []
            while len(leaves) < cfg.wave and sims + len(leaves) < cfg.simulations:
                path = _select(t, scores, pending)
                if path is None:
                    break
                leaves.append(path[-1])
                paths.append(path)
                pending.add(path[-1])
            if not leaves:
                break
            d, c = _expand(t, leaves, paths, ctx)
            dead_ends += d
            collisions += c
            sims += len(leaves)
    return _result(t, cfg, sims, dead_ends, collisions)


class _Context:
    """Per-search constants: the task, the move tables, the evaluation of child states, and
    index tables reused by every wave."""

    __slots__ = (
        "acts",
        "cfg",
        "costmap",
        "distance_m",
        "dlat",
        "dlon",
        "dth",
        "from_errors",
        "from_features",
        "gpow_arr",
        "hprior",
        "mode",
        "offset",
        "reward_consts",
        "speeds",
        "tables",
        "turns",
        "value_fn",
    )

    def __init__(
        self,
        cfg: TreeConfig,
        mode: str,
        distance_m: float,
        value_fn: ValueFn,
        prior: FloatArray,
        costmap: Costmap | None,
    ) -> None:
        self.cfg = cfg
        self.mode, self.distance_m = mode, float(distance_m)
        self.offset = MODE_OFFSET[mode]
        self.dlon, self.dlat = _desired(mode, self.distance_m)
        self.value_fn = value_fn
        self.from_features = getattr(value_fn, "from_features", None)
        self.from_errors = getattr(value_fn, "from_errors", None)
        self.costmap = costmap
        p = np.asarray(prior, float)
        self.hprior = np.array([p[0], p[2], p[1]])  # HUMAN_ACTIONS order: left, right, straight
        self.acts = np.array(cfg.actions)
        self.speeds = _speeds(cfg)
        self.turns = _TURN[self.acts]
        self.dth = self.turns * (cfg.w_radps * cfg.dt_s)
        self.gpow_arr = _powers(cfg.gamma, 3 + 2 * cfg.simulations)  # gamma^k by repeated products
        d = self.distance_m
        self.reward_consts = (
            max(0.25, d - 1.25),  # min_safe
            max(0.25, d - 0.5),  # near_low
            d + 0.5,  # near_high
            d + 3.5,  # far
            max(d, 1.0),  # scale
            max(0.5, d - 0.7),  # near
        )
        self.tables: dict[tuple[int, int], tuple[IntArray, FloatArray]] = {}

    def table(self, nr: int, nh: int) -> tuple[IntArray, FloatArray]:
        """For a wave expanding ``nr`` robot and ``nh`` target nodes: each child's parent position
        in the wave's list of expanded nodes, and the children's priors."""
        tab = self.tables.get((nr, nh))
        if tab is None:
            which, slot, human, _ = _wave_table(len(self.acts), nr, nh)
            prior = np.ones(len(which))
            prior[human] = self.hprior[slot[human]]
            tab = self.tables[(nr, nh)] = (which, prior)
        return tab

    def bounds(self, nr: int, nh: int) -> IntArray:
        """The first child of each expanded node in the wave's children (``reduceat`` bounds)."""
        return _wave_table(len(self.acts), nr, nh)[3]

    def evaluate(self, x: FloatArray) -> tuple[tuple[FloatArray, ...], FloatArray, FloatArray]:
        """Target-frame errors ``(dist, bearing error deg, lon_err, lat_err, yaw_err)``
        (:func:`~followbench_planners.rl.task.local_errors`), the immediate reward
        (:func:`~followbench_planners.rl.task.reward_of_errors` less the reaction-zone penalty)
        and the clearance of states ``(M, 7)``, sharing their subexpressions."""
        cfg = self.cfg
        rx = x[:, 0] - x[:, 4]
        ry = x[:, 1] - x[:, 5]
        psi = x[:, 6]
        c, s = np.cos(psi), np.sin(psi)
        lon_err = rx * c
        lon_err += ry * s
        lon_err -= self.dlon
        lat_err = ry * c
        lat_err -= rx * s
        lat_err -= self.dlat
        dist = np.hypot(rx, ry)
        beta = np.arctan2(ry, rx)
        diff = psi + self.offset
        diff -= beta
        _wrap_(diff)
        np.abs(diff, out=diff)
        diff *= 180.0 / math.pi
        yaw_err = x[:, 2] - psi
        _wrap_(yaw_err)
        alpha = beta - psi
        ca, sa = np.cos(alpha), np.sin(alpha)
        a, r = cfg.safety_a_m, cfg.safety_r_m
        clear = dist - (a * ca + np.sqrt(r * r - (a * sa) ** 2))
        if cfg.collision_radius_m > 0.0:
            np.minimum(clear, dist - cfg.collision_radius_m, out=clear)
        errors = (dist, diff, lon_err, lat_err, yaw_err)
        reward = self._reward(errors)
        if cfg.face_weight > 0.0:
            reward -= facing_penalty(rx, ry, x[:, 2], lon_err, lat_err, cfg.face_weight, cfg.face_range_m)
        if cfg.reaction_penalty > 0.0:
            a, r = cfg.reaction_a_m, cfg.reaction_r_m
            inside = dist - (a * ca + np.sqrt(r * r - (a * sa) ** 2)) <= 0.0
            reward -= cfg.reaction_penalty * inside
        return errors, reward, clear

    def _reward(self, errors: tuple[FloatArray, ...]) -> FloatArray:
        """:func:`~followbench_planners.rl.task.reward_of_errors` with fewer array operations
        (the same values; ``tests/planners/test_rl.py`` compares them)."""
        min_safe, near_low, near_high, far, scale, near = self.reward_consts
        d = self.distance_m
        dist, diff, lon_err, lat_err, yaw_err = errors
        # the distance term: 0.5 (0.5 - |dist - d|) in the band, linear outside it, -1 beyond
        r_d = np.abs(dist - d)
        np.subtract(0.5, r_d, out=r_d)
        r_d *= 0.5
        r_d = np.where(dist < near_low, dist - near_low, r_d)
        r_d = np.where(dist > near_high, -0.25 * (dist - near_low), r_d)
        if min_safe < near_low:
            r_d[dist == min_safe] = 0.0  # the release's value at the boundary itself
        r_d[(dist > far) | (dist < min_safe)] = -1.0
        r_d /= 2.0
        r_d += 0.500000001
        r_o = 25.0 - diff
        r_o /= 25.0
        alon = np.abs(lon_err)
        alat = np.abs(lat_err)
        shaping = np.minimum(alon / scale, 2.0)
        shaping *= -0.20
        shaping -= 0.20 * np.minimum(alat / scale, 2.0)
        shaping += 0.08 * (1.0 - np.minimum(np.abs(yaw_err) / (0.5 * math.pi), 2.0))
        # 0.55 min((near - dist) / near, 1.5) closer than near (0 otherwise: max(near - dist, 0) is 0)
        shaping -= 0.55 * np.minimum(np.maximum(near - dist, 0.0) / near, 1.5)
        box = 0.35 * scale
        ok = (alon < box) & (alat < box) & (np.abs(dist - d) < 0.5) & (diff < 25.0)
        shaping += 0.25 * ok
        r_d += r_o
        r_d += shaping
        return r_d


@functools.lru_cache(maxsize=16)
def _powers(gamma: float, n: int) -> FloatArray:
    """``gamma^k`` for k = 0 .. n by repeated products (read-only)."""
    g = [1.0]
    for _ in range(n):
        g.append(g[-1] * gamma)
    out = np.array(g)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=1024)
def _wave_table(na: int, nr: int, nh: int) -> tuple[IntArray, IntArray, BoolArray, IntArray]:
    """Per child of a wave of ``nr`` robot and ``nh`` target expansions: the position of its
    parent among them, its slot among its siblings, whether it is a target move; and the first
    child of each expansion."""
    which = np.concatenate((np.repeat(np.arange(nr), na), nr + np.repeat(np.arange(nh), 3))).astype(np.int64)
    slot = np.concatenate((np.tile(np.arange(na), nr), np.tile(np.arange(3), nh))).astype(np.int64)
    human = np.arange(len(which)) >= nr * na
    bounds = np.concatenate((na * np.arange(nr), nr * na + 3 * np.arange(nh))).astype(np.int64)
    for a in (which, slot, human, bounds):
        a.setflags(write=False)
    return which, slot, human, bounds


def _wrap_(a: FloatArray) -> None:
    """:func:`~followbench_planners.rl.task.wrap` in place."""
    a += np.pi
    np.remainder(a, 2.0 * np.pi, out=a)
    a -= np.pi


def _desired(mode: str, d: float) -> tuple[float, float]:
    if mode == "back":
        return -d, 0.0
    if mode == "left_side":
        return 0.0, d
    if mode == "right_side":
        return 0.0, -d
    return d, 0.0


def _child_scores(t: _Tree, ctx: _Context) -> list[float]:
    """Selection score of every node as a child of its parent (``-inf``: not selectable)."""
    cfg = ctx.cfg
    n = t.n
    if n == 1:
        return [-math.inf]
    par = t.parent[1:n]
    vis = t.visits[1:n]
    norm = t.weight[1:n] if cfg.backup == "weighted" else vis
    score = t.value[1:n] / norm
    lnp = np.log(t.visits[:n])[par]
    lnp /= vis
    np.sqrt(lnp, out=lnp)
    lnp *= cfg.ucb_c
    score += lnp
    hpar = t.hpar[1:n]
    if cfg.human_selection == "ucb_prior":
        score = np.where(hpar, score * t.prior[1:n], score)
    else:
        total = np.bincount(par, weights=vis, minlength=n)[par].astype(float, copy=False)
        total += 1.0
        total *= t.prior[1:n]
        total -= vis
        score = np.where(hpar, total, score)
    score[~t.sel[1:n]] = -np.inf
    out: list[float] = [-math.inf]
    out.extend(score.tolist())
    return out


def _select(t: _Tree, scores: list[float], pending: set[int]) -> list[int] | None:
    """The path (root .. leaf) to a leaf to expand (``None``: nothing selectable in this wave).
    A leaf picked in this wave (in ``pending``), or a node all of whose selectable children
    were (blocked), is skipped: their ``scores`` are set to ``-inf`` in place for the rest of
    the wave."""
    first, count = t.firstl, t.countl
    if first[0] < 0:
        return None if 0 in pending else [0]
    path = [0]
    node = 0
    while True:
        f = first[node]
        if f < 0:
            return path
        best, best_score = -1, -math.inf
        for ch in range(f, f + count[node]):
            sc = scores[ch]
            if sc > best_score:
                best, best_score = ch, sc
        if best < 0:
            if node == 0:
                return None
            scores[node] = -math.inf  # blocked for this wave
            path = [0]
            node = 0
            continue
        node = best
        path.append(node)
        if first[node] < 0:
            scores[node] = -math.inf  # picked: not selectable again in this wave
            return path


def _expand(t: _Tree, leaves: list[int], paths: list[list[int]], ctx: _Context) -> tuple[int, int]:
    """Expand ``leaves`` (all children, one vectorised evaluation; terminal leaves back their
    own score up again); returns the dead ends and the target collisions created."""
    cfg = ctx.cfg
    terminal = t.terminal
    term = [leaf for leaf in leaves if leaf in terminal]
    robot = [leaf for leaf, p in zip(leaves, paths, strict=True) if len(p) % 2 == 1 and leaf not in terminal]
    human = [leaf for leaf, p in zip(leaves, paths, strict=True) if len(p) % 2 == 0 and leaf not in terminal]
    leaf_path = dict(zip(leaves, paths, strict=True))
    dt = cfg.dt_s
    na = len(ctx.acts)
    nr, nh = len(robot), len(human)
    k = nr * na
    m = k + nh * 3
    n0 = t.n
    expanded = robot + human
    new = t.x[n0 : n0 + m]
    if m:
        which, prior = ctx.table(nr, nh)
        new[...] = t.x[expanded][which]
    if nr:
        blk = new[:k].reshape(nr, na, 7)
        s = blk[:, 0, :]  # each robot leaf's state (copied into all its children)
        th = s[:, 2:3]
        if cfg.motion == "released":
            # the release's tree turns by the full action angle every step and moves along it
            th1 = th + ctx.turns[None, :] * cfg.released_turn_rad
            step = ctx.speeds[None, :] * dt
            blk[..., 0] += step * np.cos(th1)
            blk[..., 1] += step * np.sin(th1)
            blk[..., 2] = th1
            blk[..., 3] = ctx.speeds[None, :]
        else:
            v0 = s[:, 3:4].copy()
            dv = cfg.a_max_mps2 * dt
            dvs = ctx.speeds[None, :] - v0
            np.maximum(dvs, -dv, out=dvs)
            np.minimum(dvs, dv, out=dvs)
            v1 = v0 + dvs
            ds = 0.5 * (v0 + v1) * dt
            mid = th + 0.5 * ctx.dth[None, :]
            blk[..., 0] += ds * np.cos(mid)
            blk[..., 1] += ds * np.sin(mid)
            blk[..., 2] += ctx.dth[None, :]
            blk[..., 3] = v1
    if nh:
        blk = new[k:].reshape(nh, 3, 7)
        psi = blk[:, 0, 6:7] + _HUMAN_TURN[None, :] * cfg.human_turn_rad
        if cfg.human_yaw_rate_radps != 0.0:
            psi += cfg.human_yaw_rate_radps * dt  # the measured turn rate carried on
        hstep = cfg.human_speed_mps * dt
        blk[..., 4] += hstep * np.cos(psi)
        blk[..., 5] += hstep * np.sin(psi)
        blk[..., 6] = psi
    errors, reward, clear = ctx.evaluate(new)
    ok = np.ones(m, bool)
    if nr:
        rok = clear[:k] > 0.0
        if cfg.escape:
            before = t.clear[robot].repeat(na)
            rok |= (before <= 0.0) & (clear[:k] > before)
        if ctx.costmap is not None:
            start = t.x[robot, :2].repeat(na, axis=0)
            rok &= ~ctx.costmap.blocked(
                start, new[:k, :2], lookahead=cfg.probe_lookahead, samples=cfg.probe_samples, escape=cfg.escape
            )
        ok[:k] = rok
    ncoll = 0
    if nh and cfg.collision_radius_m > 0.0:
        # the target walks into the robot: its disk reaches the robot (errors[0]: their distance)
        collided = np.zeros(m, bool)
        collided[k:] = errors[0][k:] <= cfg.collision_radius_m
        ncoll = int(np.count_nonzero(collided))
        need = ok & ~collided if ncoll else ok
    else:
        collided = None
        need = ok
    # the value network only where a score is used: admissible robot moves, target moves not ending in a collision
    nneed = int(np.count_nonzero(need))
    score = reward.copy()
    if nneed:
        allof = nneed == m
        if ctx.from_features is not None:
            feats = np.empty((m, 3), np.float32)
            feats[:, 0] = errors[2]
            feats[:, 1] = errors[3]
            feats[:, 2] = errors[4]
            v = ctx.from_features(feats if allof else feats[need])
        elif ctx.from_errors is not None:
            v = ctx.from_errors(errors if allof else tuple(e[need] for e in errors))
        else:
            six = new[:, [0, 1, 2, 4, 5, 6]]
            v = ctx.value_fn(six if allof else six[need])
        scaled = np.float64(cfg.gamma * cfg.value_scale) * v
        if allof:
            score += scaled
        else:
            score[need] += scaled
    if ncoll:
        assert collided is not None
        score[collided] = cfg.collision_value
    # write the children
    idx = slice(n0, n0 + m)
    t.n = n0 + m
    okm = np.where(ok, score, 0.0)
    if m:
        ex = np.asarray(expanded)
        par = ex[which]
        t.parent[idx] = par
        t.prior[idx] = prior
        t.ok[idx] = ok
        t.sel[idx] = ok
        t.visits[idx] = ok
        t.value[idx] = okm
        t.reward[idx] = reward
        t.score[idx] = score
        t.clear[idx] = clear
        if ncoll:
            assert collided is not None
            terminal.update((n0 + np.flatnonzero(collided)).tolist())
        t.maxdepth = max(t.maxdepth, max(len(leaf_path[leaf]) for leaf in expanded))
        t.hpar[n0 + k : n0 + m] = True
        firstl, countl = t.firstl, t.countl
        starts = list(range(n0, n0 + k, na)) + list(range(n0 + k, n0 + m, 3))
        for leaf, f in zip(expanded, starts, strict=True):
            firstl[leaf] = f
        for leaf in robot:
            countl[leaf] = na
        for leaf in human:
            countl[leaf] = 3
        t.first[ex] = starts
        t.count[ex] = [na] * nr + [3] * nh
    # the evaluations to back up, leaf by leaf: (n, total) from the leaf's parent upward (the
    # leaf's own children are at distance 1 from the leaf), or a dead end / terminal
    if m:
        bounds = ctx.bounds(nr, nh)
        n_ok = np.add.reduceat(ok, bounds, dtype=float).tolist()
        totals = np.add.reduceat(okm, bounds).tolist()
    else:
        n_ok, totals = [], []
    return _backup_all(t, ctx, expanded, n_ok, totals, term, leaf_path), ncoll


def _backup_all(
    t: _Tree,
    ctx: _Context,
    expanded: list[int],
    n_ok: list[float],
    totals: list[float],
    term: list[int],
    leaf_path: dict[int, list[int]],
) -> int:
    """Back up the expansions (and re-evaluated terminals) of a wave; returns the dead ends."""
    cfg = ctx.cfg
    ups: list[list[int]] = []  # per evaluation: the nodes it is added to (leaf first), the discount power of
    starts: list[int] = []  # the first, the count and the sum of the scores
    ns: list[float] = []
    tots: list[float] = []
    dead_ends = 0
    ret_items: list[tuple[int, float, float]] = []
    for leaf, n, total in zip(expanded, n_ok, totals, strict=True):
        path = leaf_path[leaf]
        if n > 0.0:
            start = 1  # the leaf is at distance 1 from its evaluated children
        else:
            dead_ends += 1
            t.dead[leaf] = True
            t.sel[leaf] = False
            n, total = 1.0, cfg.dead_end_value
            start = 0  # the leaf itself counts its dead end undiscounted, its ancestors from distance 1
        if cfg.backup == "return":
            ret_items.append((leaf, n, total) if start == 1 else (-leaf - 1, n, total))
            continue
        ups.append(path[::-1])
        starts.append(start)
        ns.append(n)
        tots.append(total)
    for leaf in term:
        path = leaf_path[leaf]
        sc = float(t.score[leaf])
        if cfg.backup == "return":
            ret_items.append((-leaf - 1, 1.0, sc))
            continue
        ups.append(path[::-1])
        starts.append(0)
        ns.append(1.0)
        tots.append(sc)
    if ups:
        lens = np.array([len(u) for u in ups])
        idx = np.fromiter(itertools.chain.from_iterable(ups), np.int64, count=int(lens.sum()))
        # discount power per entry: position along its path plus its start
        first = lens.cumsum() - lens
        first -= starts
        k = np.arange(len(idx)) - first.repeat(lens)
        g = ctx.gpow_arr[k]
        nrep = np.array(ns).repeat(lens)
        np.add.at(t.visits, idx, nrep)
        np.add.at(t.value, idx, np.array(tots).repeat(lens) * g)
        if cfg.backup == "weighted":
            np.add.at(t.weight, idx, nrep * g)
    for item, n, total in ret_items:
        if item >= 0:
            _backup_return(t, item, n, total, cfg.gamma)
        else:
            node = -item - 1
            t.visits[node] += n
            t.value[node] += total
            _backup_return(t, int(t.parent[node]), n, total, cfg.gamma)
    return dead_ends


def _backup_return(t: _Tree, node: int, n: float, total: float, gamma: float) -> None:
    """Returns: each of the ``n`` evaluations below ``node`` (their scores sum to ``total``)
    gives every ancestor the discounted return of the path, ``r(ancestor) + γ r(next) + ... +
    γ^k score``, so a node's mean is an estimate of its own return whatever the depth below it."""
    visits, value, parent, reward = t.visits, t.value, t.parent, t.reward
    while node >= 0:
        total = n * float(reward[node]) + gamma * total
        visits[node] += n
        value[node] += total
        node = int(parent[node])


def _result(t: _Tree, cfg: TreeConfig, sims: int, dead_ends: int, collisions: int) -> SearchResult:
    acts = cfg.actions
    f = int(t.first[0])
    visits = np.zeros(len(ROBOT_ACTIONS))
    values = np.full(len(ROBOT_ACTIONS), np.nan)
    norm = t.weight if cfg.backup == "weighted" else t.visits
    action: int | None = None
    if f >= 0:
        best_key: tuple[float, float, float] | None = None
        for i, a in enumerate(acts):
            ch = f + i
            if not t.ok[ch]:
                continue
            visits[a] = t.visits[ch]
            values[a] = t.value[ch] / norm[ch]
            if t.dead[ch]:
                continue
            key = (visits[a], values[a], -_PREFERENCE[ROBOT_ACTIONS[a]])
            if best_key is None or key > best_key:
                best_key, action = key, a
    # the most visited line: robot positions after each robot move
    pts = [t.x[0, :2].copy()]
    node = 0
    robot_to_move = True
    while t.first[node] >= 0:
        fc = int(t.first[node])
        kids = [c for c in range(fc, fc + int(t.count[node])) if t.ok[c]]
        if not kids:
            break
        node = max(kids, key=lambda c: (t.visits[c], -c))
        if robot_to_move:
            pts.append(t.x[node, :2].copy())
        robot_to_move = not robot_to_move
    return SearchResult(
        action=action,
        visits=visits,
        values=values,
        path=np.array(pts),
        simulations=sims,
        nodes=t.n,
        dead_ends=dead_ends,
        depth=t.maxdepth,
        collisions=collisions,
    )
