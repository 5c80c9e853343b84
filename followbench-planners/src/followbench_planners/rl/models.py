"""The RL-based planner's two learned models: value networks and the human-action prior.

* :class:`ValueMLP` (torch): the critic of an A2C actor-critic, an MLP 3 -> 128 -> 128 -> 1
  with tanh (stable-baselines3's ``MlpPolicy`` value branch with ``net_arch=[128, 128]``,
  as the release trains it: MedlarTea/follow-bench,
  ``socialRPF/follow_ahead_reaction/training/train_a2c_follow.py``). One per follow mode
  (back, left side) and distance (1.0, 1.5, 2.0, 2.5 m) and value input
  (:func:`~followbench_planners.rl.task.value_features`).
* :class:`PriorLSTM` (torch): the human-action prior, an LSTM over the target's last 15
  positions (one every 0.2 s) and a linear layer giving the probabilities of its next move
  being left / straight / right (the release's ``models/human_prob_dist.py``, whose
  weights, ``assets/human_prob.pth``, are a pickled module; ours are trained in the project,
  ``python -m followbench_planners.rl.train``).

The trained weights ship in ``followbench_planners/rl/weights/`` as torch state dicts, loaded
with ``torch.load(..., weights_only=True)`` (no pickled code), beside ``manifest.json``
(the training command, seed, library versions and final losses). The planner evaluates the
networks in numpy, without torch's per-call overhead for the search's small batches: the value
network in float32 (:class:`ValueNet`; a float64 ``tanh`` cost six times as much, and the
float32 network made the same 100 decisions in ``benchmarks/bench_rl.py --budgets``;
:meth:`ValueNet.float64` is the float64 reference), the prior in float64 (:class:`ActionPrior`,
once per replanning). ``tests/planners/test_rl.py`` checks the numpy forwards against torch's.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from followbench.errors import FollowbenchError
from followbench.types import FloatArray

__all__ = [
    "DISTANCES",
    "HISTORY",
    "VALUE_MODES",
    "ActionPrior",
    "PriorLSTM",
    "ValueMLP",
    "ValueNet",
    "canonical_history",
    "load_prior",
    "load_value",
    "manifest",
    "value_file",
    "weights_dir",
]

#: following distances with a trained value network (m)
DISTANCES: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5)
#: task modes with a trained value network (right side uses the mirrored left side)
VALUE_MODES: tuple[str, ...] = ("back", "left_side")
#: history length of the prior (positions, one per replanning step)
HISTORY = 15
HIDDEN = 128
PRIOR_HIDDEN = 32


def weights_dir() -> Path:
    """The package folder that holds the shipped weights."""
    return Path(str(resources.files("followbench_planners.rl") / "weights"))


def distance_tag(distance_m: float) -> str:
    return f"{float(distance_m):.1f}".replace(".", "p")


def value_file(value_input: str, mode: str, distance_m: float) -> str:
    """File name of a value network: ``value_{input}_{mode}_{1p5}.pt``."""
    return f"value_{value_input}_{mode}_{distance_tag(distance_m)}.pt"


PRIOR_FILE = "prior_lstm.pt"


def manifest(folder: Path | None = None) -> dict[str, Any]:
    """The weights' manifest (training command, seed, versions, final losses)."""
    path = (folder or weights_dir()) / "manifest.json"
    if not path.exists():
        return {}
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def _torch() -> Any:
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise FollowbenchError("the rl planner needs torch: pip install 'followbench-planners[torch]'") from exc
    return torch


def _modules() -> tuple[type, type]:
    """The torch module classes (defined lazily: importing this module needs no torch)."""
    return _torch_classes()


@lru_cache(maxsize=1)
def _torch_classes() -> tuple[type, type]:
    torch = _torch()
    nn = torch.nn

    class _ValueMLP(nn.Module):  # type: ignore[misc,name-defined]
        """Critic 3 -> 128 -> 128 -> 1, tanh (SB3 MlpPolicy value branch, net_arch [128, 128])."""

        def __init__(self, n_in: int = 3, hidden: int = HIDDEN) -> None:
            super().__init__()
            self.net = nn.Sequential(
                nn.Linear(n_in, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 1)
            )

        def forward(self, x: Any) -> Any:
            return self.net(x)

    class _PriorLSTM(nn.Module):  # type: ignore[misc,name-defined]
        """LSTM(2 -> 32) over the canonical history, linear 32 -> 3 logits (left, straight, right)."""

        def __init__(self, hidden: int = PRIOR_HIDDEN) -> None:
            super().__init__()
            self.lstm = nn.LSTM(2, hidden, 1, batch_first=True)
            self.fc = nn.Linear(hidden, 3)

        def forward(self, x: Any) -> Any:
            out, _ = self.lstm(x)
            return self.fc(out[:, -1, :])

    return _ValueMLP, _PriorLSTM


def ValueMLP(**kw: Any) -> Any:  # noqa: N802 - a factory standing in for the lazily defined class
    """A new (untrained) torch critic module."""
    return _modules()[0](**kw)


def PriorLSTM(**kw: Any) -> Any:  # noqa: N802
    """A new (untrained) torch prior module (outputs logits; softmax gives the prior)."""
    return _modules()[1](**kw)


def _load_state(path: Path) -> dict[str, FloatArray]:
    torch = _torch()
    if not path.exists():
        raise FollowbenchError(
            f"rl: model file {path.name} is missing from {path.parent} "
            "(retrain: python -m followbench_planners.rl.train)"
        )
    state = torch.load(path, map_location="cpu", weights_only=True)
    return {k: v.detach().cpu().double().numpy() for k, v in state.items()}


class ValueNet:
    """A value network in numpy: ``__call__(features (B, 3)) -> (B,)`` in float32 (the search's
    evaluation: a float64 ``tanh`` costs six times a float32 one, and torch's per-call overhead
    exceeds the whole product at the search's batch sizes), :meth:`float64` the same network
    in float64 (the reference)."""

    __slots__ = ("_b", "_b32", "_w", "_w32", "name")

    def __init__(self, state: dict[str, FloatArray], name: str = "") -> None:
        self._w = [np.ascontiguousarray(state[f"net.{i}.weight"].T) for i in (0, 2, 4)]
        self._b = [state[f"net.{i}.bias"] for i in (0, 2, 4)]
        self._w32 = [w.astype(np.float32) for w in self._w]
        self._b32 = [b.astype(np.float32) for b in self._b]
        self.name = name

    def __call__(self, x: FloatArray) -> FloatArray:
        out: FloatArray = self.float32(x).astype(np.float64)
        return out

    def float32(self, x: FloatArray) -> FloatArray:
        """The values ``(B,)`` as float32 (the search multiplies them by a float64 scale)."""
        w, b = self._w32, self._b32
        h = np.asarray(x, np.float32) @ w[0]
        h += b[0]
        np.tanh(h, out=h)
        h = h @ w[1]
        h += b[1]
        np.tanh(h, out=h)
        out: FloatArray = (h @ w[2])[..., 0]
        out += b[2]
        return out

    def float64(self, x: FloatArray) -> FloatArray:
        """The network in float64 (weights loaded as float32, evaluated in float64)."""
        w, b = self._w, self._b
        h = np.asarray(x, float) @ w[0]
        h += b[0]
        np.tanh(h, out=h)
        h = h @ w[1]
        h += b[1]
        np.tanh(h, out=h)
        out: FloatArray = (h @ w[2] + b[2])[..., 0]
        return out


def canonical_history(history: FloatArray) -> FloatArray:
    """Positions ``(..., T, 2)`` relative to the last one and rotated so that the last
    displacement points along +x (the mean displacement if the last is zero; no rotation if
    the walker stood still): left/straight/right are then the same input wherever the walker
    heads (the release fed world-frame offsets)."""
    h = np.asarray(history, float)
    rel = h - h[..., -1:, :]
    step = h[..., -1, :] - h[..., -2, :]
    mean = (h[..., -1, :] - h[..., 0, :]) / max(h.shape[-2] - 1, 1)
    use = np.where((np.hypot(step[..., 0], step[..., 1]) > 1e-6)[..., None], step, mean)
    ang = np.arctan2(use[..., 1], use[..., 0])
    ang = np.where(np.hypot(use[..., 0], use[..., 1]) > 1e-6, ang, 0.0)
    c, s = np.cos(ang)[..., None], np.sin(ang)[..., None]
    out = np.empty_like(rel)
    out[..., 0] = c * rel[..., 0] + s * rel[..., 1]
    out[..., 1] = -s * rel[..., 0] + c * rel[..., 1]
    return out


def _sigmoid(x: FloatArray) -> FloatArray:
    out: FloatArray = 0.5 * (1.0 + np.tanh(0.5 * x))
    return out


class ActionPrior:
    """The human-action prior in float64 numpy: ``__call__(history (T, 2) or (B, T, 2))``
    gives ``(3,)`` or ``(B, 3)`` probabilities of left, straight, right."""

    __slots__ = ("_b", "_fc_b", "_fc_w", "_hidden", "_w_hh", "_w_ih")

    def __init__(self, state: dict[str, FloatArray]) -> None:
        self._w_ih = np.ascontiguousarray(state["lstm.weight_ih_l0"].T)
        self._w_hh = np.ascontiguousarray(state["lstm.weight_hh_l0"].T)
        self._b = state["lstm.bias_ih_l0"] + state["lstm.bias_hh_l0"]
        self._fc_w = np.ascontiguousarray(state["fc.weight"].T)
        self._fc_b = state["fc.bias"]
        self._hidden = self._w_hh.shape[0]

    def logits(self, x: FloatArray) -> FloatArray:
        """Logits ``(B, 3)`` of canonical histories ``(B, T, 2)``."""
        n = self._hidden
        b = x.shape[0]
        h = np.zeros((b, n))
        c = np.zeros((b, n))
        xi = x @ self._w_ih + self._b  # (B, T, 4n): input part of every step at once
        for t in range(x.shape[1]):
            g = xi[:, t] + h @ self._w_hh
            i, f = _sigmoid(g[:, :n]), _sigmoid(g[:, n : 2 * n])
            gg, o = np.tanh(g[:, 2 * n : 3 * n]), _sigmoid(g[:, 3 * n :])
            c = f * c + i * gg
            h = o * np.tanh(c)
        out: FloatArray = h @ self._fc_w + self._fc_b
        return out

    def __call__(self, history: FloatArray) -> FloatArray:
        h = np.asarray(history, float)
        single = h.ndim == 2
        x = canonical_history(h[None] if single else h)
        z = self.logits(x)
        z = z - z.max(axis=-1, keepdims=True)
        e = np.exp(z)
        p: FloatArray = e / e.sum(axis=-1, keepdims=True)
        return p[0] if single else p


@lru_cache(maxsize=64)
def _cached_value(folder: str, name: str) -> ValueNet:
    return ValueNet(_load_state(Path(folder) / name), name=name)


@lru_cache(maxsize=8)
def _cached_prior(folder: str) -> ActionPrior:
    return ActionPrior(_load_state(Path(folder) / PRIOR_FILE))


def nearest_distance(distance_m: float) -> float:
    """The trained distance closest to ``distance_m`` (ties: the smaller)."""
    return min(DISTANCES, key=lambda d: (abs(d - distance_m), d))


def load_value(value_input: str, mode: str, distance_m: float, folder: Path | None = None) -> ValueNet:
    """The value network for a task mode (``back``/``left_side``) and the nearest trained
    distance, loaded once per process."""
    if mode not in VALUE_MODES:
        raise FollowbenchError(f"rl: no value network for task mode {mode!r} (trained: {', '.join(VALUE_MODES)})")
    name = value_file(value_input, mode, nearest_distance(distance_m))
    return _cached_value(str(folder or weights_dir()), name)


def load_prior(folder: Path | None = None) -> ActionPrior:
    """The human-action prior, loaded once per process."""
    return _cached_prior(str(folder or weights_dir()))


def exact_distance(distance_m: float) -> bool:
    return any(math.isclose(distance_m, d, abs_tol=1e-9) for d in DISTANCES)
