#!/usr/bin/env python3
"""The MuJoCo cell: an independent physics simulator speaking the workbench's driver protocol.

    python3 tests/mujoco/cell.py --scene SCENE.json [--port 0] [--speed F]

SCENE.json is a cell scene (`wismo_cell::protocol::CellScene`). The cell listens on
ws://127.0.0.1:PORT/ (PORT 0: any free port) and prints `listening on ws://…` on stdout once
it does. It serves one link at a time; its physical state outlives a link, so a client that
connects again finds the arm where it stood.

It follows `follow_joint_trajectory_goal`s at 1 kHz with the arm position-controlled (the
points interpolated linearly, their velocities fed forward), enforces the goal's path and goal
tolerances and the force guard (`wismo_force_guard`) at every step, moves the force-limited
jaws on `gripper_command_goal`, and streams `follow_joint_trajectory_feedback`, `joint_state`
(the arm's joints and the jaws', `wismo_jaw_joints`) and `wrench_stamped` every
`--feedback-period` of simulated time (and a goal's first feedback as soon as it is accepted).
Simulated time passes only while a goal or a gripper command runs: as fast as the CPU allows,
or paced to `--speed` times the wall clock. The heartbeat runs on the wall clock: three periods
without a message from the client stop the arm and end the link.
"""

import argparse
import bisect
import collections
import contextlib
import json
import math
import sys
import threading
import time

import numpy as np

from websockets.exceptions import ConnectionClosed
from websockets.sync.server import serve

from physics import TIMESTEP_S, Physics, load_scene

PROTOCOL = "wismo-driver"
VERSION = 1
HEARTBEAT_PERIOD_S = 0.1
MISSED_HEARTBEATS = 3
# A goal's default path tolerance where the goal gives none (ROS's "controller default").
DEFAULT_PATH_TOLERANCE_RAD = 0.1
# After the last point, how long the arm may take to settle within the goal tolerance.
SETTLE_S = 0.2
SETTLE_VELOCITY_RAD_S = 0.02
# The jaws are still when they move slower than this, m/s.
JAW_STILL_M_S = 0.002
GRIPPER_TIMEOUT_S = 2.0

# One encoder for every message (`json.dumps` with separators builds a new one per call).
_encode = json.JSONEncoder(separators=(",", ":")).encode

# Result codes of FollowJointTrajectory.
SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP = 0, -1, -2, -3
# A goal stamped within this of now starts now.
STAMP_SLACK_S = 1e-6
PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED = -4, -5


def stamp(t):
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def seconds(d):
    if not isinstance(d, dict) or set(d) != {"sec", "nanosec"}:
        raise ValueError(f"not a duration: {d!r}")
    if not (0 <= d["nanosec"] < 1_000_000_000):
        raise ValueError(f"nanosec {d['nanosec']} out of range")
    return d["sec"] + d["nanosec"] * 1e-9


class Rejected(Exception):
    def __init__(self, code, words):
        super().__init__(words)
        self.code = code


class Goal:
    """A trajectory goal, checked and ready to follow."""

    def __init__(self, goal_id, msg, joints):
        self.id = goal_id
        traj = msg["trajectory"]
        names = traj["joint_names"]
        if sorted(names) != sorted(joints):
            raise Rejected(
                INVALID_JOINTS,
                f"a goal moves every arm joint ({', '.join(joints)}); this one names "
                f"{', '.join(names)}",
            )
        self.order = [names.index(j) for j in joints]
        self.times, self.points, self.velocities = [], [], []
        last = -math.inf
        for k, p in enumerate(traj["points"]):
            t = seconds(p["time_from_start"])
            q = p["positions"]
            if len(q) != len(names) or not all(math.isfinite(x) for x in q):
                raise Rejected(INVALID_GOAL, f"point {k}: bad positions")
            if t <= last or t < 0:
                raise Rejected(INVALID_GOAL, f"point {k}: time_from_start does not increase")
            last = t
            self.times.append(t)
            self.points.append([q[i] for i in self.order])
            v = p.get("velocities") or []
            self.velocities.append([v[i] for i in self.order] if len(v) == len(names) else None)
        if not self.points:
            raise Rejected(INVALID_GOAL, "the trajectory has no points")
        self.names = names
        # When the trajectory starts on the cell's clock (`header.stamp`; 0: now).
        header = traj.get("header") or {}
        self.stamp_s = seconds(header.get("stamp", {"sec": 0, "nanosec": 0}))
        if self.stamp_s < 0:
            raise Rejected(INVALID_GOAL, "header.stamp is negative")
        tol = {t["name"]: t["position"] for t in msg.get("path_tolerance", [])}
        self.path_tol = [
            tol.get(j, 0.0) if tol.get(j, 0.0) != 0 else DEFAULT_PATH_TOLERANCE_RAD for j in joints
        ]
        gtol = {t["name"]: t["position"] for t in msg.get("goal_tolerance", [])}
        self.goal_tol = [gtol.get(j, 0.0) for j in joints]
        self.goal_time_s = seconds(msg.get("goal_time_tolerance", {"sec": 0, "nanosec": 0}))
        guard = msg.get("wismo_force_guard")
        self.max_force = guard["max_force"] if guard else None
        self.max_torque = guard.get("max_torque") if guard else None
        self.start_s = None
        self.start_q = None
        # The per-step forms: the points as an array, each segment's rise and velocity, and
        # the path tolerance with the unchecked joints (tolerance ≤ 0) never exceeded.
        self._q = np.array(self.points, dtype=float)
        self._rise = self._q[1:] - self._q[:-1]
        self._h = [b - a for a, b in zip(self.times, self.times[1:])]
        self._v = self._rise / np.array(self._h or [1.0])[:, None]
        self._v.flags.writeable = False
        tol = np.array(self.path_tol, dtype=float)
        self.path_tol_checked = np.where(tol > 0, tol, np.inf)

    def starts_later(self, now_s):
        """Whether the goal's stamp is ahead of `now_s`; Rejected (OLD_HEADER_TIMESTAMP) if it
        has passed."""
        if self.stamp_s == 0 or abs(self.stamp_s - now_s) <= STAMP_SLACK_S:
            return False
        if self.stamp_s < now_s:
            raise Rejected(
                OLD_HEADER_TIMESTAMP,
                f"the goal was to start at {self.stamp_s:.6f} s; the cell's clock is at "
                f"{now_s:.6f} s",
            )
        return True

    @property
    def duration_s(self):
        return self.times[-1]

    def desired(self, t):
        """Desired positions and velocities at goal time t (in the cell's joint order), as
        arrays: the points interpolated linearly."""
        times = self.times
        if t <= times[0]:
            # Before the first point: from where the arm stood toward it.
            if times[0] <= 0:
                return self._q[0].copy(), np.zeros(len(self._q[0]))
            s = max(t, 0.0) / times[0]
            start = np.asarray(self.start_q, dtype=float)
            rise = self._q[0] - start
            return start + rise * s, rise / times[0]
        if t >= times[-1]:
            return self._q[-1].copy(), np.zeros(len(self._q[-1]))
        lo = bisect.bisect_right(times, t) - 1
        s = (t - times[lo]) / self._h[lo]
        # The velocity is the segment's own row: read, never written.
        return self._q[lo] + self._rise[lo] * s, self._v[lo]


class Driver:
    """One link's protocol over the cell's physics."""

    def __init__(self, cell, ws, options):
        self.cell = cell
        self.physics = cell.physics
        self.ws = ws
        self.options = options
        # Messages read while looking for heartbeats, not yet acted on.
        self.pending = collections.deque()
        self.send_lock = threading.Lock()
        self.alive = True
        self.last_heard = time.monotonic()
        self.goal = None

    # --- the link ---------------------------------------------------------------------------

    def send(self, msg):
        text = _encode(msg)
        with self.send_lock:
            self.ws.send(text)

    def receive(self, timeout_s):
        """The next message other than a heartbeat, waiting up to `timeout_s` (0: only one
        already here); None if none came. The session's own thread reads the link (no reader
        thread and queue of the cell's own in between), so a goal is acted on as soon as the
        connection has it."""
        if self.pending:
            return self.pending.popleft()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                text = self.ws.recv(timeout=max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                return None
            except ConnectionClosed:
                return {"type": "_closed"}
            self.last_heard = time.monotonic()
            try:
                msg = json.loads(text)
                if not isinstance(msg, dict) or "type" not in msg:
                    raise ValueError("not a message object")
            except ValueError as e:
                return {"type": "_malformed", "why": str(e)}
            if msg["type"] != "heartbeat":
                return msg

    def heartbeat(self):
        seq = 0
        while self.alive:
            seq += 1
            try:
                self.send({"type": "heartbeat", "seq": seq})
            except ConnectionClosed:
                return
            time.sleep(HEARTBEAT_PERIOD_S)

    def silent(self):
        """Whether the client has sent nothing for three heartbeat periods (what it sent is
        read first: a long gripper command or settling reads nothing meanwhile)."""
        if time.monotonic() - self.last_heard <= MISSED_HEARTBEATS * HEARTBEAT_PERIOD_S:
            return False
        msg = self.receive(0)
        if msg is not None:
            self.pending.appendleft(msg)
        return time.monotonic() - self.last_heard > MISSED_HEARTBEATS * HEARTBEAT_PERIOD_S

    # --- streaming --------------------------------------------------------------------------

    def stream(self):
        p = self.physics
        t = stamp(p.time_s)
        jaws = [max(x, 0.0) for x in p.jaw_positions()]
        self.send(
            {
                "type": "joint_state",
                "header": {"stamp": t, "frame_id": ""},
                "name": p.arm_joints + p.jaw_joints,
                "position": p.arm_positions() + jaws,
                "velocity": p.arm_velocities() + p.jaw_velocities(),
                "effort": [],
            }
        )
        force, torque = p.wrench()
        self.send(
            {
                "type": "wrench_stamped",
                "header": {"stamp": t, "frame_id": "base_link"},
                "wrench": {
                    "force": dict(zip("xyz", map(float, force))),
                    "torque": dict(zip("xyz", map(float, torque))),
                },
            }
        )
        self.perceive()

    def perceive(self):
        """The perception scan due now, if the cell has perception (`wismo_detected_boxes`)."""
        p = self.physics
        scan = p.obstacles.scan(p.model, p.data)
        if scan is not None:
            self.send(scan)

    def feedback(self, goal, t, desired):
        p = self.physics
        actual = p.arm_positions()
        inv = [0] * len(goal.order)
        for cell_i, goal_i in enumerate(goal.order):
            inv[goal_i] = cell_i
        in_goal = lambda xs: [xs[inv[i]] for i in range(len(xs))]  # noqa: E731
        d = in_goal(desired)
        a = in_goal(actual)
        tfs = stamp(t)
        point = lambda q: {  # noqa: E731
            "positions": q,
            "velocities": [],
            "accelerations": [],
            "time_from_start": tfs,
        }
        self.stream()
        self.send(
            {
                "type": "follow_joint_trajectory_feedback",
                "goal_id": goal.id,
                "header": {"stamp": stamp(p.time_s), "frame_id": ""},
                "joint_names": goal.names,
                "desired": point(d),
                "actual": point(a),
                "error": point([x - y for x, y in zip(a, d)]),
            }
        )

    def result(self, goal, code, words, guard_stop=None):
        self.stream()
        msg = {
            "type": "follow_joint_trajectory_result",
            "goal_id": goal.id,
            "error_code": code,
            "error_string": words,
        }
        if guard_stop is not None:
            msg["wismo_guard_stop"] = guard_stop
        self.send(msg)

    # --- the session ------------------------------------------------------------------------

    def run(self):
        hello = self.ws.recv(timeout=5)
        try:
            hello = json.loads(hello)
        except ValueError as e:
            self.send({"type": "error", "message": f"malformed hello: {e}"})
            return
        if hello.get("type") != "hello" or hello.get("protocol") != PROTOCOL:
            self.send({"type": "error", "message": "the first message must be hello"})
            return
        if hello.get("version") != VERSION:
            self.send(
                {
                    "type": "version_mismatch",
                    "supported": [VERSION],
                    "reason": f"this driver speaks version {VERSION}",
                }
            )
            return
        p = self.physics
        self.send(
            {
                "type": "welcome",
                "protocol": PROTOCOL,
                "version": VERSION,
                "joint_names": p.arm_joints,
                "heartbeat_period": stamp(HEARTBEAT_PERIOD_S),
                "wismo_jaw_joints": p.jaw_joints,
            }
        )
        self.stream()
        self.last_heard = time.monotonic()
        threading.Thread(target=self.heartbeat, daemon=True).start()
        try:
            while self.alive:
                msg = self.receive(HEARTBEAT_PERIOD_S)
                if msg is None:
                    if self.silent():
                        self.stop_arm("the client's heartbeat stopped")
                        break
                    continue
                if not self.handle(msg):
                    break
        finally:
            self.alive = False
            self.stop_arm("the link ended")

    def stop_arm(self, why):
        self.physics.hold_arm()
        self.goal = None
        self.cell.log(f"arm stopped: {why}")

    def handle(self, msg):
        """Acts on one message; False ends the link."""
        kind = msg.get("type")
        if kind == "_closed":
            return False
        if kind == "_malformed":
            self.stop_arm("malformed message")
            self.send({"type": "error", "message": f"malformed message: {msg['why']}"})
            return True
        if kind == "stop":
            self.stop_arm("stop")
            return True
        if kind == "cancel_goal":
            # Nothing runs between messages: a cancel for a goal that has ended is late.
            return True
        if kind == "follow_joint_trajectory_goal":
            return self.follow(msg)
        if kind == "gripper_command_goal":
            return self.grip(msg)
        self.send({"type": "error", "message": f"unknown message type `{kind}`"})
        self.stop_arm(f"unknown message {kind}")
        return True

    def pace(self, wall0, sim0):
        speed = self.options.speed
        if speed and speed > 0:
            due = (self.physics.time_s - sim0) / speed - (time.monotonic() - wall0)
            if due > 0:
                time.sleep(due)

    def poll(self):
        """A message that interrupts the motion under way (cancel, stop, a new goal, the end of
        the link), if one came."""
        return self.receive(0)

    def reject(self, msg, code, words):
        self.send(
            {
                "type": "goal_rejected",
                "goal_id": msg.get("goal_id", 0) if isinstance(msg, dict) else 0,
                "error_code": code,
                "error_string": words,
            }
        )

    def parse_goal(self, msg):
        """The goal of a `follow_joint_trajectory_goal`, checked against the cell's clock
        (a stamp that has passed is refused); None, answered with `goal_rejected`, if it is
        refused."""
        try:
            goal = Goal(msg["goal_id"], msg["goal"], self.physics.arm_joints)
            if goal.max_force is not None and not (goal.max_force > 0):
                raise Rejected(INVALID_GOAL, "the force guard's limit must be positive")
            goal.starts_later(self.physics.time_s)
            return goal
        except Rejected as e:
            self.reject(msg, e.code, str(e))
        except (KeyError, TypeError, ValueError) as e:
            self.reject(msg, INVALID_GOAL, f"malformed goal: {e}")
        return None

    def follow(self, msg):
        """Follows a goal (and the goals that replace it) to its end."""
        goal = self.parse_goal(msg)
        if goal is None:
            return True
        self.send({"type": "goal_accepted", "goal_id": goal.id})
        while goal is not None:
            with self.cell.timing():
                msg = self.run_goal(goal)
            if msg is False:
                return False
            goal = None
            if isinstance(msg, Goal):
                # A replacement, accepted, whose start has come.
                goal = msg
            elif msg is not None:
                if not self.handle(msg):
                    return False
        return True

    def run_goal(self, goal):
        """Runs one goal; returns the goal that replaces it (accepted, its start come), None
        when it ended, False when the link did, or another message that interrupted it.

        A replacement stamped ahead is accepted and held: this goal runs on until the stamp
        (its feedback and result go out under the replacement's id, the goal the client now
        has), then the replacement starts where this one has the arm. A replacement whose
        stamp has passed is refused (OLD_HEADER_TIMESTAMP) and this goal goes on."""
        p = self.physics
        steps_per_feedback = max(1, int(round(self.options.feedback_period_s / TIMESTEP_S)))
        wall0, sim0 = time.monotonic(), p.time_s
        if goal.stamp_s > p.time_s + STAMP_SLACK_S:
            # From rest, stamped ahead: the arm holds where it stands until the stamp.
            q_hold = p.arm_positions()
            p.set_arm_target(q_hold, [0.0] * len(q_hold))
            held = 0
            while p.time_s < goal.stamp_s - STAMP_SLACK_S:
                p.step()
                held += 1
                if held % steps_per_feedback == 0:
                    self.feedback(goal, 0.0, q_hold)
                    self.pace(wall0, sim0)
        goal.start_s = p.time_s
        goal.start_q = p.arm_positions()
        step = 0
        # A replacement stamped ahead, waiting for its start; the goal the client hears of.
        pending = None
        told = goal
        # The goal's first feedback, its state at t = 0, as soon as it starts (as a
        # controller's first cycle reports it).
        q_d, v_d = goal.desired(0.0)
        self.feedback(told, 0.0, q_d.tolist())
        while True:
            # The target of this step: the goal's desired state now (computed after the
            # previous step, at the same instant).
            p.set_arm_target(q_d, v_d)
            p.step()
            step += 1
            t = p.time_s - goal.start_s
            q = p.arm_q()
            if pending is not None and p.time_s >= pending.stamp_s - STAMP_SLACK_S:
                return pending
            q_d, v_d = goal.desired(t)
            # The force guard, every step.
            if goal.max_force is not None:
                f, tq = p.wrench_magnitudes()
                if f >= goal.max_force or (goal.max_torque is not None and tq >= goal.max_torque):
                    force, torque = p.wrench()
                    p.hold_arm()
                    at = self.in_goal(told, q.tolist())
                    self.result(
                        told,
                        SUCCESSFUL,
                        "stopped by the force guard",
                        {
                            "stamp": stamp(p.time_s),
                            "positions": at,
                            "wrench": {
                                "force": dict(zip("xyz", map(float, force))),
                                "torque": dict(zip("xyz", map(float, torque))),
                            },
                        },
                    )
                    return None
            # The path tolerance, every step.
            off = np.abs(q - q_d)
            beyond = off > goal.path_tol_checked
            if beyond.any():
                i = int(beyond.argmax())
                p.hold_arm()
                self.result(
                    told,
                    PATH_TOLERANCE_VIOLATED,
                    f"{p.arm_joints[i]} is {float(off[i]):.4f} rad off its path",
                )
                return None
            # Past its end with a replacement waiting, the arm holds the last point.
            if t >= goal.duration_s and pending is None:
                done = self.settle(goal)
                return done
            if step % steps_per_feedback == 0:
                # Before its start, the replacement's time is 0.
                self.feedback(told, t if pending is None else 0.0, q_d.tolist())
                self.pace(wall0, sim0)
                interrupt = self.poll()
                if interrupt is not None:
                    kind = interrupt.get("type")
                    if kind == "_closed":
                        p.hold_arm()
                        return False
                    if kind == "cancel_goal" and interrupt.get("goal_id") == told.id:
                        p.hold_arm()
                        self.result(told, SUCCESSFUL, "cancelled")
                        return None
                    if kind == "follow_joint_trajectory_goal":
                        new = self.parse_goal(interrupt)
                        if new is None:
                            # Refused (a stamp that has passed, say): this goal goes on.
                            continue
                        self.send({"type": "goal_accepted", "goal_id": new.id})
                        if new.starts_later(p.time_s):
                            pending = told = new
                            continue
                        # Replaced from where the arm is, without stopping.
                        return new
                    if kind == "stop":
                        p.hold_arm()
                        self.result(told, SUCCESSFUL, "stopped")
                        return None
                    if kind == "cancel_goal":
                        continue
                    # Anything else ends the goal first, then is handled.
                    p.hold_arm()
                    self.result(told, SUCCESSFUL, f"interrupted by {kind}")
                    return interrupt
            if self.silent():
                p.hold_arm()
                return False

    def in_goal(self, goal, values):
        out = [0.0] * len(values)
        for cell_i, goal_i in enumerate(goal.order):
            out[goal_i] = values[cell_i]
        return out

    def settle(self, goal):
        """After the last point: the arm settles on it, then the goal tolerance decides."""
        p = self.physics
        end = goal.points[-1]
        p.set_arm_target(end, [0.0] * len(end))
        limit = max(goal.goal_time_s, SETTLE_S)
        t0 = p.time_s
        while p.time_s - t0 < limit:
            if p.arm_speed_max() < SETTLE_VELOCITY_RAD_S:
                break
            p.step()
        q = p.arm_positions()
        self.feedback(goal, goal.duration_s, end)
        for i, (a, d, tol) in enumerate(zip(q, end, goal.goal_tol)):
            if tol > 0 and abs(a - d) > tol:
                self.result(
                    goal,
                    GOAL_TOLERANCE_VIOLATED,
                    f"{p.arm_joints[i]} ended {abs(a - d):.4f} rad off its goal",
                )
                return None
        self.result(goal, SUCCESSFUL, "")
        return None

    def grip(self, msg):
        p = self.physics
        try:
            goal_id = msg["goal_id"]
            width = float(msg["command"]["position"])
            effort = float(msg["command"]["max_effort"])
            if not (math.isfinite(width) and math.isfinite(effort)) or width < 0 or effort < 0:
                raise ValueError("position and max_effort must be finite numbers ≥ 0")
        except (KeyError, TypeError, ValueError) as e:
            self.send(
                {
                    "type": "goal_rejected",
                    "goal_id": msg.get("goal_id", 0),
                    "error_code": INVALID_GOAL,
                    "error_string": f"bad gripper command: {e}",
                }
            )
            return True
        self.send({"type": "goal_accepted", "goal_id": goal_id})
        with self.cell.timing():
            self.move_jaws(goal_id, width, effort)
        return True

    def move_jaws(self, goal_id, width, effort):
        p = self.physics
        p.command_jaws(width, effort)
        target = min(width, 2 * min(p.jaw_upper))
        t0 = p.time_s
        wall0 = time.monotonic()
        still = 0
        step = 0
        steps_per_feedback = max(1, int(round(self.options.feedback_period_s / TIMESTEP_S)))
        while p.time_s - t0 < GRIPPER_TIMEOUT_S:
            p.step()
            step += 1
            moving = max(abs(v) for v in p.jaw_velocities()) > JAW_STILL_M_S
            commanded = abs(p.jaw_command - p.jaw_target) < 1e-9
            still = 0 if moving or not commanded else still + 1
            if still >= 20:
                break
            if step % steps_per_feedback == 0:
                self.stream()
                self.pace(wall0, t0)
        w = max(p.width_m(), 0.0)
        stalled = abs(w - target) > 0.001
        self.stream()
        self.send(
            {
                "type": "gripper_command_result",
                "goal_id": goal_id,
                "position": w,
                "effort": p.jaw_force_n() if stalled else 0.0,
                "stalled": stalled,
                "reached_goal": not stalled,
            }
        )


class Cell:
    """The cell: its physics, and one link at a time."""

    def __init__(self, scene, options):
        self.physics = Physics(scene)
        self.options = options
        self.busy = threading.Lock()
        # Wall-clock seconds spent simulating (stepping, checking, streaming) and the
        # simulated seconds they covered: the cell's real-time factor. Beside it the CPU
        # seconds the simulating thread got, which tell the cell's own cost from the waits for
        # a core on a busy machine.
        self.wall_s = 0.0
        self.cpu_s = 0.0
        self.sim_s = 0.0

    @contextlib.contextmanager
    def timing(self):
        wall0, cpu0, sim0 = time.perf_counter(), time.thread_time(), self.physics.time_s
        try:
            yield
        finally:
            self.wall_s += time.perf_counter() - wall0
            self.cpu_s += time.thread_time() - cpu0
            self.sim_s += self.physics.time_s - sim0

    def report(self):
        if self.wall_s > 0:
            print(
                f"cell: {self.sim_s:.2f} s simulated in {self.wall_s:.2f} s of simulating "
                f"(real-time factor {self.sim_s / self.wall_s:.1f}x at {1 / TIMESTEP_S:.0f} Hz; "
                f"{self.sim_s / max(self.cpu_s, 1e-9):.1f}x over its {self.cpu_s:.2f} s of CPU)",
                file=sys.stderr,
                flush=True,
            )

    def log(self, line):
        if self.options.verbose:
            print(f"cell: {line}", file=sys.stderr, flush=True)

    def handler(self, ws):
        if not self.busy.acquire(blocking=False):
            ws.send(json.dumps({"type": "error", "message": "the cell serves one link at a time"}))
            return
        try:
            Driver(self, ws, self.options).run()
        except ConnectionClosed:
            pass
        finally:
            self.report()
            self.busy.release()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", required=True, help="the cell scene (JSON)")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--speed", type=float, default=0.0, help="simulated/wall time; 0: as fast as it can")
    ap.add_argument(
        "--feedback-period",
        dest="feedback_period_s",
        type=float,
        default=0.01,
        help="simulated seconds between two feedback messages",
    )
    ap.add_argument("--verbose", action="store_true")
    options = ap.parse_args()
    cell = Cell(load_scene(options.scene), options)
    # A long motion's goal is a few hundred kilobytes; 16 MiB bounds it.
    with serve(
        cell.handler, options.host, options.port, compression=None, max_size=16 * 1024 * 1024
    ) as server:
        host, port = server.socket.getsockname()[:2]
        print(f"listening on ws://{host}:{port}/", flush=True)
        server.serve_forever()


if __name__ == "__main__":
    main()
