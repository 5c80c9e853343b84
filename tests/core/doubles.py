"""Test doubles: a tiny deterministic simulator that honours the Simulator contract."""

from __future__ import annotations

import math

import numpy as np

from followbench.types import (
    AgentSpec,
    Collision,
    FollowConfig,
    LidarScan,
    LidarSpec,
    Observation,
    People,
    Person,
    PlannerContext,
    RobotSpec,
    RobotState,
    StepResult,
    VisibilitySpec,
    WorldSpec,
    WorldState,
    readonly,
)


def tiny_world(n_humans: int = 1, steps: int = 30, collide_at: int | None = None) -> WorldSpec:
    humans = tuple(AgentSpec(id=i + 1, start=(10.0, 3.0 + i), waypoints=((0.0, 3.0 + i),)) for i in range(n_humans))
    meta = (("collide_at", collide_at),)
    return WorldSpec(
        bounds=(0, 0, 20, 10),
        obstacles=(),
        robot_start=RobotState(x=1.0, y=5.0, theta=0.0),
        target=AgentSpec(id=0, start=(2.5, 5.0), waypoints=((18.0, 5.0),)),
        humans=humans,
        time_limit_steps=steps,
        n_min_steps=steps // 2,
        meta=meta,
    )


class FakeSimulator:
    """Robot integrates (v, w) with a 1 m/s^2 clip; target walks +x at 1 m/s; humans walk -x;
    the target is invisible on steps 10..14; a collision is reported at ``collide_at``."""

    def reset(self, world: WorldSpec, seed: int, *, with_robot: bool = True) -> StepResult:
        self.world = world
        self.k = 0
        self.collide_at = world.meta_dict().get("collide_at")
        self.robot = world.robot_start
        self.target = np.array(world.target.start, float)
        self.humans = np.array([h.start for h in world.humans], float).reshape(-1, 2)
        self.context = PlannerContext(
            robot=RobotSpec(), lidar=LidarSpec(), visibility=VisibilitySpec(), follow=FollowConfig(), dt_s=0.1
        )
        return self._result(False)

    def step(self, v: float, w: float) -> StepResult:
        dt = 0.1
        r = self.robot
        v_ex = float(np.clip(v, r.v - 0.1, r.v + 0.1))
        clipped = v_ex != v
        th = r.theta + w * dt
        self.robot = RobotState(
            x=r.x + v_ex * math.cos(r.theta) * dt, y=r.y + v_ex * math.sin(r.theta) * dt, theta=th, v=v_ex, w=w
        )
        self.target = self.target + np.array([1.0, 0.0]) * dt
        self.humans = self.humans + np.array([-1.0, 0.0]) * dt
        self.k += 1
        return self._result(clipped)

    def _result(self, clipped: bool) -> StepResult:
        visible = not (10 <= self.k < 15)
        tgt = Person(id=0, x=float(self.target[0]), y=float(self.target[1]), vx=1.0, vy=0.0)
        H = len(self.humans)
        humans = People(
            ids=readonly(np.arange(1, H + 1), np.int64),
            positions=readonly(self.humans),
            velocities=readonly(np.tile([-1.0, 0.0], (H, 1))),
            radii=readonly(np.full(H, 0.3)),
        )
        spec = LidarSpec()
        scan = LidarScan(angles=spec.angles(), ranges=readonly(np.full(spec.beams, 5.0)), range_max_m=5.0)
        obs = Observation(
            step=self.k,
            t_s=round(self.k * 0.1, 10),
            dt_s=0.1,
            robot=self.robot,
            scan=scan,
            target=tgt if visible else None,
            humans=humans,
            follow=FollowConfig(),
        )
        collisions = (Collision(kind="human", index=0, id=1),) if self.k == self.collide_at else ()
        state = WorldState(
            step=self.k,
            t_s=obs.t_s,
            robot=self.robot,
            target=tgt,
            humans=humans,
            target_visible=visible,
            target_visible_fraction=1.0 if visible else 0.0,
            humans_visible=readonly(np.ones(H, bool), bool),
            collisions=collisions,
        )
        return StepResult(
            observation=obs, state=state, clipped=clipped, executed_v=self.robot.v, executed_w=self.robot.w
        )
