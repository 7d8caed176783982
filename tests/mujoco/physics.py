"""The physics of the MuJoCo cell: the world's bodies, the arm and its jaws, the wrist sensor.

Built from a cell scene (`wismo_cell::protocol::CellScene`, JSON): the robot's URDF compiled
by MuJoCo and completed through its model editing (mjSpec) -- masses from the collision
geometry, position-controlled arm joints with gravity compensation, force-limited jaws with
friction, a site at the tool point -- plus the world's fixed bodies as static geoms, its
movable ones as free bodies with their mass and friction coefficient, and a floor.

Everything the driver reports comes from MuJoCo's state: joint positions and velocities, the
jaws' opening, and the wrist wrench, summed from the contact forces MuJoCo computes between
the hand (with what the jaws hold) and everything else.
"""

import json
import math

import mujoco
import numpy as np

from obstacles import Obstacles

# Simulation step: the arm's position control runs at 1 kHz.
TIMESTEP_S = 0.001

# Arm joint gains (N·m/rad and N·m·s/rad) by the URDF's effort limit class: stiff enough to
# follow a trajectory within a few milliradians, damped to be still within a few steps.
KP_PER_EFFORT = 20.0
KV_PER_EFFORT = 1.0
# Reflected rotor inertia of each arm joint (kg·m²) per N·m of effort: an industrial arm's
# drives dominate its joint inertia, and keep the stiff loop stable at 1 kHz.
ARMATURE_PER_EFFORT = 0.0005

# Jaws: position gain (N/m), damping (N·s/m), speed of the commanded opening (m/s).
JAW_KP = 40000.0
JAW_KV = 200.0
JAW_SPEED_M_S = 0.1
# The wrist sensor's low-pass filter time constant, seconds (about 30 Hz).
WRENCH_FILTER_S = 0.005
# Contact stiffness: MuJoCo's constraint time constant, the smallest the step allows.
CONTACT_TIMECONST_S = 2 * TIMESTEP_S
# Density of the robot's links, kg/m³ (aluminium castings with hollows).
LINK_DENSITY = 1000.0
# The wrist filter's gain per step (first-order low-pass, time constant `WRENCH_FILTER_S`).
_WRENCH_K = TIMESTEP_S / (WRENCH_FILTER_S + TIMESTEP_S)

# No force, no torque: what `_contact_wrench` returns without a contact across the sensor
# (read, never written).
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False
# The cyclic index orders of a cross product's components.
_YZX = [1, 2, 0]
_ZXY = [2, 0, 1]


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]


def _rotate(q, v):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3) @ np.asarray(v, dtype=float)


class Physics:
    """The simulated cell: a MuJoCo model and its state."""

    def __init__(self, scene):
        self.scene = scene
        robot = scene["robot"]
        with open(robot["urdf"], encoding="utf-8") as f:
            spec = mujoco.MjSpec.from_string(f.read())
        spec.option.timestep = TIMESTEP_S
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        # Elliptic friction cones and a high impratio: a grasp holds by friction without
        # creeping, as a rigid jaw does.
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        spec.option.noslip_iterations = 3
        # Bodies at rest sleep until something touches them: the cell's many resting objects
        # cost nothing while the arm moves elsewhere.
        spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        robot_bodies = [b.name for b in spec.bodies if b.name != "world"]
        self.robot_bodies = set(robot_bodies)
        joints = {j.name: j for j in spec.joints}
        self.arm_joints = list(robot["joint_names"])
        for name in self.arm_joints:
            if name not in joints:
                raise ValueError(f"the URDF has no joint `{name}`")
        self.jaw_joints = sorted(
            j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_SLIDE
        )
        if len(self.jaw_joints) != 2:
            raise ValueError(f"expected two prismatic jaw joints, found {self.jaw_joints}")
        for b in spec.bodies:
            if b.name == "world":
                continue
            # The controller compensates the arm's own weight (as industrial drives do); the
            # load's weight it does not know.
            b.gravcomp = 1.0
        for g in spec.geoms:
            g.density = LINK_DENSITY
            # MuJoCo takes the larger of two geoms' coefficients: the robot's are zero, so the
            # object's coefficient is the contact's.
            g.friction = [0.0, 0.005, 0.0001]
        # The tool point: a site on the tool link (fused into its parent when compiled).
        tool = spec.body(robot["tool_link"])
        if tool is None:
            raise ValueError(f"the URDF has no link `{robot['tool_link']}`")
        tool.add_site(name="wismo_tool", pos=[0, 0, 0])
        efforts = {}
        for name in self.arm_joints:
            j = joints[name]
            effort = float(j.actfrcrange[1]) if j.actfrclimited else 0.0
            effort = effort if effort > 0 else 100.0
            efforts[name] = effort
            j.armature = ARMATURE_PER_EFFORT * effort
            a = spec.add_actuator(name=f"drive_{name}", target=name)
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=KP_PER_EFFORT * effort, kv=KV_PER_EFFORT * effort)
            a.forcelimited = True
            a.forcerange = [-effort, effort]
            # The drive's limit, not the URDF's effort as a passive joint limit.
            j.actfrclimited = False
        for name in self.jaw_joints:
            j = joints[name]
            j.actfrclimited = False
            j.armature = 0.01
            a = spec.add_actuator(name=f"drive_{name}", target=name)
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=JAW_KP, kv=JAW_KV)
            a.forcelimited = True
            a.forcerange = [-1.0, 1.0]
        self.jaw_max_force_n = min(
            float(joints[n].actfrcrange[1]) if joints[n].actfrcrange[1] > 0 else 200.0
            for n in self.jaw_joints
        )
        # The robot's links never collide with one another here (the planner keeps them apart;
        # the jaws touching each other is not a contact the wrist feels).
        for i, a in enumerate(robot_bodies):
            for b in robot_bodies[i + 1 :]:
                spec.add_exclude(bodyname1=a, bodyname2=b)
        world = spec.worldbody
        world.add_geom(
            name="wismo_floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[5, 5, 0.1],
            pos=[0, 0, 0],
        )
        self.movable = []
        self.holes = {}
        for h in scene.get("holes", []):
            self.holes.setdefault(h["parent"], []).append(h)
        for b in scene["bodies"]:
            self._add_body(spec, world, b)
        self.obstacles = Obstacles(scene)
        self.obstacles.add_to(world)
        # Contacts as stiff as the step allows (MuJoCo's time constant at twice the step): a
        # softer contact lets a squeezed part creep along the jaws under a sustained load, as
        # no rigid jaw does.
        for g in spec.geoms:
            g.solref = [CONTACT_TIMECONST_S, 1.0]
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.obstacles.bind(m)
        self.arm_qpos = [m.jnt_qposadr[m.joint(n).id] for n in self.arm_joints]
        self.arm_dof = [m.jnt_dofadr[m.joint(n).id] for n in self.arm_joints]
        self.jaw_qpos = [m.jnt_qposadr[m.joint(n).id] for n in self.jaw_joints]
        self.jaw_dof = [m.jnt_dofadr[m.joint(n).id] for n in self.jaw_joints]
        self.arm_act = [m.actuator(f"drive_{n}").id for n in self.arm_joints]
        self.jaw_act = [m.actuator(f"drive_{n}").id for n in self.jaw_joints]
        self.kv_over_kp = np.array([KV_PER_EFFORT / KP_PER_EFFORT] * len(self.arm_joints))
        self.jaw_upper = [float(m.jnt_range[m.joint(n).id][1]) for n in self.jaw_joints]
        self.tool_site = m.site("wismo_tool").id
        robot_ids = {m.body(n).id for n in robot_bodies if _has_body(m, n)}
        self.robot_ids = robot_ids
        # The hand: the body that carries the jaws, and everything below it. The wrist sensor
        # sits between it and the arm.
        self.jaw_body_ids = [int(m.jnt_bodyid[m.joint(n).id]) for n in self.jaw_joints]
        hand_root = int(m.body_parentid[self.jaw_body_ids[0]])
        self.hand_ids = {i for i in range(m.nbody) if _below(m, i, hand_root)}
        self.movable_ids = {m.body(n).id: n for n in self.movable}
        self.is_movable = np.zeros(m.nbody, dtype=bool)
        self.is_movable[list(self.movable_ids)] = True
        self.is_hand = np.zeros(m.nbody, dtype=bool)
        self.is_hand[list(self.hand_ids)] = True
        self.is_jaw = np.zeros(m.nbody, dtype=bool)
        self.is_jaw[self.jaw_body_ids] = True
        # The per-step paths index MuJoCo's arrays through these (a slice where the addresses
        # run on, else an index array), not through Python lists.
        self._arm_q = _index(self.arm_qpos)
        self._arm_v = _index(self.arm_dof)
        self._arm_ctrl = _index(self.arm_act)
        self._jaw_ctrl = _index(self.jaw_act)
        self._geom_body = m.geom_bodyid
        home = robot["home_joints_rad"]
        for k, adr in enumerate(self.arm_qpos):
            self.data.qpos[adr] = home[k]
        self.target = np.array(home, dtype=float)
        self.target_velocity = np.zeros(len(home))
        self.jaw_target = 0.0
        self.jaw_command = 0.0
        self.command_jaws(0.0, 0.0)
        # The filtered wrench, force then torque (`force_f` and `torque_f` are its halves).
        self.wrench_f = np.zeros(6)
        self.force_f = self.wrench_f[:3]
        self.torque_f = self.wrench_f[3:]
        self._wrench_at_rest = True
        self._apply_controls()
        self.obstacles.update(self.data)
        mujoco.mj_forward(m, self.data)

    def _add_body(self, spec, world, b):
        shape = b["shape"]
        if "box" in shape:
            sx, sy, sz = shape["box"]["size_m"]
            gtype, size, h = mujoco.mjtGeom.mjGEOM_BOX, [sx / 2, sy / 2, sz / 2], sz
        else:
            c = shape["cylinder"]
            r, h = c["radius_m"], c["height_m"]
            gtype, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [r, h / 2, 0]
        mu = float(b["friction"])
        friction = [mu, 0.005, 0.0001]
        q = b["quaternion_wxyz"]
        p = np.asarray(b["position_m"], dtype=float)
        if b["movable"]:
            body = world.add_body(name=b["name"], pos=p.tolist(), quat=list(q))
            body.add_freejoint()
            body.add_geom(
                name=b["name"],
                type=gtype,
                size=size,
                pos=[0, 0, h / 2],
                mass=float(b["mass_kg"]),
                friction=friction,
                condim=4,
            )
            self.movable.append(b["name"])
        elif "box" in shape and self.holes.get(b["name"]):
            self._add_box_with_holes(world, b, friction)
        else:
            centre = p + _rotate(q, [0, 0, h / 2])
            world.add_geom(
                name=b["name"],
                type=gtype,
                size=size,
                pos=centre.tolist(),
                quat=list(q),
                friction=friction,
                condim=4,
            )

    def _add_box_with_holes(self, world, b, friction):
        """A fixed box with square holes (side: the hole's diameter) cut into its top: the box
        split on a grid along the holes' edges, each cell full height or, under a hole, up to
        the hole's bottom."""
        sx, sy, sz = b["shape"]["box"]["size_m"]
        q = b["quaternion_wxyz"]
        p = np.asarray(b["position_m"], dtype=float)
        qinv = [q[0], -q[1], -q[2], -q[3]]
        cut = []
        for h in self.holes[b["name"]]:
            local = _rotate(qinv, np.asarray(h["position_m"], dtype=float) - p)
            r = h["diameter_m"] / 2
            cut.append((local[0] - r, local[0] + r, local[1] - r, local[1] + r, h["depth_m"]))
        xs = sorted({-sx / 2, sx / 2, *[c[0] for c in cut], *[c[1] for c in cut]})
        ys = sorted({-sy / 2, sy / 2, *[c[2] for c in cut], *[c[3] for c in cut]})
        xs = [x for x in xs if -sx / 2 <= x <= sx / 2]
        ys = [y for y in ys if -sy / 2 <= y <= sy / 2]
        k = 0
        for x0, x1 in zip(xs, xs[1:]):
            for y0, y1 in zip(ys, ys[1:]):
                cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
                top = sz
                for hx0, hx1, hy0, hy1, depth in cut:
                    if hx0 < cx < hx1 and hy0 < cy < hy1:
                        top = min(top, sz - depth)
                if top <= 1e-6 or x1 - x0 <= 1e-6 or y1 - y0 <= 1e-6:
                    continue
                centre = p + _rotate(q, [cx, cy, top / 2])
                world.add_geom(
                    name=f"{b['name']}#{k}",
                    type=mujoco.mjtGeom.mjGEOM_BOX,
                    size=[(x1 - x0) / 2, (y1 - y0) / 2, top / 2],
                    pos=centre.tolist(),
                    quat=list(q),
                    friction=friction,
                    condim=4,
                )
                k += 1

    # --- state ------------------------------------------------------------------------------

    @property
    def time_s(self):
        return float(self.data.time)

    def arm_positions(self):
        return [float(self.data.qpos[a]) for a in self.arm_qpos]

    def arm_velocities(self):
        return [float(self.data.qvel[a]) for a in self.arm_dof]

    def arm_q(self):
        """The arm's joint positions (rad) as an array, in `arm_joints` order."""
        return self.data.qpos[self._arm_q].copy()

    def arm_speed_max(self):
        """The fastest arm joint's speed now, rad/s."""
        return float(np.abs(self.data.qvel[self._arm_v]).max())

    def jaw_positions(self):
        return [float(self.data.qpos[a]) for a in self.jaw_qpos]

    def jaw_velocities(self):
        return [float(self.data.qvel[a]) for a in self.jaw_dof]

    def width_m(self):
        return sum(self.jaw_positions())

    def tool_point(self):
        return np.array(self.data.site_xpos[self.tool_site])

    def _contact_bodies(self):
        n = self.data.ncon
        if n == 0:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        geoms = self.data.contact.geom
        return self.model.geom_bodyid[geoms[:n, 0]], self.model.geom_bodyid[geoms[:n, 1]]

    def held(self):
        """The movable bodies both jaws touch."""
        return self._held(*self._contact_bodies())

    def _held(self, b1, b2):
        if not (self.is_jaw[b1].any() or self.is_jaw[b2].any()):
            return set()
        both = None
        for jaw in self.jaw_body_ids:
            other = np.concatenate([b2[b1 == jaw], b1[b2 == jaw]])
            touching = {int(b) for b in other if self.is_movable[b]}
            both = touching if both is None else both & touching
        return both

    def wrench(self):
        """The wrist sensor's reading: force (N) and torque about the tool point (N·m), base
        frame, low-pass filtered (time constant `WRENCH_FILTER_S`, as a force/torque sensor's
        own filter smooths the millisecond spikes of edge contacts)."""
        return self.force_f.copy(), self.torque_f.copy()

    def wrench_magnitudes(self):
        """The magnitudes of the wrist sensor's force (N) and torque (N·m), as `wrench` reads
        them, without copying them."""
        f, t = self.force_f, self.torque_f
        return math.sqrt(f.dot(f)), math.sqrt(t.dot(t))

    def _contact_wrench(self):
        """What the world's contacts exert on the hand and on what the jaws hold, now: the
        wrist sensor with the hand's and the load's weight and inertia compensated, as a
        driver tares it."""
        n = self.data.ncon
        if n == 0:
            return _ZERO3, _ZERO3
        contact = self.data.contact
        bodies = self._geom_body[contact.geom[:n]]
        b1, b2 = bodies[:, 0], bodies[:, 1]
        inside = self.is_hand
        held = self._held(b1, b2)
        if held:
            inside = inside.copy()
            inside[list(held)] = True
        in1, in2 = inside[b1], inside[b2]
        cross = np.nonzero(in1 != in2)[0]
        if len(cross) == 0:
            return _ZERO3, _ZERO3
        tool = self.data.site_xpos[self.tool_site]
        f6 = np.empty((len(cross), 6))
        for row, i in enumerate(cross.tolist()):
            mujoco.mj_contactForce(self.model, self.data, i, f6[row])
        # The contact forces in the world, as geom1 exerts them on geom2 (each contact's
        # frame has the normal and the tangents as its rows), then on the inside's side.
        frames = contact.frame[cross].reshape(-1, 3, 3)
        f = (frames * f6[:, :3, None]).sum(axis=1)
        f *= np.where(in2[cross], 1.0, -1.0)[:, None]
        r = contact.pos[cross] - tool
        # The torques about the tool point, r × f for each contact.
        torque = r[:, _YZX] * f[:, _ZXY] - r[:, _ZXY] * f[:, _YZX]
        return f.sum(axis=0), torque.sum(axis=0)

    def arm_contacts(self):
        """Robot links above the hand touching the world: (link, body) names."""
        out = []
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            for a, b in ((b1, b2), (b2, b1)):
                if a in self.robot_ids and a not in self.hand_ids and b not in self.robot_ids:
                    out.append((self.model.body(a).name, self.model.body(b).name))
        return out

    def body_pose(self, name):
        b = self.model.body(name).id
        return np.array(self.data.xpos[b]), np.array(self.data.xquat[b])

    # --- control ----------------------------------------------------------------------------

    def set_arm_target(self, positions, velocities):
        self.target = np.asarray(positions, dtype=float)
        self.target_velocity = np.asarray(velocities, dtype=float)

    def hold_arm(self):
        """The arm holds where it is now."""
        self.set_arm_target(self.arm_positions(), [0.0] * len(self.arm_joints))

    def command_jaws(self, width_m, max_effort_n):
        each = min(max(width_m / 2.0, 0.0), min(self.jaw_upper))
        self.jaw_target = each
        # A zero effort is the gripper's own limit (as GripperCommand drivers read it).
        limit = self.jaw_max_force_n if max_effort_n <= 0 else min(max_effort_n, self.jaw_max_force_n)
        self.jaw_limit_n = limit
        for a in self.jaw_act:
            self.model.actuator_forcerange[a] = [-limit, limit]

    def _apply_controls(self):
        d = self.data
        # Position control with velocity feed-forward: a position actuator's force is
        # kp·(ctrl − q) − kv·q̇, so ctrl = q_d + (kv/kp)·q̇_d gives kp·(q_d − q) + kv·(q̇_d − q̇).
        ctrl = self.target + self.kv_over_kp * self.target_velocity
        d.ctrl[self._arm_ctrl] = ctrl
        # The jaws' commanded opening moves at the jaws' speed toward the target.
        step = JAW_SPEED_M_S * TIMESTEP_S
        delta = self.jaw_target - self.jaw_command
        self.jaw_command += max(-step, min(step, delta))
        d.ctrl[self._jaw_ctrl] = self.jaw_command

    def step(self):
        self._apply_controls()
        self.obstacles.update(self.data)
        mujoco.mj_step(self.model, self.data)
        self.obstacles.record_touches(self.model, self.data, self.robot_ids)
        force, torque = self._contact_wrench()
        w = self.wrench_f
        if force is not _ZERO3:
            w += (np.concatenate((force, torque)) - w) * _WRENCH_K
            self._wrench_at_rest = False
        elif not self._wrench_at_rest:
            # No contact across the sensor: the reading decays toward zero (the same
            # arithmetic as above with a zero wrench), and rests once it is exactly zero.
            w -= w * _WRENCH_K
            self._wrench_at_rest = not w.any()

    def jaw_force_n(self):
        """The squeezing force the jaws exert now (the mean of the two drives'), newtons."""
        return float(np.mean([abs(self.data.actuator_force[a]) for a in self.jaw_act]))


def _index(addresses):
    """An index into a MuJoCo array for these addresses: a slice where they run on one after
    another (a view, read and written without a copy), else an index array."""
    a = np.asarray(addresses, dtype=np.intp)
    if len(a) > 0 and bool((np.diff(a) == 1).all()):
        return slice(int(a[0]), int(a[-1]) + 1)
    return a


def _has_body(m, name):
    try:
        m.body(name)
        return True
    except KeyError:
        return False


def _below(m, i, root):
    while i != 0:
        if i == root:
            return True
        i = m.body_parentid[i]
    return root == 0


def load_scene(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)
