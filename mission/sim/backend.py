"""The in-process simulated TurtleBot4: :class:`SimBackend` implements ``behaviours.robot.Robot``.

Owns the simulated world's clock and the order of one step (``params.dt`` of sim time):

1. kidnaps due now start or end (sensed: lifted for ``lift_s`` with the kidnap flag, no
   motion, then set down at ``to``; silent: instant teleport, no flag; odometry never sees
   either);
2. the command: the navigation server's while a goal is pending or active, else the last
   ``drive()``/``stop()`` (cmd_vel); the base ramps to it within its limits;
3. motion against contact: the robot disc (0.17 m) may not move into a wall, a cone or an
   obstacle; a blocked move stops the robot where it touches and counts one contact per
   contact episode (so does an obstacle running into a standing robot);
4. odometry (noisy), localization (:mod:`mission.sim.localizer`), then the sensors due at the
   new time: lidar at ``lidar.rate_hz``, camera at ``camera.rate_hz`` (gate observations come
   out after the latency), and asynchronous service calls whose delay has passed.
   The camera is ``SimParams.camera_mode``: "geometric" (projected boxes,
   :mod:`mission.sim.camera`) or "rendered" (images through the real detector,
   :mod:`mission.sim.rendered_camera`).

Everything runs on sim time (``time = steps * dt``) and all noise comes from numpy Generators
spawned from the one ``seed``: same scenario, params and seed => the same trajectory.
Events (``drain_events``): goal_sent, goal_result, kidnap, kidnap_end, collision, waypoint,
relocalization_request, relocalization_result, clear_costmap_request, clear_costmap_result,
manoeuvre, manoeuvre_result. The optional Manoeuvres of the port (spin, back_up,
drive_on_heading, wait) run on :mod:`mission.sim.manoeuvres` (the behavior server): while one
runs its command replaces cmd_vel; a drive()/stop() or a navigation goal ends it.
"""
from __future__ import annotations

import dataclasses

import math
from typing import Callable, Optional

import numpy as np

from behaviours.robot import (CallStatus, GoalState, PlanningConstraints, PoseEstimate, ScanSummary,
                           ServiceCall)
from localization.scan import STRIP_MARGIN_M, Scan
from localization.se2 import between
from mission.scenario import Kidnap, Scenario
from mission.sim.camera import GeometricCamera
from mission.sim.faults import FaultInjector
from mission.sim.kinematics import DiffDrive, Odometry, integrate
from mission.sim.lidar import Lidar
from mission.sim.localizer import Localizer, TruthLocalizer
from mission.sim.manoeuvres import ManoeuvreServer
from mission.sim.nav import NavigationServer
from mission.sim.params import SimParams
from mission.sim.world import Contact, World
from perception.camera import CameraModel
from perception.observation import ConeObservation, GateObservation
from planning.geometry import Pose2D

LocalizerFactory = Callable[..., Localizer]


def _truth_factory(backend: "SimBackend") -> Localizer:
    return TruthLocalizer(backend.scenario.start, lambda: backend.true_pose, backend.params.truth_loc)


def _mcl_factory(backend: "SimBackend") -> Localizer:
    """Monte Carlo localization (localization/) on the simulated scan and noisy odometry;
    the true pose is passed only to log the true error at convergence."""
    from localization.localizer import MclLocalizer
    from behaviours.robot import PoseEstimate

    return MclLocalizer(backend.grid, backend.scenario.start, rng=backend.loc_rng,
                        make_estimate=PoseEstimate, truth=lambda: backend.true_pose)


#: localization modes by name (``SimParams.localization``), each made once after the sensors exist.
LOCALIZERS: dict[str, LocalizerFactory] = {"truth": _truth_factory, "mcl": _mcl_factory}

CameraFactory = Callable[["SimBackend", Optional[CameraModel], np.random.Generator], object]


def _geometric_camera(backend: "SimBackend", model: Optional[CameraModel], rng: np.random.Generator):
    return GeometricCamera(backend.params.camera, model, rng)


def _rendered_camera(backend: "SimBackend", model: Optional[CameraModel], rng: np.random.Generator):
    from mission.sim.rendered_camera import RenderedCamera   # OpenCV renderer: only when asked for
    from perception.detectors import make_detector
    spec = getattr(backend.params.camera, "detector", "")
    return RenderedCamera(backend.params.camera, backend.grid, model, rng,
                          detector=make_detector(spec) if spec else None)


#: camera modes by name (``SimParams.camera_mode``): factory(backend, camera model, the camera's
#: own Generator) -> an object with ``frame(world, true_base, est_base, t)``, ``ready(t)``, ``stats``.
CAMERAS: dict[str, CameraFactory] = {"geometric": _geometric_camera, "rendered": _rendered_camera}


class _Call:
    __slots__ = ("call", "due", "action")

    def __init__(self, call: ServiceCall, due: float, action: Callable[[], bool]):
        self.call, self.due, self.action = call, due, action


class SimBackend:
    """A simulated TurtleBot4 in a scenario's world (see module doc); a ``Robot``."""

    def __init__(self, scenario: Scenario, grid, params: Optional[SimParams] = None, seed: int = 0,
                 localizer: Optional[Localizer] = None, camera_model: Optional[CameraModel] = None) -> None:
        self.scenario = scenario
        self.grid = grid
        self.params = params = params or SimParams()
        if not (params.dt > 0.0 and math.isfinite(params.dt)):
            raise ValueError(f"SimParams.dt must be a positive number of seconds, got {params.dt!r}")
        self.seed = int(seed)
        ss = np.random.SeedSequence(self.seed)
        rng_odom, rng_lidar, rng_cam, rng_loc = (np.random.default_rng(s) for s in ss.spawn(4))
        self.loc_rng = rng_loc  # for a localizer factory that needs noise
        self._steps = 0
        self.time = 0.0
        self.world = World(grid, scenario.cones, scenario.obstacles, params.camera.cone_base_radius)
        self.true_pose = scenario.start
        self.base = DiffDrive(params.base)
        self.odometry = Odometry(params.odom, rng_odom, scenario.start)
        self.lidar = Lidar(params.lidar, rng_lidar)
        cam_mode = getattr(params, "camera_mode", "geometric")
        if cam_mode not in CAMERAS:
            raise ValueError(f"unknown camera mode {cam_mode!r}; known: {sorted(CAMERAS)}")
        self.camera = CAMERAS[cam_mode](self, camera_model, rng_cam)
        self.nav = NavigationServer(grid, params.nav, params.base, params.base.radius)
        # the scenario's faults (own Generator: a fault-free run draws nothing from it)
        self.faults = FaultInjector(getattr(scenario, "faults", None), np.random.default_rng(ss.spawn(1)[0]))
        if self.faults.active:
            self.camera.fault_hook = self.faults
        self.manoeuvres = ManoeuvreServer(params.manoeuvres, self.nav, params.dt)
        self._events: list[dict] = []
        self._cmd = (0.0, 0.0)
        self._cmd_t = 0.0
        self.ignored_commands = 0
        self.in_contact = False
        self.contacts = 0
        self.last_contact: Optional[Contact] = None
        self._kidnaps = sorted(scenario.kidnaps, key=lambda k: k.at)
        self._next_kidnap = 0
        self._lifted: Optional[Kidnap] = None
        self._lift_end = 0.0
        self._calls: list[_Call] = []
        self._fail_next: dict[str, int] = {}
        self._observations: list[GateObservation] = []
        self._cone_observations: list[ConeObservation] = []
        self.last_scan: Optional[Scan] = None
        self._scan_summary: Optional[tuple] = None  # (scan, its ScanSummary)
        self._next_lidar = 0.0
        self._next_camera = 0.0
        mode = getattr(params, "localization", "truth")
        if localizer is not None:
            self.localizer = localizer
        elif mode in LOCALIZERS:
            self.localizer = LOCALIZERS[mode](self)
        else:
            raise ValueError(f"unknown localization mode {mode!r}; known: {sorted(LOCALIZERS)}")
        self._sense(first=True)

    # ==================================================================== simulation ====
    def step(self) -> None:
        """Advance the world by ``params.dt`` of sim time."""
        p = self.params
        t0 = self.time
        self._kidnap_events(t0)
        est = self._estimate_pose()
        v_cmd, w_cmd = self._command(t0, est)
        self._steps += 1
        t1 = round(self._steps * p.dt, 9)
        self.world.set_time(t1)
        old = self.true_pose
        if self._lifted is None:
            self._move(v_cmd, w_cmd, p.dt)
        else:
            self.base.halt()
        delta = between(old, self.true_pose)
        odom_delta = self.odometry.update(delta)
        self.time = t1
        self._sense(odom_delta=odom_delta)

    def _command(self, t: float, est: Optional[Pose2D]) -> tuple[float, float]:
        if self.faults.active:
            for gid in self.faults.aborts_due(t):
                self.nav.abort(gid, t, "aborted (injected fault)")
        if self.nav.busy:
            if est is None:
                return 0.0, 0.0
            cmd = self.nav.command(t, est, self.odometry.pose, self.base.v, self.base.w)
            self._events.extend(self.nav.events)
            self.nav.events.clear()
            if cmd is not None:
                return cmd
            self._cmd = (0.0, 0.0)  # the goal just ended: stand still until told otherwise
            return 0.0, 0.0
        if self.manoeuvres.busy:
            cmd = self.manoeuvres.command(t, est, self.odometry.pose)
            self._events.extend(self.manoeuvres.events)
            self.manoeuvres.events.clear()
            return cmd
        timeout = self.params.base.cmd_vel_timeout_s
        if timeout is not None and t - self._cmd_t > timeout:
            return 0.0, 0.0
        return self._cmd

    def _move(self, v_cmd: float, w_cmd: float, dt: float) -> None:
        radius = self.params.base.radius
        old = self.true_pose
        v0, w0 = self.base.v, self.base.w
        new = self.base.advance(old, v_cmd, w_cmd, dt)
        clear, what = self.world.clearance(new.x, new.y, radius)
        blocked = False
        if clear <= 0.0:
            old_clear, _ = self.world.clearance(old.x, old.y, radius)
            if old_clear <= 0.0 and clear > old_clear:
                pass  # already touching (e.g. an obstacle ran into us) and moving away: allowed
            else:
                # stop where the disc first touches: bisection on the fraction of the step
                v_avg, w_avg = 0.5 * (v0 + self.base.v), 0.5 * (w0 + self.base.w)
                lo, hi = 0.0, 1.0
                for _ in range(12):
                    mid = 0.5 * (lo + hi)
                    q = integrate(old, v_avg, w_avg, dt * mid)
                    if self.world.clearance(q.x, q.y, radius)[0] > 0.0:
                        lo = mid
                    else:
                        hi = mid
                new = integrate(old, v_avg, w_avg, dt * lo) if old_clear > 0.0 else old
                self.base.halt()
                blocked = True
        self.true_pose = new
        self._update_contact(blocked or clear <= 0.0, what)

    def _update_contact(self, touching: bool, what: Optional[Contact]) -> None:
        if touching and not self.in_contact:
            self.contacts += 1
            self.last_contact = what
            ev = {"t": round(self._steps * self.params.dt, 9), "type": "collision",
                  "with": what.kind if what else "unknown",
                  "x": round(self.true_pose.x, 4), "y": round(self.true_pose.y, 4)}
            if what is not None and what.index >= 0:
                ev["index"] = what.index
            self._events.append(ev)
        self.in_contact = touching

    def _kidnap_events(self, t: float) -> None:
        eps = 1e-9
        if self._lifted is not None and t >= self._lift_end - eps:
            k = self._lifted
            self._lifted = None
            self.true_pose = k.to
            self.base.halt()
            self._events.append({"t": t, "type": "kidnap_end", "to": [k.to.x, k.to.y, k.to.yaw]})
            self._check_contact_here()
        while self._next_kidnap < len(self._kidnaps) and self._kidnaps[self._next_kidnap].at <= t + eps:
            k = self._kidnaps[self._next_kidnap]
            self._next_kidnap += 1
            self._events.append({"t": t, "type": "kidnap", "sensed": bool(k.sensed), "lift_s": k.lift_s,
                                 "from": [self.true_pose.x, self.true_pose.y, self.true_pose.yaw],
                                 "to": [k.to.x, k.to.y, k.to.yaw]})
            self.base.halt()
            if k.sensed and k.lift_s > 0.0:
                self._lifted = k
                self._lift_end = k.at + k.lift_s
                self.in_contact = False
            else:
                self.true_pose = k.to
                self._check_contact_here()

    def _check_contact_here(self) -> None:
        clear, what = self.world.clearance(self.true_pose.x, self.true_pose.y, self.params.base.radius)
        self._update_contact(clear <= 0.0, what)

    def _sense(self, odom_delta: Optional[Pose2D] = None, first: bool = False) -> None:
        p = self.params
        t = self.time
        scan = None
        if p.lidar_enabled and t >= self._next_lidar - 1e-9:
            self._next_lidar += 1.0 / p.lidar.rate_hz
            scan = self.lidar.scan(self.world, self.true_pose, t)
            if self.faults.active and self.faults.scan_lost(t):
                scan = None  # a lidar outage: no scan for localization, costmap or the tree
            else:
                self.last_scan = scan
        if not first:
            self.localizer.update(odom_delta or Pose2D(0.0, 0.0, 0.0), scan, t)
        est = self._estimate_pose()
        if scan is not None and est is not None:
            self.nav.on_scan(scan, self.odometry.pose, est)
        if p.camera_enabled and t >= self._next_camera - 1e-9:
            self._next_camera += 1.0 / p.camera.rate_hz
            if not first:
                self.camera.frame(self.world, self.true_pose, est, t)
        self._cone_observations.extend(self.camera.ready_cones(t))
        for o in self.camera.ready(t):
            self._observations.append(o)
            self._events.append({"t": t, "type": "waypoint", "stamp": o.stamp,
                                 "target": [round(o.target.x, 4), round(o.target.y, 4)],
                                 "direction": round(o.direction, 4), "distance": round(o.distance, 3),
                                 "reversed": o.reversed, "single": o.is_single_cone,
                                 "left": [round(o.left.x, 4), round(o.left.y, 4), o.left.colour, o.left.virtual],
                                 "right": [round(o.right.x, 4), round(o.right.y, 4), o.right.colour,
                                           o.right.virtual]})
        if self._calls:
            due = [c for c in self._calls if c.due <= t + 1e-9]
            if due:
                self._calls = [c for c in self._calls if c.due > t + 1e-9]
                for c in due:
                    self._complete(c)

    def _complete(self, c: _Call) -> None:
        name = c.call.name
        if self._fail_next.get(name, 0) > 0:
            self._fail_next[name] -= 1
            c.call.fail("injected failure")
        elif self.faults.active and self.faults.call_fails(name, self.time):
            c.call.fail("failed (injected fault)")
        else:
            try:
                ok = c.action()
            except Exception as err:  # noqa: BLE001 - a service failure is an outcome, not a crash
                ok = False
                c.call.fail(f"{type(err).__name__}: {err}")
            if c.call.status is CallStatus.PENDING:
                if ok:
                    c.call.succeed()
                else:
                    c.call.fail("refused")
        self._events.append({"t": self.time, "type": f"{name}_result", "status": c.call.status.value,
                             "error": c.call.error})

    def _estimate_pose(self) -> Optional[Pose2D]:
        e = self._pose_estimate()
        return None if e is None else e.pose

    def _pose_estimate(self) -> Optional[PoseEstimate]:
        """The localizer's estimate as the robot gets it (late or missing under faults)."""
        e = self.localizer.estimate()
        if self.faults.active:
            e = self.faults.pose(self.time, e)
        return None if e is None else dataclasses.replace(e, odom=self.odometry.pose)

    # ================================================================ observers ====
    @property
    def current_plan(self) -> Optional[np.ndarray]:
        """(N,2) map-frame path of the active goal, a new array object after each replan."""
        return self.nav.current_plan

    @property
    def estimated_pose(self) -> Optional[Pose2D]:
        return self._estimate_pose()

    @property
    def odom_pose(self) -> Pose2D:
        return self.odometry.pose

    @property
    def velocity(self) -> tuple[float, float]:
        return self.base.v, self.base.w

    def obstacle_states(self) -> list[tuple[int, float, float, float]]:
        """(id, x, y, r) of the moving obstacles now (id = index in scenario.obstacles)."""
        return self.world.moving_states()

    def drain_events(self) -> list[dict]:
        self._events.extend(self.nav.events)
        self.nav.events.clear()
        self._events.extend(self.manoeuvres.events)
        self.manoeuvres.events.clear()
        drain = getattr(self.localizer, "drain_events", None)
        if drain is not None:
            self._events.extend(drain())
        if self.faults.events:
            self._events.extend(self.faults.events)
            self.faults.events.clear()
        out, self._events = self._events, []
        return out

    def inject_service_failure(self, name: str, count: int = 1) -> None:
        """Make the next ``count`` calls of service ``name`` (``clear_costmap`` or
        ``relocalization``) fail (tests, robustness runs)."""
        self._fail_next[name] = self._fail_next.get(name, 0) + int(count)

    # ================================================================ Robot port ====
    def now(self) -> float:
        return self.time

    def navigate_to(self, goal: Pose2D) -> int:
        self._cmd = (0.0, 0.0)
        self.manoeuvres.end("ended by a navigation goal", self.time)
        if self.faults.active and self.faults.reject_goal(self.time):
            gid = self.nav.reject(goal, self.time, "rejected (injected fault)")
        else:
            gid = self.nav.navigate_to(goal, self.time)
            if self.faults.active:
                self.faults.schedule_abort(gid, self.time)
        self._events.extend(self.nav.events)
        self.nav.events.clear()
        return gid

    def goal_state(self, goal_id: int) -> GoalState:
        return self.nav.goal_state(goal_id)

    def cancel_goal(self, goal_id: int) -> None:
        self.nav.cancel(goal_id, self.time)
        self._events.extend(self.nav.events)
        self.nav.events.clear()

    def drive(self, v: float, w: float) -> None:
        """cmd_vel; ignored (and counted) while a navigation goal is pending or active."""
        if self.nav.busy:
            self.ignored_commands += 1
            return
        if not (math.isfinite(v) and math.isfinite(w)):
            self.ignored_commands += 1
            return
        self.manoeuvres.end("ended by a velocity command", self.time)
        self._cmd = self.base.limit_command(float(v), float(w))
        self._cmd_t = self.time

    def stop(self) -> None:
        self.drive(0.0, 0.0)

    def clear_local_costmap(self) -> ServiceCall:
        call = ServiceCall("clear_costmap", self.time)
        self._events.append({"t": self.time, "type": "clear_costmap_request"})
        if self.faults.active and self.faults.call_times_out("clear_costmap", self.time):
            return call  # never answered: stays PENDING

        def action() -> bool:
            self.nav.clear_local()
            return True
        self._calls.append(_Call(call, self.time + self.params.services.delay_s, action))
        return call

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        call = ServiceCall("relocalization", self.time)
        ev = {"t": self.time, "type": "relocalization_request", "mode": "global" if around is None else "around"}
        if around is not None:
            ev["around"] = [around.x, around.y, around.yaw]
        self._events.append(ev)

        def action() -> bool:
            if around is None:
                return bool(self.localizer.request_global())
            return bool(self.localizer.request_around(around, std_xy, std_yaw))
        self._calls.append(_Call(call, self.time + self.params.services.delay_s, action))
        return call

    # -- Manoeuvres (optional capability; mission.sim.manoeuvres) ---------------------
    def spin(self, angle_rad: float, time_allowance_s: float = 10.0) -> ServiceCall:
        return self._manoeuvre("spin", "spin", angle_rad, 0.0, time_allowance_s)

    def back_up(self, distance_m: float, speed_m_s: float = 0.1, time_allowance_s: float = 10.0) -> ServiceCall:
        return self._manoeuvre("back_up", "drive", -abs(distance_m), speed_m_s, time_allowance_s)

    def drive_on_heading(self, distance_m: float, speed_m_s: float = 0.1,
                         time_allowance_s: float = 10.0) -> ServiceCall:
        return self._manoeuvre("drive_on_heading", "drive", distance_m, speed_m_s, time_allowance_s)

    def wait(self, duration_s: float) -> ServiceCall:
        return self._manoeuvre("wait", "wait", duration_s, 0.0, float(duration_s) + 1.0)

    def _manoeuvre(self, name: str, kind: str, amount: float, speed: float, allowance: float) -> ServiceCall:
        if self.nav.busy:  # the tree never overlaps them; the goal is preempted as by a new goal
            self.nav.cancel(self.nav.active.gid, self.time)
        self._cmd = (0.0, 0.0)
        self._cmd_t = self.time
        call = self.manoeuvres.start(name, kind, float(amount), float(speed), float(allowance), self.time,
                                     self.odometry.pose)
        self._events.extend(self.manoeuvres.events)
        self.manoeuvres.events.clear()
        return call

    def pose_estimate(self) -> Optional[PoseEstimate]:
        return self._pose_estimate()

    def kidnapped(self) -> bool:
        return self._lifted is not None

    def scan_summary(self) -> Optional[ScanSummary]:
        s = self.last_scan
        if s is None:
            return None
        cached = self._scan_summary
        if cached is None or cached[0] is not s:  # one summary per scan (the tree asks every tick)
            summary = ScanSummary(clearance=s.clearance(), stamp=s.stamp, hits=s.points_base, range_max=s.range_max,
                                  strip_half_width_m=self.params.base.radius + STRIP_MARGIN_M)
            cached = self._scan_summary = (s, summary)
        return cached[1]

    def take_gate_observations(self) -> list[GateObservation]:
        out, self._observations = self._observations, []
        return out

    def take_cone_observations(self) -> list[ConeObservation]:
        out, self._cone_observations = self._cone_observations, []
        return out

    def set_planning_constraints(self, constraints: PlanningConstraints) -> None:
        self.nav.set_constraints(constraints)
