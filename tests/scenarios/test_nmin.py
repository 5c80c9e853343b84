"""followbench.nmin: N_min / N_max, the cache, and targets finishing their routes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import followbench.nmin as nmin
from followbench.scenario import build_instance
from followbench_scenarios import ALL_SCENARIOS, PAPER_SCENARIOS

BY_NAME = {cls.name: cls for cls in ALL_SCENARIOS}


def _has_simulator() -> bool:
    try:
        from followbench.sim.simulator import ReferenceSimulator  # noqa: F401
    except Exception:
        return False
    return True


needs_simulator = pytest.mark.skipif(not _has_simulator(), reason="followbench.sim.simulator not available")

#: Released code's N_min (the `-m` values of its eval configs) at the released settings.
RELEASED = {
    "two-triangle": 700,
    "two-square": 830,
    "figure-eight": 630,
    "u-turn": 520,
    "back-and-forth": 520,
    "l-turn-30": 520,
    "l-turn-45": 520,
    "l-turn-60": 520,
}


def test_protocol_steps() -> None:
    traj = build_instance(BY_NAME["u-turn"], {}, 0)
    crowd = build_instance(BY_NAME["random"], {}, 0)
    assert nmin.protocol_steps(traj, 300) == 300
    assert nmin.protocol_steps(crowd, 300) == 600
    w = nmin.with_protocol_steps(
        crowd.__class__(**{**{f: getattr(crowd, f) for f in crowd.__slots__}, "n_min_steps": 111}), 0
    )
    assert (w.n_min_steps, w.time_limit_steps) == (111, 222)


def test_key_shared_by_back_and_side_not_by_seed() -> None:
    back = build_instance(BY_NAME["corridor"], {"follow": "back"}, 4)
    side = build_instance(BY_NAME["corridor"], {"follow": "side", "distance": 2.5}, 4)
    assert nmin.nmin_key(back, 4) == nmin.nmin_key(side, 4)
    assert nmin.nmin_key(back, 4) != nmin.nmin_key(back, 5)
    assert nmin.nmin_key(back, 4) != nmin.nmin_key(build_instance(BY_NAME["corridor"], {}, 5), 4)


def test_cache_round_trip(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FB_CACHE_DIR", str(tmp_path))
    calls: list[int] = []

    def fake(world, seed, *, limit_steps):  # type: ignore[no-untyped-def]
        calls.append(seed)
        return 123 + seed

    monkeypatch.setattr(nmin, "simulate_n_min", fake)
    w = build_instance(BY_NAME["doorway"], {}, 2)
    assert nmin.compute_n_min(w, 2) == 125
    assert nmin.compute_n_min(build_instance(BY_NAME["doorway"], {"follow": "side"}, 2), 2) == 125
    assert calls == [2]
    data = json.loads((tmp_path / "nmin.json").read_text())
    assert data["format"] == "followbench.nmin"
    (entry,) = data["entries"].values()
    assert entry == {"n_min": 125, "scenario": "doorway", "version": 1, "seed": 2}
    assert nmin.compute_n_min(w, 2, cache=False) == 125 and calls == [2, 2]
    monkeypatch.setenv("FB_NMIN_CACHE", "0")
    nmin.compute_n_min(w, 2)
    assert calls == [2, 2, 2]
    (tmp_path / "nmin.json").write_text("{not json")
    monkeypatch.delenv("FB_NMIN_CACHE")
    assert nmin.compute_n_min(w, 2) == 125  # a corrupt cache is ignored and rewritten
    assert json.loads((tmp_path / "nmin.json").read_text())["entries"]


@needs_simulator
def test_trajectory_n_min_same_order_as_released() -> None:
    for cls in PAPER_SCENARIOS[:8]:
        n = nmin.compute_n_min(build_instance(cls, {}, 0), 0, cache=False)
        assert 0.4 * RELEASED[cls.name] <= n <= 1.5 * RELEASED[cls.name], (cls.name, n)


@needs_simulator
@pytest.mark.parametrize("cls", [c for c in ALL_SCENARIOS if c.family != "trajectory"], ids=lambda c: c.name)
def test_target_completes_route_without_robot(cls: type) -> None:
    params = {"humans": 10} if cls.name in ("cluttered", "corridor", "intersection", "parallel", "random") else {}
    n = nmin.compute_n_min(build_instance(cls, params, 1), 1, cache=False, limit_steps=3000)
    assert 30 < n < 3000


@needs_simulator
def test_nmin_raises_when_route_cannot_finish() -> None:
    w = build_instance(BY_NAME["corridor"], {"humans": 0}, 0)
    with pytest.raises(nmin.NMinError, match=r"scenario 'corridor' seed 0: the target did not finish"):
        nmin.compute_n_min(w, 0, cache=False, limit_steps=20)


@pytest.mark.slow
@needs_simulator
@pytest.mark.parametrize("cls", ALL_SCENARIOS, ids=lambda c: c.name)
def test_target_completes_route_10_seeds(cls: type) -> None:
    for seed in range(10):
        n = nmin.compute_n_min(build_instance(cls, {}, seed), seed, cache=False, limit_steps=5000)
        assert n > 0
