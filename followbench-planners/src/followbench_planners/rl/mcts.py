"""Monte Carlo tree search over robot and human moves (paper Appendix, Alg. rl).

The tree alternates a robot move (one of the 7 actions) and a target move (left, right,
straight), each ``dt_s`` (0.2 s) long. A node holds the state ``[rx, ry, rθ, rv, hx, hy,
hψ]``. One *simulation* selects a leaf from the root and expands it: all of its children at
once, each scored by ``R = r + γ · value_scale · V`` (the immediate follow reward plus the
discounted, scaled value network; released ``mcts/search.py``, ``evaluate_node``:
``r + V / 10 · γ``) and backed up to every ancestor: a node's visits count the evaluations
below it and its value sums, by default (``backup="return"``), their discounted returns
``r(node) + γ r(child) + ... + γ^k R`` (so its mean estimates its own return whatever the
depth below it), or (``backup="released"``, ``nodes.py``, ``backpropagate``) the
evaluations alone, ``γ^k R``: the mean of a much-explored node then falls with the depth of
its subtree, and the most visited root move is often the worst valued.

Selection (released ``compute_UCB``): at a robot node, the child with the highest
``Q + c sqrt(ln N / n)`` (``c = 2``); at a target node either the same UCB *times the
prior* of that move (``human_selection=ucb_prior``, released) or, by default
(``expectation``, ours), the move whose visit share lags its prior most
(``argmax p_i (N + 1) - n_i``): the target's moves are chance events, so a robot node's
value becomes the prior-weighted expectation over them. (UCB x prior favours *unlikely*
moves as soon as values are negative, and the follow reward often is.)

A robot move is admissible if the robot ends outside the target's safety zone and the
costmap probe of the move is free (released ``nodes.py``, ``is_safe_to_pass``); with
``escape`` a robot already inside the zone (or an occupied cell) may take moves that get
it out. A robot node whose every move is inadmissible is a dead end: its ancestors get
``dead_end_value`` once and it is not selected again. The budget is a fixed number of
simulations, never wall time (the release searched for 0.15 s of wall time), so the result
depends on the inputs only. Simulations run in waves of ``wave`` leaves whose expansions
are one vectorised evaluation (states, zones, costmap probes, rewards and one batched value
network call); within a wave, a leaf already picked (or a node whose children all are) is
not selectable, so a wave picks distinct leaves; ``wave=1`` is the sequential search.

The most visited root move is the answer (ties: the higher mean value, then the order
straight, fast straight, left, right, fast left, fast right, stop).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from followbench.types import BoolArray, FloatArray
from followbench_planners.rl.costmap import Costmap
from followbench_planners.rl.task import local_errors, reward_of_errors, zone_margin

__all__ = ["HUMAN_ACTIONS", "ROBOT_ACTIONS", "SearchResult", "TreeConfig", "action_command", "search"]

#: robot actions in the release's order (``define_robot_actions``) plus ``stop``
ROBOT_ACTIONS: tuple[str, ...] = ("fast_left", "fast_right", "fast_straight", "left", "right", "straight", "stop")
#: target moves in the release's order (``define_human_actions``)
HUMAN_ACTIONS: tuple[str, ...] = ("left", "right", "straight")
_SPEED = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0])  # 1 = fast (x fast_factor), 0 = normal, see _speeds
_TURN = np.array([1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0])
_HUMAN_TURN = np.array([1.0, -1.0, 0.0])
#: tie order of the final choice (position = rank)
_TIE_ORDER = ("straight", "fast_straight", "left", "right", "fast_left", "fast_right", "stop")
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
    human_turn_rad: float = math.radians(10.0)
    human_speed_mps: float = 0.6
    human_selection: str = "expectation"
    safety_r_m: float = 0.8
    safety_a_m: float = 0.35
    reaction_r_m: float = 1.05
    reaction_a_m: float = 0.40
    reaction_penalty: float = 0.5
    escape: bool = True
    probe_lookahead: float = 7.0
    probe_samples: int = 5
    dead_end_value: float = -5.0
    backup: str = "weighted"

    @property
    def n_actions(self) -> int:
        return 7 if self.stop_action else 6


def action_command(cfg: TreeConfig, action: int) -> tuple[float, float]:
    """The (v m/s, w rad/s) command of robot action ``action`` (released ``command_from_action``)."""
    name = ROBOT_ACTIONS[action]
    if name == "stop":
        return 0.0, 0.0
    v = cfg.v_mps * (cfg.fast_factor if name.startswith("fast") else 1.0)
    return v, cfg.w_radps * float(_TURN[action])


def _speeds(cfg: TreeConfig) -> FloatArray:
    s = np.where(_SPEED > 0, cfg.v_mps * cfg.fast_factor, cfg.v_mps)
    s[6] = 0.0
    return s[: cfg.n_actions]


@dataclass(slots=True)
class SearchResult:
    """The chosen root action (``None``: no admissible move), per-action root visits and
    mean values, the most visited line of robot positions (K, 2) and counters."""

    action: int | None
    visits: FloatArray
    values: FloatArray
    path: FloatArray
    simulations: int
    nodes: int
    dead_ends: int
    depth: int


class _Tree:
    """Flat node storage: states in one array, statistics in Python lists (the selection
    walks a few nodes per level; list indexing is faster than numpy scalars there)."""

    def __init__(self, root: FloatArray, capacity: int) -> None:
        self.x = np.empty((capacity, 7))
        self.x[0] = root
        self.n = 1
        self.parent = [-1]
        self.first = [-1]  # first child index, -1 = not expanded
        self.count = [0]
        self.visits = [1.0]
        self.value = [0.0]
        self.ok = [True]
        self.dead = [False]
        self.mover = [0]  # 0: the robot moves next, 1: the target moves next
        self.prior = [1.0]
        self.action = [-1]
        self.depth = [0]
        self.reward = [0.0]  # the node's immediate reward (score without the value term)
        self.weight = [1.0]  # sum of the discount weights of the evaluations counted (backup="weighted")
        self.norm = self.visits  # what a node's value sum is divided by: visits, or weight (weighted)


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
    ``from_errors``, that is called with :func:`~followbench_planners.rl.task.local_errors` of
    the states instead, which the search computes anyway); ``prior``: the target's
    move probabilities (left, straight, right); ``costmap``: obstacles (``None``: none)."""
    na = cfg.n_actions
    cap = 1 + cfg.simulations * max(na, 3)
    t = _Tree(np.asarray(root_state, float), cap)
    t.norm = t.weight if cfg.backup == "weighted" else t.visits
    p = np.asarray(prior, float)
    hprior = [float(p[0]), float(p[2]), float(p[1])]  # HUMAN_ACTIONS order: left, right, straight
    speeds, turns = _speeds(cfg), _TURN[:na]
    c_ucb = cfg.ucb_c
    ucb_prior = cfg.human_selection == "ucb_prior"
    sims = dead_ends = 0
    while sims < cfg.simulations:
        pending: set[int] = set()
        blocked: set[int] = set()
        leaves: list[int] = []
        while len(leaves) < cfg.wave and sims + len(leaves) < cfg.simulations:
            leaf = _select(t, pending, blocked, c_ucb, ucb_prior)
            if leaf < 0:
                break
            leaves.append(leaf)
            pending.add(leaf)
        if not leaves:
            break
        dead_ends += _expand(t, leaves, cfg, speeds, turns, hprior, mode, distance_m, value_fn, costmap)
        sims += len(leaves)
    return _result(t, cfg, sims, dead_ends)


def _select(t: _Tree, pending: set[int], blocked: set[int], c_ucb: float, ucb_prior: bool) -> int:
    """A leaf to expand (``-1``: nothing selectable in this wave)."""
    first, count, visits, value, ok, dead = t.first, t.count, t.visits, t.value, t.ok, t.dead
    if first[0] < 0 and 0 in pending:
        return -1
    node = 0
    while True:
        f = first[node]
        if f < 0:
            return node
        best, best_score = -1, -math.inf
        if t.mover[node] == 1 and not ucb_prior:
            total = 0.0
            for ch in range(f, f + count[node]):
                total += visits[ch]
            for ch in range(f, f + count[node]):
                if dead[ch] or ch in pending or ch in blocked:
                    continue
                score = t.prior[ch] * (total + 1.0) - visits[ch]
                if score > best_score:
                    best, best_score = ch, score
        else:
            log_n = math.log(visits[node])
            norm = t.norm
            for ch in range(f, f + count[node]):
                if not ok[ch] or dead[ch] or ch in pending or ch in blocked:
                    continue
                n = visits[ch]
                score = value[ch] / norm[ch] + c_ucb * math.sqrt(log_n / n)
                if ucb_prior:
                    score *= t.prior[ch]
                if score > best_score:
                    best, best_score = ch, score
        if best < 0:
            if node == 0:
                return -1
            blocked.add(node)
            node = 0
            continue
        node = best


def _expand(
    t: _Tree,
    leaves: list[int],
    cfg: TreeConfig,
    speeds: FloatArray,
    turns: FloatArray,
    hprior: list[float],
    mode: str,
    distance_m: float,
    value_fn: ValueFn,
    costmap: Costmap | None,
) -> int:
    """Expand ``leaves`` (all children, one vectorised evaluation); returns the dead ends."""
    robot = [leaf for leaf in leaves if t.mover[leaf] == 0]
    human = [leaf for leaf in leaves if t.mover[leaf] == 1]
    dt = cfg.dt_s
    na = len(speeds)
    blocks: list[FloatArray] = []
    oks: list[BoolArray] = []
    if robot:
        s = t.x[robot]  # (R, 7)
        new = np.repeat(s[:, None, :], na, axis=1)  # (R, A, 7)
        th = s[:, 2:3]
        if cfg.motion == "released":
            # the release's tree turns by the full action angle every step and moves along it
            th1 = th + turns[None, :] * cfg.released_turn_rad
            step = speeds[None, :] * dt
            new[..., 0] = s[:, 0:1] + step * np.cos(th1)
            new[..., 1] = s[:, 1:2] + step * np.sin(th1)
            new[..., 2] = th1
            new[..., 3] = speeds[None, :]
        else:
            v0 = s[:, 3:4]
            dv = cfg.a_max_mps2 * dt
            v1 = v0 + np.clip(speeds[None, :] - v0, -dv, dv)
            dth = turns[None, :] * (cfg.w_radps * dt)
            ds = 0.5 * (v0 + v1) * dt
            mid = th + 0.5 * dth
            new[..., 0] = s[:, 0:1] + ds * np.cos(mid)
            new[..., 1] = s[:, 1:2] + ds * np.sin(mid)
            new[..., 2] = th + dth
            new[..., 3] = v1
        flat = new.reshape(-1, 7)
        six = flat[:, [0, 1, 2, 4, 5, 6]]
        margin = zone_margin(six, cfg.safety_r_m, cfg.safety_a_m)
        ok = margin > 0.0
        if cfg.escape:
            before = np.repeat(zone_margin(s[:, [0, 1, 2, 4, 5, 6]], cfg.safety_r_m, cfg.safety_a_m), na)
            ok |= (before <= 0.0) & (margin > before)
        if costmap is not None:
            start = np.repeat(s[:, :2], na, axis=0)
            ok &= ~costmap.blocked(
                start, flat[:, :2], lookahead=cfg.probe_lookahead, samples=cfg.probe_samples, escape=cfg.escape
            )
        blocks.append(flat)
        oks.append(ok)
    if human:
        s = t.x[human]
        new = np.repeat(s[:, None, :], 3, axis=1)
        psi = s[:, 6:7] + _HUMAN_TURN[None, :] * cfg.human_turn_rad
        hstep = cfg.human_speed_mps * dt
        new[..., 4] = s[:, 4:5] + hstep * np.cos(psi)
        new[..., 5] = s[:, 5:6] + hstep * np.sin(psi)
        new[..., 6] = psi
        flat = new.reshape(-1, 7)
        blocks.append(flat)
        oks.append(np.ones(len(flat), dtype=bool))
    allx = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    allok = np.concatenate(oks) if len(oks) > 1 else oks[0]
    six = allx[:, [0, 1, 2, 4, 5, 6]]
    errors = local_errors(six, mode, distance_m)
    from_errors = getattr(value_fn, "from_errors", None)
    value = from_errors(errors) if from_errors is not None else value_fn(six)
    reward: FloatArray = reward_of_errors(errors, distance_m)
    if cfg.reaction_penalty > 0.0:
        inside = zone_margin(six, cfg.reaction_r_m, cfg.reaction_a_m) <= 0.0
        reward = reward - cfg.reaction_penalty * inside.astype(float)
    score: FloatArray = reward + (cfg.gamma * cfg.value_scale) * value
    # write the children, leaf by leaf, and back the evaluations up
    n0 = t.n
    m = len(allx)
    t.x[n0 : n0 + m] = allx
    t.n = n0 + m
    scores = score.tolist()
    rewards = reward.tolist()
    okl = allok.tolist()
    gamma = cfg.gamma
    backup = {"return": _backup_return, "weighted": _backup_weighted}.get(cfg.backup, _backup)
    dead_ends = 0
    pos = 0
    for leaf, k, mover_next in [(leaf, na, 1) for leaf in robot] + [(leaf, 3, 0) for leaf in human]:
        first = n0 + pos
        d = t.depth[leaf] + 1
        t.first[leaf] = first
        t.count[leaf] = k
        ch_ok = okl[pos : pos + k]
        ch_score = scores[pos : pos + k]
        t.parent.extend([leaf] * k)
        t.first.extend([-1] * k)
        t.count.extend([0] * k)
        t.visits.extend([1.0 if o else 0.0 for o in ch_ok])
        t.value.extend([sc if o else 0.0 for sc, o in zip(ch_score, ch_ok, strict=True)])
        t.ok.extend(ch_ok)
        t.dead.extend([False] * k)
        t.mover.extend([mover_next] * k)
        t.prior.extend(hprior if mover_next == 0 else [1.0] * k)
        t.action.extend(range(k))
        t.depth.extend([d] * k)
        t.reward.extend(rewards[pos : pos + k])
        t.weight.extend([1.0] * k)
        pos += k
        n_ok = sum(ch_ok)
        if n_ok:
            total = sum(sc for sc, o in zip(ch_score, ch_ok, strict=True) if o)
            backup(t, leaf, float(n_ok), total, gamma)
        else:
            dead_ends += 1
            t.dead[leaf] = True
            t.visits[leaf] += 1.0
            t.value[leaf] += cfg.dead_end_value
            t.weight[leaf] += 1.0
            backup(t, t.parent[leaf], 1.0, cfg.dead_end_value, gamma)
    return dead_ends


def _backup(t: _Tree, node: int, n: float, total: float, gamma: float) -> None:
    """Add ``n`` visits and ``total`` (discounted by distance) to ``node`` and its ancestors;
    ``node`` is at distance 1 from the evaluated nodes."""
    g = gamma
    visits, value, parent = t.visits, t.value, t.parent
    while node >= 0:
        visits[node] += n
        value[node] += total * g
        g *= gamma
        node = parent[node]


def _backup_weighted(t: _Tree, node: int, n: float, total: float, gamma: float) -> None:
    """The released discounted sums, with the discount weights summed beside them: a node's
    mean (value / weight) is then the discount-weighted average of the scores in its subtree."""
    g = gamma
    visits, value, weight, parent = t.visits, t.value, t.weight, t.parent
    while node >= 0:
        visits[node] += n
        value[node] += total * g
        weight[node] += n * g
        g *= gamma
        node = parent[node]


def _backup_return(t: _Tree, node: int, n: float, total: float, gamma: float) -> None:
    """Returns: each of the ``n`` evaluations below ``node`` (their scores sum to ``total``)
    gives every ancestor the discounted return of the path, ``r(ancestor) + γ r(next) + ... +
    γ^k score``, so a node's mean is an estimate of its own return whatever the depth below it."""
    visits, value, parent, reward = t.visits, t.value, t.parent, t.reward
    while node >= 0:
        total = n * reward[node] + gamma * total
        visits[node] += n
        value[node] += total
        node = parent[node]


def _result(t: _Tree, cfg: TreeConfig, sims: int, dead_ends: int) -> SearchResult:
    na = cfg.n_actions
    f = t.first[0]
    visits = np.zeros(na)
    values = np.full(na, np.nan)
    action: int | None = None
    if f >= 0:
        best_key: tuple[float, float, float] | None = None
        for i in range(na):
            ch = f + i
            if not t.ok[ch]:
                continue
            visits[i] = t.visits[ch]
            values[i] = t.value[ch] / t.norm[ch]
            if t.dead[ch]:
                continue
            key = (visits[i], values[i], -_PREFERENCE[ROBOT_ACTIONS[i]])
            if best_key is None or key > best_key:
                best_key, action = key, i
    # the most visited line: robot positions after each robot move
    pts = [t.x[0, :2].copy()]
    node = 0
    while t.first[node] >= 0:
        fc = t.first[node]
        kids = [c for c in range(fc, fc + t.count[node]) if t.ok[c]]
        if not kids:
            break
        node = max(kids, key=lambda c: (t.visits[c], -c))
        if t.mover[node] == 1:
            pts.append(t.x[node, :2].copy())
    return SearchResult(
        action=action,
        visits=visits,
        values=values,
        path=np.array(pts),
        simulations=sims,
        nodes=t.n,
        dead_ends=dead_ends,
        depth=max(t.depth),
    )
