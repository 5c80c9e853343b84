"""Velocity limits of the crowd models: ``VelocityLimits`` is ``apply_limits``, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from followbench.sim.crowd._common import VelocityLimits, apply_limits


@pytest.mark.parametrize("seed", range(4))
def test_velocity_limits_equal_apply_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 31
    for t in range(300):
        v_old = rng.normal(0.0, 1.0, (n, 2))
        v_new = v_old + rng.normal(0.0, 0.3 if t % 2 else 0.05, (n, 2))
        v_new[:5] = v_old[:5]  # unchanged
        v_old[5] = v_new[5] = 0.0  # zero change at rest
        v_new[6] = -0.0
        vmax = rng.uniform(0.5, 1.5, n)
        amax = rng.uniform(0.5, 3.0, n)
        if t % 5 == 0:
            amax[:3] = np.inf  # not the fast path: apply_limits itself
        lim = VelocityLimits(vmax, amax, 0.1)
        want = apply_limits(v_old, v_new, vmax, amax, 0.1)
        got = lim(v_old, v_new)
        assert got.tobytes() == want.tobytes()  # bit for bit (signed zeros too)
        assert got is not v_new and got is not v_old


def test_velocity_limits_non_finite_velocities() -> None:
    v_old = np.zeros((3, 2))
    v_new = np.array([[np.nan, 0.1], [np.inf, 0.0], [0.05, 0.0]])
    lim = VelocityLimits(np.full(3, 1.5), np.full(3, 1.0), 0.1)
    with np.errstate(invalid="ignore"):
        want = apply_limits(v_old, v_new, np.full(3, 1.5), np.full(3, 1.0), 0.1)
        got = lim(v_old, v_new)
    assert got.tobytes() == want.tobytes()
