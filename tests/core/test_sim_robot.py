"""Robot base: clipping and exact unicycle integration."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from followbench.sim.robot import clip_command, integrate
from followbench.types import RobotSpec

SPEC = RobotSpec()


def test_within_limits_not_clipped() -> None:
    assert clip_command(0.5, 0.2, 0.4, 0.1, SPEC, 0.1) == (0.5, 0.2, False)


def test_acceleration_limit_counts_as_clipped() -> None:
    v, w, clipped = clip_command(1.5, 0.0, 0.0, 0.0, SPEC, 0.1)
    assert v == pytest.approx(0.2) and w == 0.0 and clipped


def test_velocity_box_and_angular_accel() -> None:
    v, w, clipped = clip_command(9.0, -9.0, 1.45, -3.1, SPEC, 0.1)
    assert v == 1.5 and w == -math.pi and clipped
    _, w, _ = clip_command(0.0, 3.0, 0.0, 0.0, SPEC, 0.1)
    assert w == pytest.approx(0.1 * math.pi)


def test_braking_uses_decel_limit_and_crosses_zero() -> None:
    hard = RobotSpec(decel_max_mps2=10.0)
    assert clip_command(0.0, 0.0, 1.0, 0.0, hard, 0.1)[0] == pytest.approx(0.0)
    assert clip_command(0.0, 0.0, 1.0, 0.0, SPEC, 0.1)[0] == pytest.approx(0.8)
    # 0.05 m/s brakes to 0 in 0.005 s at 10 m/s^2, then 0.095 s at 2 m/s^2 backwards
    assert clip_command(-1.0, 0.0, 0.05, 0.0, hard, 0.1)[0] == pytest.approx(-0.19)


def test_nan_command_is_zero_and_clipped() -> None:
    assert clip_command(math.nan, 0.0, 0.0, 0.0, SPEC, 0.1) == (0.0, 0.0, True)


def test_straight_and_arc() -> None:
    assert integrate(1.0, 2.0, 0.0, 1.0, 0.0, 0.5) == pytest.approx((1.5, 2.0, 0.0))
    x, y, th = integrate(0.0, 0.0, 0.0, 1.0, math.pi / 2, 1.0)  # quarter circle of radius 2/pi
    assert (x, y, th) == pytest.approx((2 / math.pi, 2 / math.pi, math.pi / 2))


def test_full_circle_returns_to_start() -> None:
    x, y, th = 1.0, -2.0, 0.3
    for _ in range(20):  # 20 x 0.1 s at pi rad/s = 2 pi
        x, y, th = integrate(x, y, th, 1.2, math.pi, 0.1)
    assert (x, y) == pytest.approx((1.0, -2.0), abs=1e-12)
    assert th == pytest.approx(0.3, abs=1e-12)


@given(st.floats(-4, 4), st.floats(-7, 7), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))
def test_clip_respects_all_limits(v_cmd: float, w_cmd: float, v0: float, w0: float) -> None:
    v, w, _ = clip_command(v_cmd, w_cmd, v0, w0, SPEC, 0.1)
    assert SPEC.v_min_mps <= v <= SPEC.v_max_mps and abs(w) <= SPEC.w_max_radps
    assert abs(v - v0) <= SPEC.a_max_mps2 * 0.1 + 1e-12
    assert abs(w - w0) <= SPEC.alpha_max_radps2 * 0.1 + 1e-12


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-3, 3))
def test_heading_wrapped(x: float, y: float, th: float, v: float, w: float) -> None:
    _, _, th1 = integrate(x, y, th, v, w, 0.1)
    assert -math.pi <= th1 < math.pi
