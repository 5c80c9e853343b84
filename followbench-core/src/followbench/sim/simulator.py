"""The reference simulator: robot, people (crowd model + routes), LiDAR, visibility and
collisions, stepped at ``WorldSpec.dt_s``.

Step order (see docs/simulator.md): (1) clip the command to the robot's limits and
integrate the robot exactly; (2) preferred velocities from the people's routes, the crowd
model with the robot as it was at the START of the step, people integrated
``p += v dt``; (3) collisions of the robot footprint at the new state; (4) sensing AFTER
everyone moved (LiDAR, visibility), which gives the next observation. The released
code sensed one step late; this order fixes it.

Agents: index 0 is the target (``world.target``), 1..H the humans (``world.humans``).
Randomness: ``followbench.seeding.streams(seed)``; the ``crowd`` stream is split (spawn)
into one child for the routes and one for the crowd model, the ``sensor`` stream feeds
the LiDAR noise. Same world and seed -> bit-identical states.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from followbench.protocols import CrowdModel
from followbench.seeding import streams
from followbench.sim.collision import robot_collisions
from followbench.sim.geometry import point_segment_distances, rect_disks_intersect
from followbench.sim.lidar import DT_D2, Lidar, disk_terms
from followbench.sim.robot import clip_command, integrate
from followbench.sim.visibility import visible_fractions
from followbench.sim.world import StaticWorld, compile_world, record_maker, validate_world
from followbench.types import (
    AgentSpec,
    FloatArray,
    LidarScan,
    Observation,
    People,
    Person,
    PlannerContext,
    RobotState,
    StepResult,
    WorldSpec,
    WorldState,
    readonly,
)

__all__ = ["ContactFreezeSimulator", "ReferenceSimulator", "ReleasedSimulator", "StaleSensingSimulator"]

#: The released contact rule's dilation of a person's disk (m): MedlarTea/follow-bench, ir-sim's
#: ``ObjectBase.step`` (``geometry.buffer(0.05)``).
CONTACT_DILATION_M = 0.05
#: ... and the fraction of its command a person keeps while the contact lasts (after one step at 0).
CONTACT_CREEP = 1.0 / 20.0

#: Where the robot is put for the crowd model when ``with_robot=False`` (m).
_FAR_AWAY = 1.0e9

# The records built at every step, without the frozen dataclass __setattr__ (the same
# objects; about 1 us less each, 6-7 per step: see world.record_maker).
_robot_state = record_maker(RobotState)
_person = record_maker(Person)
_people = record_maker(People)
_observation = record_maker(Observation)
_world_state = record_maker(WorldState)
_step_result = record_maker(StepResult)


def _make_crowd(name: str) -> CrowdModel:
    """The crowd model for ``WorldSpec.crowd.model`` (later: through the plugin registry)."""
    from followbench.sim.crowd import make_crowd_model

    return make_crowd_model(name)


def _make_routes(world: WorldSpec, agents: Sequence[AgentSpec], rng: np.random.Generator) -> Any:
    """Route followers for the agents (A* on the inflated grid through their waypoints)."""
    from followbench.sim.routes import Routes, build_grid

    return Routes(agents, build_grid(world), rng)


class ReferenceSimulator:
    """Default :class:`~followbench.protocols.Simulator`; see the module docstring."""

    name = "reference"
    #: sense before the people move (the released order; :class:`StaleSensingSimulator`)
    stale_sensing = False
    #: people freeze on contact (the released rule; :class:`ContactFreezeSimulator`)
    contact_freeze = False

    def __init__(self) -> None:
        self._world: WorldSpec | None = None
        self._sw: StaticWorld | None = None

    # ---------------------------------------------------------------- properties

    @property
    def world(self) -> WorldSpec:
        if self._world is None:
            raise RuntimeError("ReferenceSimulator: call reset() first")
        return self._world

    @property
    def static_world(self) -> StaticWorld:
        """The compiled static world (segments, circles, bounds)."""
        if self._sw is None:
            raise RuntimeError("ReferenceSimulator: call reset() first")
        return self._sw

    @property
    def context(self) -> PlannerContext:
        """What the planner is told at reset: body, sensor, visibility, task, dt."""
        w = self.world
        return PlannerContext(robot=w.robot, lidar=w.lidar, visibility=w.visibility, follow=w.follow, dt_s=w.dt_s)

    @property
    def routes_xy(self) -> list[FloatArray]:
        """Each person's planned route (K, 2) in agent order (target first), for rendering."""
        return [np.asarray(p, dtype=np.float64) for p in self._routes.paths]

    @property
    def state(self) -> WorldState:
        """The ground truth after the last reset/step."""
        return self._last.state

    # ---------------------------------------------------------------- reset

    def reset(self, world: WorldSpec, seed: int, *, with_robot: bool = True) -> StepResult:
        """Validate and compile ``world``, build the routes and the crowd model with the
        episode's streams for ``seed``, and return the step-0 observation and state.
        ``with_robot=False`` removes the robot (no collisions; people ignore it; the scan
        is empty and nobody is visible): used to measure N_min."""
        validate_world(world)
        self._world = world
        self._sw = sw = compile_world(world)
        self._with_robot = bool(with_robot)
        st = streams(seed)
        routes_rng, crowd_rng = st.crowd.spawn(2)
        self._sensor_rng = st.sensor
        agents = (world.target, *world.humans)
        self._agents = agents
        self._routes = _make_routes(world, agents, routes_rng)
        self._crowd = _make_crowd(world.crowd.model)
        self._crowd.reset(agents, sw.segments, sw.circles, world.crowd.param_dict(), world.dt_s, crowd_rng)
        self._lidar = Lidar(world.lidar)
        self._ids = readonly([a.id for a in agents], np.int64)
        self._radii = readonly([a.radius for a in agents])
        self._reacts = readonly([a.yields_to_robot for a in agents], np.bool_)
        self._pos = readonly([a.start for a in agents])
        self._vel = readonly(np.zeros((len(agents), 2)))
        self._touching = np.zeros(len(agents), dtype=bool)  # the contact rule's state
        self._robot_r = float(world.robot.circumradius_m)
        self._reach_sq = readonly((self._robot_r + self._radii) ** 2)  # collision broad phase
        self._humans_ids, self._humans_r = self._ids[1:], self._radii[1:]
        self._target_id, self._target_r = int(agents[0].id), float(self._radii[0])
        rs = world.robot_start
        self._robot = RobotState(x=float(rs.x), y=float(rs.y), theta=float(rs.theta), v=float(rs.v), w=float(rs.w))
        self._step = 0
        self._dt = float(world.dt_s)
        self._min_frac = world.visibility.min_visible_fraction
        self._empty_scan = LidarScan(
            angles=self._lidar.angles,
            ranges=readonly(np.full(world.lidar.beams, world.lidar.range_max_m)),
            range_max_m=world.lidar.range_max_m,
            range_min_m=world.lidar.range_min_m,
        )
        self._last = self._observe(collisions=(), clipped=False)
        return self._last

    # ---------------------------------------------------------------- step

    def step(self, v: float, w: float) -> StepResult:
        """Advance one ``dt_s`` with the command (v m/s, w rad/s); see the module docstring."""
        world = self.world
        dt = world.dt_s
        r0 = self._robot
        # (1) robot
        if self._with_robot:
            v1, w1, clipped = clip_command(float(v), float(w), r0.v, r0.w, world.robot, dt)
            x1, y1, th1 = integrate(r0.x, r0.y, r0.theta, v1, w1, dt)
            robot_vec = np.array((r0.x, r0.y, r0.v * math.cos(r0.theta), r0.v * math.sin(r0.theta), self._robot_r))
            self._robot = _robot_state(x=x1, y=y1, theta=th1, v=v1, w=w1)
        else:
            clipped = False
            robot_vec = np.array((_FAR_AWAY, _FAR_AWAY, 0.0, 0.0, 0.0))
        stale = None
        if self.stale_sensing:
            # the released order: the robot stepped and sensed, the people not moved yet
            self._step += 1
            stale = self._observe(collisions=(), clipped=clipped)
            self._step -= 1
        # (2) people: routes -> preferred velocities -> crowd model (robot at the start of the step)
        t_s = self._step * dt
        pref = self._routes.preferred_velocities(self._pos, t_s)
        vel = np.array(self._crowd.step(self._pos, self._vel, pref, robot_vec, self._reacts), dtype=np.float64)
        if self.contact_freeze:
            self._freeze_on_contact(vel)
        pos = self._pos + vel * dt
        vel.setflags(write=False)
        pos.setflags(write=False)
        self._pos, self._vel = pos, vel
        self._step += 1
        # (3) collisions at the new state
        if self._with_robot:
            rb = self._robot
            # the people seen from the robot's new pose: shared by the collision broad phase
            # (squared distances), the LiDAR and the visibility (the values each would compute)
            terms = disk_terms(rb.x, rb.y, pos, self._radii)
            cols = robot_collisions(
                rb.x,
                rb.y,
                rb.theta,
                world.robot,
                self._sw,  # type: ignore[arg-type]
                pos,
                self._radii,
                self._ids,
                people_d2=terms[DT_D2],
                reach_sq=self._reach_sq,
            )
        else:
            cols = ()
            terms = None
        # (4) sensing after everyone moved
        self._last = self._observe(collisions=cols, clipped=clipped, terms=terms)
        if stale is not None:
            # the planner gets what was sensed before the people moved; the state is the true one, with
            # the visibility as sensed (what the released evaluator counted)
            s0, s1 = stale.state, self._last.state
            state = replace(
                s1,
                target_visible=s0.target_visible,
                target_visible_fraction=s0.target_visible_fraction,
                humans_visible=s0.humans_visible,
            )
            self._last = replace(self._last, observation=stale.observation, state=state)
        return self._last

    def _freeze_on_contact(self, vel: FloatArray) -> None:
        """The released contact rule, in place on the crowd's velocities ``vel`` (N, 2): a person whose
        disk dilated by :data:`CONTACT_DILATION_M` touches another person, an obstacle or the robot (at
        its new pose: the fork stepped the robot first) stops for one step, then keeps
        :data:`CONTACT_CREEP` of its velocity while the contact lasts."""
        pos, radii = self._pos, self._radii
        reach = radii + CONTACT_DILATION_M
        dx = pos[:, 0, None] - pos[None, :, 0]
        dy = pos[:, 1, None] - pos[None, :, 1]
        near = np.hypot(dx, dy) <= reach[:, None] + radii[None, :]
        np.fill_diagonal(near, False)
        touch = near.any(axis=1)
        sw = self._sw
        assert sw is not None
        if sw.segments.shape[0]:
            touch |= (point_segment_distances(pos, sw.segments) <= reach[:, None]).any(axis=1)
        if sw.circles.shape[0]:
            c = sw.circles
            gap = np.hypot(pos[:, 0, None] - c[None, :, 0], pos[:, 1, None] - c[None, :, 1])
            touch |= (gap <= reach[:, None] + c[None, :, 2]).any(axis=1)
        if self._with_robot:
            rb, spec = self._robot, self.world.robot
            disks = np.column_stack((pos, reach))
            touch |= rect_disks_intersect(rb.x, rb.y, rb.theta, spec.length_m, spec.width_m, disks)
        vel[touch & ~self._touching] = 0.0
        vel[touch & self._touching] *= CONTACT_CREEP
        self._touching = touch

    # ---------------------------------------------------------------- sensing

    def _observe(self, *, collisions: tuple[Any, ...], clipped: bool, terms: FloatArray | None = None) -> StepResult:
        world = self.world
        sw = self._sw
        rb = self._robot
        pos, vel, radii, ids = self._pos, self._vel, self._radii, self._ids
        if self._with_robot:
            if terms is None:
                terms = disk_terms(rb.x, rb.y, pos, radii)
            scan = self._lidar.scan((rb.x, rb.y, rb.theta), sw, pos, radii, self._sensor_rng, people_terms=terms)  # type: ignore[arg-type]
            frac = visible_fractions((rb.x, rb.y), rb.theta, pos, radii, sw, world.visibility, people_terms=terms)  # type: ignore[arg-type]
            visible = frac >= self._min_frac
        else:
            scan = self._empty_scan
            frac = np.zeros(radii.shape[0])
            visible = np.zeros(radii.shape[0], dtype=bool)
        tx, ty = pos[0].tolist()
        tvx, tvy = vel[0].tolist()
        target = _person(id=self._target_id, x=tx, y=ty, vx=tvx, vy=tvy, radius=self._target_r)
        target_visible = bool(visible[0])
        humans_vis = visible[1:]
        humans_vis.setflags(write=False)
        sel = humans_vis.nonzero()[0]
        if sel.shape[0]:
            sel += 1
            s_ids, s_pos, s_vel, s_r = ids[sel], pos.take(sel, axis=0), vel.take(sel, axis=0), radii[sel]
            s_ids.setflags(write=False)  # fresh arrays: frozen in place
            s_pos.setflags(write=False)
            s_vel.setflags(write=False)
            s_r.setflags(write=False)
            seen = _people(ids=s_ids, positions=s_pos, velocities=s_vel, radii=s_r)
        else:
            seen = People.empty()
        step = self._step
        t_s = step * self._dt
        obs = _observation(
            step=step,
            t_s=t_s,
            dt_s=self._dt,
            robot=rb,
            scan=scan,
            target=target if target_visible else None,
            humans=seen,
            follow=world.follow,
        )
        state = _world_state(
            step=step,
            t_s=t_s,
            robot=rb,
            target=target,
            humans=_people(ids=self._humans_ids, positions=pos[1:], velocities=vel[1:], radii=self._humans_r),
            target_visible=target_visible,
            target_visible_fraction=float(frac[0]),
            humans_visible=humans_vis,
            collisions=collisions,
            target_done=self._routes.is_done(0),
        )
        return _step_result(observation=obs, state=state, clipped=clipped, executed_v=rb.v, executed_w=rb.w)


class StaleSensingSimulator(ReferenceSimulator):
    """The reference simulator with the released sensing order (registered as ``released-sensing``):
    the robot moves, then senses (LiDAR, visibility, the people it sees), then the people move. So
    every observation shows the people one step (``dt_s``) behind the robot, as the authors' fork of
    ir-sim did (MedlarTea/follow-bench: the robot is stepped and its sensor updated before the other
    objects in ``EnvBase.step``). The ground truth (positions, collisions) is the state after everyone
    moved; its visibility flags are the sensed ones, which the released evaluator counted. A separate
    simulator, not a scenario parameter, so that every scenario and stored episode key stays as it was
    (the simulator's name is part of an episode's key): ``fb bench SUITE --simulator released-sensing``.
    It senses twice per step (before the people move, for the observation; after, for the true state),
    which a measurement variant can afford. Not part of ``--compat released`` (docs/fidelity.md,
    "Simulator")."""

    name = "released-sensing"
    stale_sensing = True


class ContactFreezeSimulator(ReferenceSimulator):
    """The reference simulator with the released contact rule (registered as ``released-contact``): a
    person (a human or the target) whose disk dilated by 5 cm touches another person, an obstacle or the
    robot stops for one step, then moves at 1/20 of its crowd velocity while the contact lasts
    (MedlarTea/follow-bench, ir-sim's ``ObjectBase.step``: humans freeze on contact). Not part of
    ``--compat released`` (docs/fidelity.md, "Simulator")."""

    name = "released-contact"
    contact_freeze = True


class ReleasedSimulator(ReferenceSimulator):
    """Both released simulator behaviours that the reference simulator fixes and can bring back: the
    sensing order (:class:`StaleSensingSimulator`) and the contact rule (:class:`ContactFreezeSimulator`).
    Registered as ``released-sim``."""

    name = "released-sim"
    stale_sensing = True
    contact_freeze = True
