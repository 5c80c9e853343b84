"""Training the RL-based planner's models (the library behind ``python -m followbench_planners.rl.train``).

* The human-action prior: :func:`record_trajectories` runs scenarios of our simulator
  (crowds, layouts, target trajectories; the robot stands still) and records every person's
  position every 0.2 s (the planner's replanning period); :func:`prior_dataset` cuts them
  into 15-position histories labelled by the walker's next move: left / right when its
  heading turns by more than ``threshold_deg`` (half the tree's 10 deg move) over the next
  0.2 s, straight otherwise; :func:`train_prior` fits the LSTM by cross-entropy (Adam).
* The value networks: :func:`train_value` trains an A2C actor-critic (stable-baselines3,
  ``MlpPolicy``, ``net_arch=[128, 128]``, gamma 0.99, n_steps 5, learning rate 3e-4: the
  release's ``training/train_a2c_follow.py``) on a training environment
  (:mod:`~followbench_planners.rl.envs`) and keeps its critic as a
  :func:`~followbench_planners.rl.models.ValueMLP` state dict.

Everything is seeded: the same seed gives the same weights on the same machine (torch on
one thread).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from followbench.types import FloatArray, IntArray
from followbench_planners.rl.models import HISTORY, PriorLSTM, ValueMLP, canonical_history

__all__ = [
    "PRIOR_SCENARIOS",
    "Progress",
    "prior_dataset",
    "record_trajectories",
    "train_prior",
    "train_value",
]

#: scenarios whose people the prior learns from (name, parameters)
PRIOR_SCENARIOS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("parallel", {"humans": 15}),
    ("perpendicular", {"humans": 15}),
    ("circular", {"humans": 15}),
    ("random", {"humans": 15}),
    ("corridor", {"humans": 12}),
    ("doorway", {"humans": 8}),
    ("intersection", {"humans": 8}),
    ("cluttered", {"humans": 10, "obstacles": 10}),
    ("two-triangle", {}),
    ("two-square", {}),
    ("u-turn", {}),
    ("figure-eight", {}),
    ("l-turn-30", {}),
    ("l-turn-60", {}),
    ("back-and-forth", {}),
)


class Progress:
    """A one-line text progress bar on stderr: ``update(done)`` redraws at most every 0.5 s."""

    def __init__(self, total: int, label: str, *, stream: Any = None, width: int = 30) -> None:
        import sys

        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.t0 = time.monotonic()
        self._last = -1.0
        self.done = 0

    def update(self, done: int, force: bool = False) -> None:
        self.done = min(int(done), self.total)
        now = time.monotonic()
        if not force and now - self._last < 0.5 and self.done < self.total:
            return
        self._last = now
        frac = self.done / self.total
        el = now - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(frac * self.width)
        self.stream.write(
            f"\r{self.label} [{bar:<{self.width}}] {100 * frac:5.1f}% {self.done}/{self.total} "
            f"{_mmss(el)} elapsed, ETA {_mmss(eta)}"
        )
        self.stream.flush()

    def close(self) -> None:
        self.update(self.done, force=True)
        self.stream.write("\n")
        self.stream.flush()


def _mmss(s: float) -> str:
    if not math.isfinite(s):
        return "--:--"
    return f"{int(s) // 60:d}:{int(s) % 60:02d}"


# --------------------------------------------------------------------------- prior


def record_trajectories(
    scenarios: Sequence[tuple[str, dict[str, Any]]] = PRIOR_SCENARIOS,
    seeds: Sequence[int] = range(4),
    *,
    steps: int = 600,
    every: int = 2,
    follow: str = "back",
    on_episode: Callable[[int], None] | None = None,
) -> list[FloatArray]:
    """Every person's positions (T, 2), one every ``every`` simulator steps, from the
    scenarios for each seed (the robot stands still; a person's track ends when it stops)."""
    from followbench.runner import make_world
    from followbench.sim.simulator import ReferenceSimulator

    out: list[FloatArray] = []
    sim = ReferenceSimulator()
    n = 0
    for name, params in scenarios:
        for seed in seeds:
            world = make_world(name, {**params, "follow": follow}, int(seed)).obj
            res = sim.reset(world, int(seed))
            frames: list[FloatArray] = []
            ids: list[Any] = []
            for k in range(steps):
                if k % every == 0:
                    st = res.state
                    frames.append(np.vstack(([st.target.x, st.target.y], np.asarray(st.humans.positions))))
                    ids.append(tuple(int(i) for i in st.humans.ids))
                res = sim.step(0.0, 0.0)
            if len(set(ids)) == 1:  # the same people in every frame (they are never removed)
                arr = np.stack(frames)  # (T, P, 2)
                out.extend(arr[:, j].copy() for j in range(arr.shape[1]))
            n += 1
            if on_episode is not None:
                on_episode(n)
    return out


def prior_dataset(
    trajectories: Sequence[FloatArray],
    *,
    threshold_deg: float = 5.0,
    min_step_m: float = 0.04,
    max_per_track: int = 120,
    max_samples: int | None = None,
    rng: np.random.Generator | None = None,
) -> tuple[FloatArray, IntArray]:
    """Canonical histories (N, 15, 2) and labels (N,) 0 = left, 1 = straight, 2 = right.

    A sample ends at a position reached by a move of at least ``min_step_m`` and followed by
    one; its label is the turn between the two moves. At most ``max_per_track`` samples per
    track (evenly spaced), so a long, dull track does not dominate, and at most
    ``max_samples`` in all (a random subset, ``rng`` required)."""
    xs: list[FloatArray] = []
    ys: list[IntArray] = []
    thr = math.radians(threshold_deg)
    for tr in trajectories:
        tr = np.asarray(tr, float)
        if len(tr) < HISTORY + 1:
            continue
        d = np.diff(tr, axis=0)  # d[i] = tr[i+1] - tr[i]
        step = np.hypot(d[:, 0], d[:, 1])
        ang = np.arctan2(d[:, 1], d[:, 0])
        ends = np.arange(HISTORY - 1, len(tr) - 1)  # history tr[e-14 .. e], next move d[e]
        ok = (step[ends - 1] >= min_step_m) & (step[ends] >= min_step_m)
        ends = ends[ok]
        if len(ends) == 0:
            continue
        if len(ends) > max_per_track:
            ends = ends[np.linspace(0, len(ends) - 1, max_per_track).astype(int)]
        turn = (ang[ends] - ang[ends - 1] + math.pi) % (2 * math.pi) - math.pi
        lab = np.where(turn > thr, 0, np.where(turn < -thr, 2, 1))
        win = np.stack([tr[e - HISTORY + 1 : e + 1] for e in ends])
        xs.append(canonical_history(win))
        ys.append(lab.astype(np.int64))
    if not xs:
        return np.zeros((0, HISTORY, 2)), np.zeros(0, np.int64)
    x, y = np.concatenate(xs), np.concatenate(ys)
    if rng is not None:
        perm = rng.permutation(len(x))
        if max_samples is not None:
            perm = perm[:max_samples]
        x, y = x[perm], y[perm]
    return x, y


def train_prior(
    x: FloatArray,
    y: IntArray,
    *,
    seed: int = 0,
    epochs: int = 20,
    batch: int = 256,
    lr: float = 3e-3,
    val_fraction: float = 0.1,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fit the LSTM prior; returns its state dict and a record (losses per epoch, final
    train / validation cross-entropy and accuracy, class counts)."""
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    n = len(x)
    perm = rng.permutation(n)
    n_val = round(val_fraction * n) if n >= 20 else 0
    val, tr = perm[:n_val], perm[n_val:]
    xt = torch.tensor(x, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.int64)
    model = PriorLSTM()
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = torch.nn.CrossEntropyLoss()
    history: list[float] = []
    val_hist: list[float] = []

    def evaluate(idx: IntArray) -> tuple[float, float]:
        if len(idx) == 0:
            return float("nan"), float("nan")
        with torch.no_grad():
            z = model(xt[idx])
            return float(loss_fn(z, yt[idx])), float((z.argmax(1) == yt[idx]).float().mean())

    first = evaluate(tr)[0]
    for ep in range(epochs):
        order = tr[rng.permutation(len(tr))]
        total, count = 0.0, 0
        for i in range(0, len(order), batch):
            idx = order[i : i + batch]
            opt.zero_grad()
            loss = loss_fn(model(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            count += len(idx)
        history.append(total / max(count, 1))
        vl = evaluate(val)[0]
        val_hist.append(vl)
        if on_epoch is not None:
            on_epoch(ep + 1, history[-1], vl)
    tl, ta = evaluate(tr)
    vl, va = evaluate(val)
    state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    record = {
        "samples": int(n),
        "class_counts": {"left": int((y == 0).sum()), "straight": int((y == 1).sum()), "right": int((y == 2).sum())},
        "initial_loss": first,
        "epoch_train_loss": history,
        "epoch_val_loss": val_hist,
        "final_train_loss": tl,
        "final_val_loss": vl,
        "final_train_accuracy": ta,
        "final_val_accuracy": va,
    }
    return state, record


# --------------------------------------------------------------------------- value


class AbstractBatch:
    """``n`` copies of the release's abstract follow task stepped together in numpy (the
    dynamics of :class:`~followbench_planners.rl.envs.AbstractFollowEnv`, which needs
    gymnasium; this does not; with ``human_frame`` observations the 8 step directions are
    relative to the target's heading, as there). ``reset()`` / ``step(actions)`` return observations ``(n, 3)``,
    rewards, and whether each copy's episode just ended (it is then reset; the observation
    it ended in is ``last_obs``)."""

    HEADINGS = np.array([0.0, 7, 2, 3, 4, 5, 6, 1]) * (math.pi / 4)
    START_HEADINGS = np.arange(8) * (math.pi / 4)
    HUMAN_TURNS = np.array([0.0, math.pi / 8, -math.pi / 8, math.pi / 4, -math.pi / 4])
    n_actions = 16

    def __init__(
        self,
        mode: str,
        distance_m: float,
        n: int,
        *,
        value_input: str = "human_frame",
        seed: int = 0,
        max_steps: int = 100,
    ) -> None:
        self.mode, self.distance_m, self.value_input, self.n = mode, float(distance_m), value_input, int(n)
        self.max_steps = int(max_steps)
        self.world_m = 10.0
        self.init_min = max(0.5, self.distance_m - 0.5)
        self.init_max = self.distance_m + 1.0
        self.rng = np.random.default_rng(seed)
        self.s = np.zeros((self.n, 6))
        self.k = np.zeros(self.n, np.int64)
        self.last_obs = np.zeros((self.n, 3))

    def _obs(self) -> FloatArray:
        from followbench_planners.rl.task import value_features

        return value_features(self.s, self.mode, self.distance_m, self.value_input)

    def _reset_rows(self, rows: Any) -> None:
        from followbench_planners.rl.task import desired_local_point

        m = int(np.count_nonzero(rows))
        rng = self.rng
        margin = self.init_max + 1.0 + 0.5
        lo, hi = margin, max(self.world_m - margin, margin + 1e-6)
        h = rng.uniform(lo, hi, size=(m, 2))
        dlon, dlat = desired_local_point(self.mode, self.distance_m)
        radius = rng.uniform(0.0, max(0.6, self.init_max - self.init_min), size=m)
        ang = rng.uniform(-math.pi, math.pi, size=m)
        off = np.column_stack((dlon + radius * np.cos(ang), dlat + radius * np.sin(ang)))
        r = np.clip(h + off, 0.0, self.world_m)
        th = rng.choice(self.START_HEADINGS, size=m)
        self.s[rows] = np.column_stack((r, th, h, np.zeros(m)))
        self.k[rows] = 0

    def reset(self) -> FloatArray:
        self._reset_rows(np.ones(self.n, dtype=bool))
        return self._obs()

    def step(self, actions: IntArray) -> tuple[FloatArray, FloatArray, Any]:
        from followbench_planners.rl.task import follow_reward

        s, a = self.s, np.asarray(actions, np.int64)
        head = self.HEADINGS[a % 8]
        if self.value_input == "human_frame":
            head = head + s[:, 5]  # relative to the target's heading: all the observation knows
        step = np.where(a < 8, 0.5, 1.0)
        s[:, 2] = head
        s[:, 0:2] = np.clip(
            s[:, 0:2] + step[:, None] * np.column_stack((np.cos(head), np.sin(head))), 0.0, self.world_m
        )
        reward = follow_reward(s, self.mode, self.distance_m)
        psi = (s[:, 5] + self.rng.choice(self.HUMAN_TURNS, size=self.n) + math.pi) % (2 * math.pi) - math.pi
        s[:, 5] = psi
        s[:, 3:5] = np.clip(s[:, 3:5] + 0.5 * np.column_stack((np.cos(psi), np.sin(psi))), 0.0, self.world_m)
        self.k += 1
        done = self.k >= self.max_steps
        obs = self._obs()
        self.last_obs = obs.copy()
        if done.any():
            self._reset_rows(done)
            obs = self._obs()
        return obs, reward, done


def train_value_a2c(
    mode: str,
    distance_m: float,
    *,
    value_input: str = "human_frame",
    steps: int = 400_000,
    seed: int = 0,
    n_envs: int = 16,
    n_steps: int = 5,
    learning_rate: float = 7e-4,
    gamma: float = 0.99,
    vf_coef: float = 0.5,
    ent_coef: float = 0.0,
    max_grad_norm: float = 0.5,
    on_steps: Callable[[int], None] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A2C on :class:`AbstractBatch`, in torch, written after stable-baselines3's ``A2C``
    with ``MlpPolicy`` (separate policy and value MLPs 3 -> 128 -> 128, tanh, orthogonal
    initialisation with gains sqrt(2) / 0.01 / 1, RMSprop alpha 0.99 eps 1e-5, gradient norm
    clipped to 0.5, returns bootstrapped through time-limit ends, no advantage
    normalisation): one update per ``n_steps`` x ``n_envs`` steps, all of them vectorised.
    Returns the critic as a :func:`ValueMLP` state dict and a record like
    :func:`train_value`'s."""
    import torch
    from torch import nn

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    env = AbstractBatch(mode, distance_m, n_envs, value_input=value_input, seed=seed)
    critic = ValueMLP()
    actor = nn.Sequential(nn.Linear(3, 128), nn.Tanh(), nn.Linear(128, 128), nn.Tanh(), nn.Linear(128, env.n_actions))
    for net, last_gain in ((critic.net, 1.0), (actor, 0.01)):
        layers = [m for m in net if isinstance(m, nn.Linear)]
        for i, lin in enumerate(layers):
            nn.init.orthogonal_(lin.weight, gain=last_gain if i == len(layers) - 1 else math.sqrt(2))
            nn.init.zeros_(lin.bias)
    params = list(actor.parameters()) + list(critic.parameters())
    opt = torch.optim.RMSprop(params, lr=learning_rate, alpha=0.99, eps=1e-5, weight_decay=0)
    obs = torch.tensor(env.reset(), dtype=torch.float32)
    n_updates = max(1, int(steps) // (n_envs * n_steps))
    value_losses: list[float] = []
    ep_return = np.zeros(n_envs)
    episode_rewards: list[float] = []
    done_steps = 0
    for _ in range(n_updates):
        obs_b, act_b, rew_b, done_b = [], [], [], []
        for _t in range(n_steps):
            with torch.no_grad():
                logits = actor(obs)
                act = torch.multinomial(torch.softmax(logits, -1), 1, generator=gen)[:, 0]
            nobs, rew, done = env.step(act.numpy())
            rew_t = torch.tensor(rew, dtype=torch.float32)
            if done.any():  # time-limit ends: bootstrap with the value of the observation reached
                with torch.no_grad():
                    term = critic(torch.tensor(env.last_obs[done], dtype=torch.float32))[:, 0]
                rew_t[torch.from_numpy(done)] += gamma * term
            ep_return += rew
            for row in np.flatnonzero(done).tolist():
                episode_rewards.append(float(ep_return[row]))
                ep_return[row] = 0.0
            obs_b.append(obs)
            act_b.append(act)
            rew_b.append(rew_t)
            done_b.append(torch.from_numpy(done.astype(np.float32)))
            obs = torch.tensor(nobs, dtype=torch.float32)
        with torch.no_grad():
            ret = critic(obs)[:, 0]
        returns = []
        for t in reversed(range(n_steps)):
            ret = rew_b[t] + gamma * ret * (1.0 - done_b[t])
            returns.append(ret)
        returns.reverse()
        o = torch.cat(obs_b)
        a = torch.cat(act_b)
        r = torch.cat(returns)
        values = critic(o)[:, 0]
        logp = torch.log_softmax(actor(o), -1)
        adv = (r - values).detach()
        policy_loss = -(logp.gather(1, a[:, None])[:, 0] * adv).mean()
        value_loss = torch.nn.functional.mse_loss(r, values)
        entropy = -(logp.exp() * logp).sum(-1).mean()
        loss = policy_loss + vf_coef * value_loss - ent_coef * entropy
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
        opt.step()
        value_losses.append(float(value_loss.item()))
        done_steps += n_envs * n_steps
        if on_steps is not None and len(value_losses) % 50 == 0:
            on_steps(done_steps)
    if on_steps is not None:
        on_steps(int(steps))
    k = max(1, len(value_losses) // 100)
    last = episode_rewards[-20:]
    record = {
        "env": "abstract",
        "trainer": "followbench A2C (stable-baselines3 A2C semantics)",
        "steps": int(n_updates * n_envs * n_steps),
        "n_envs": int(n_envs),
        "n_steps": int(n_steps),
        "learning_rate": float(learning_rate),
        "gamma": float(gamma),
        "updates": len(value_losses),
        "initial_value_loss": float(np.mean(value_losses[:k])),
        "final_value_loss": float(np.mean(value_losses[-k:])),
        "final_episode_reward": float(np.mean(last)) if last else float("nan"),
        # the value loss in 20 equal blocks of updates (means), for a glance at the learning curve
        "value_loss_curve": [float(np.mean(b)) for b in np.array_split(np.array(value_losses), 20) if len(b)],
    }
    state = {k2: v.detach().clone() for k2, v in critic.state_dict().items()}
    return state, record


def make_env(kind: str, mode: str, distance_m: float, value_input: str) -> Any:
    """A training environment: ``abstract`` (the release's task) or ``sim`` (Follow-v0)."""
    from followbench_planners.rl.envs import AbstractFollowEnv, SimFollowEnv

    if kind == "abstract":
        return AbstractFollowEnv(mode, distance_m, value_input=value_input)
    if kind == "sim":
        if value_input != "human_frame":
            raise ValueError("the sim environment observes the human-frame errors only")
        return SimFollowEnv(mode, distance_m)
    raise ValueError(f"unknown training environment {kind!r} (abstract, sim)")


def train_value(
    kind: str,
    mode: str,
    distance_m: float,
    *,
    value_input: str = "human_frame",
    steps: int = 400_000,
    seed: int = 0,
    n_envs: int = 8,
    learning_rate: float = 3e-4,
    n_steps: int = 5,
    gamma: float = 0.99,
    on_steps: Callable[[int], None] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train an A2C actor-critic (stable-baselines3) and return its critic as a
    :func:`ValueMLP` state dict, plus a record (value losses of the first and last 1 % of
    the updates, the mean episode reward of the last 20 episodes).

    ``abstract`` runs ``n_envs`` copies of the task in one numpy step
    (:func:`~followbench_planners.rl.envs.abstract_vec_env`): an update every ``n_steps`` x
    ``n_envs`` steps (the release: one environment, an update every 5 steps, 100k steps =
    20k updates; here 400k steps = 10k updates of 40 samples). ``sim`` steps one simulator."""
    import torch
    from stable_baselines3 import A2C
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    torch.set_num_threads(1)
    if kind == "abstract":
        from followbench_planners.rl.envs import abstract_vec_env

        env: Any = abstract_vec_env(mode, distance_m, n_envs, value_input=value_input, seed=seed)
    else:
        env = Monitor(make_env(kind, mode, distance_m, value_input))
        env.reset(seed=seed)
    model = A2C(
        "MlpPolicy",
        env,
        gamma=gamma,
        n_steps=n_steps,
        learning_rate=learning_rate,
        ent_coef=0.0,
        vf_coef=0.5,
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": [128, 128]},
    )

    class _Track(BaseCallback):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.value_losses: list[float] = []
            self.episode_rewards: list[float] = []
            self._next = 500

        def _on_rollout_start(self) -> None:
            v = self.logger.name_to_value.get("train/value_loss")
            if v is not None and self.num_timesteps > 0:
                self.value_losses.append(float(v))

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                ep = info.get("episode")
                if ep is not None:
                    self.episode_rewards.append(float(ep["r"]))
            if on_steps is not None and self.num_timesteps >= self._next:
                self._next += 500
                on_steps(self.num_timesteps)
            return True

    cb = _Track()
    model.learn(total_timesteps=int(steps), callback=cb)
    if on_steps is not None:
        on_steps(int(steps))
    pol = model.policy
    vf = pol.mlp_extractor.value_net
    lin = [m for m in vf if isinstance(m, torch.nn.Linear)]
    if len(lin) != 2:
        raise RuntimeError(f"unexpected A2C value branch {vf}")
    critic = ValueMLP()
    sd = {
        "net.0.weight": lin[0].weight,
        "net.0.bias": lin[0].bias,
        "net.2.weight": lin[1].weight,
        "net.2.bias": lin[1].bias,
        "net.4.weight": pol.value_net.weight,
        "net.4.bias": pol.value_net.bias,
    }
    critic.load_state_dict({k: v.detach().clone().float() for k, v in sd.items()})
    losses = cb.value_losses
    k = max(1, len(losses) // 100)
    rewards = cb.episode_rewards[-20:]
    record = {
        "env": kind,
        "steps": int(steps),
        "n_envs": int(n_envs) if kind == "abstract" else 1,
        "n_steps": int(n_steps),
        "learning_rate": float(learning_rate),
        "gamma": float(gamma),
        "updates": len(losses),
        "initial_value_loss": float(np.mean(losses[:k])) if losses else float("nan"),
        "final_value_loss": float(np.mean(losses[-k:])) if losses else float("nan"),
        "final_episode_reward": float(np.mean(rewards)) if rewards else float("nan"),
    }
    state = {k2: v.detach().clone() for k2, v in critic.state_dict().items()}
    # sanity: the extracted critic equals the policy's value prediction
    with torch.no_grad():
        probe = torch.zeros((4, 3))
        probe[:, 0] = torch.linspace(-1.0, 1.0, 4)
        a = pol.predict_values(probe).reshape(-1)
        b = critic(probe).reshape(-1)
        if not torch.allclose(a, b, atol=1e-5):
            raise RuntimeError("extracted critic differs from the A2C value prediction")
    return state, record
