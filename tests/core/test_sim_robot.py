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


# --------------------------------------------------------------------------- the released robot

PI = math.pi


def _released() -> RobotSpec:
    from followbench.scenario import ROBOT_PROFILES

    return ROBOT_PROFILES["released"]


#: (v_cmd, w_cmd, v_prev, w_prev) -> executed (v, w) of the fork's get_vel_range (MedlarTea/follow-bench,
#: ir-sim/irsim/world/object_base.py): vel_max [2, pi], acce [2, pi], brake 50 x acce, dt 0.1 s.
RELEASED_TABLE = [
    # at exact rest any command inside the box is executed ("catapult start"), beyond it clipped to the box
    ((2.0, PI, 0.0, 0.0), (2.0, PI)),
    ((-2.0, -PI, 0.0, 0.0), (-2.0, -PI)),
    ((3.0, 9.0, 0.0, 0.0), (2.0, PI)),
    # speeding up (away from zero) at acce: 2 m/s^2 and pi rad/s^2 over 0.1 s
    ((2.0, PI, 1.0, 1.0), (1.2, 1.0 + 0.1 * PI)),
    ((-2.0, -PI, -1.0, -1.0), (-1.2, -1.0 - 0.1 * PI)),
    # braking (toward zero) at 50 x acce: 10 m/s and 5 pi rad/s per step, so through zero in one step
    ((0.0, 0.0, 2.0, PI), (0.0, 0.0)),
    ((-2.0, -PI, 1.0, 1.0), (-2.0, -PI)),
    ((2.0, PI, -1.5, -3.0), (2.0, PI)),
    ((-0.5, 0.3, 0.4, -0.2), (-0.5, 0.3)),
]


@pytest.mark.parametrize(("cmd", "expect"), RELEASED_TABLE)
def test_released_robot_limits_table(cmd: tuple[float, float, float, float], expect: tuple[float, float]) -> None:
    v, w, clipped = clip_command(cmd[0], cmd[1], cmd[2], cmd[3], _released(), 0.1)
    assert (v, w) == pytest.approx(expect)
    assert clipped == ((v, w) != (cmd[0], cmd[1]))


def test_released_robot_differs_from_the_physical_one() -> None:
    from followbench.scenario import ROBOT_PROFILES

    phys = ROBOT_PROFILES["followbench"]
    # from rest the physical robot accelerates at 2 m/s^2 and pi rad/s^2
    assert clip_command(2.0, PI, 0.0, 0.0, phys, 0.1)[:2] == pytest.approx((0.2, 0.1 * PI))
    # braking: 2 m/s^2 (physical) against 100 m/s^2 (released); crossing zero: brake then accelerate
    assert clip_command(-2.0, 0.0, 1.0, 0.0, phys, 0.1)[0] == pytest.approx(0.8)
    assert clip_command(-2.0, 0.0, 0.1, 0.0, phys, 0.1)[0] == pytest.approx(-0.1)  # 0.05 s braking, 0.05 s back
    assert clip_command(-2.0, 0.0, 0.1, 0.0, _released(), 0.1)[0] == pytest.approx(-2.0)
    rel = _released()
    assert rel.limit_rule == "released" and rel.decel_max_mps2 == 100.0 and rel.alpha_decel_max_radps2 == 50 * PI


def test_limit_rule_is_validated() -> None:
    with pytest.raises(ValueError, match="limit_rule must be one of physical, released"):
        RobotSpec(limit_rule="magic").validate()
