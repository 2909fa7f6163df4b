"""A floating, compliant parallel-jaw hand dimensioned like a Franka hand, added to any scene as a `SpecExtra`.

`build_scene(xml, extras=[add_gripper(config)])` (or `build_gripper_scene(xml, config)`, which also indexes the
hand) gives a model whose last 7 actuators are the hand: ctrl = [x, y, z, a, b, c, opening] target positions.

Layout (every choice and why):
- Drive: 3 world-axis slide joints (body `gripper_mount`), then 3 hinges (body `gripper_wrist`), each under a
  MuJoCo position actuator (force = kp (target - q), clamped to `max_force` / `max_torque`) plus joint damping —
  Where2Act's / VAT-Mart's flying hand (a PD drive with a force limit). Not a mocap body + soft weld: a weld's
  stiffness is set through solref in units of the constraint's effective mass and has no force limit, while a joint
  servo has a stiffness in N/m and a force cap, so a wrong plan drags the part with at most `max_force` and the hand
  yields along the part's real constraint (the trajectory the adaptive refit learns from). Position actuators keep
  `mujoco.rollout` open-loop: ctrl is the target, no feedback is computed outside the simulator. Translation kp
  1000 N/m as Where2Act; rotation kp 50 N m/rad (a 10 cm lever: 5 N at 1 cm). Damping `dampratio` x critical for
  each joint's reflected inertia (`joint_damping`, 55 N s/m on the slides): Where2Act's fixed 400 N s/m would be 7x
  overdamped on this 0.76 kg hand and lag 8 cm behind a 0.2 m/s ramp; critical damping lags ~1 cm. The damping is a
  joint property, not the actuator's kv: implicitfast (also MJX) integrates both implicitly, but with kv on the
  actuator the force-clipped finger servo rang period-2 at dt 0.0075 (our reading: the clipped force keeps kv in
  the implicit derivative); as joint damping it does not.
- Orientation coordinates: the hinges turn about the wrist frame's z, y, x in that order, so
  R_hand = R_ref Rz(a) Ry(b) Rx(c) R_axes (`hand_rotation`, inverse `hand_angles`). Three hinges are singular
  where the last axis lines up with the first; R_ref = Ry(45 deg) puts that singularity at approach directions
  +-(1, 0, 1)/sqrt(2): approaching upward from below the front, or downward from behind the object — grasps on a
  front-facing object (front toward -X, camera above) never ask for those, while horizontal approaches (doors turning
  about vertical hinges) and top-down ones stay >= 45 deg away.
- Hand frame (site `gripper_tcp`, the grasp point, between the fingertip pads): x = closing axis, z = approach
  (palm -> fingertips), y = z x x. The hand's root frame is the TCP itself, so the slide values are the grasp
  point's world position and rotations turn about it. The fingers reach `finger_length - tcp_depth` (9 mm) past it.
- Fingers: each a slide joint 0..`finger_travel` (Franka: 0-4 cm) under one position actuator on a fixed tendon
  (length = q_left + q_right = the gap between the pads) with a joint equality keeping them symmetric (as
  MuJoCo Menagerie's Panda). The opening target ranges over [-finger_travel, 2 finger_travel]: closing commands
  `GripperConfig.closed_opening` = -finger_travel, so the servo pushes kp (travel + width) >= 80 N, clipped to
  `grip_force` (40 N; the Franka hand's continuous force is 70 N): a constant squeeze whatever the handle's width.
  Finger armature 0.2 kg: with 0.05 kg a pad that bounced off a bar for one step was thrown back by the full
  squeeze (dv = h F / (m + h D) ~ 1 m/s) and punched through it (3 of 10 generated cabinets at a 0.15 s close);
  at 0.2 kg no cabinet failed even with a 0.1 s close. Stiff finger limits (solimp 0.95-0.99) so closing on nothing
  reads an opening ~0 instead of the -3 cm a default soft limit gives under 40 N.
- Gravity: `gravcomp` 1 on every hand body (MJX 3.17 implements it: mjx/_src/passive.py), so the servos carry no
  weight and a released hand hovers; the object keeps gravity.
- Contacts: the finger boxes are the pads (their inner faces; friction 4 as the peers' hand and object, condim 3,
  box-box pairs: MJX's cheap SAT path), the palm a box with friction 1; solref 0.02 / solimp (0.95, 0.99): the pads
  sink ~0.7 mm a side into a handle at 40 N. Elliptic cone with impratio 10: MuJoCo's soft contacts creep under a
  pyramidal cone at impratio 1, and MJX has no noslip solver. No contact margin: MJX has none for meshes (real
  handles are hulls). Hand geoms are contype 2 / conaffinity 1: they touch the object (1/1) but not each other; the
  floor is set to contype 0 / conaffinity 0 (the object is fixed to the world and its parts are stopped by joint
  limits, so nothing needs the floor, and MJX pays for every possible geom pair). Hand geoms are in group 5,
  outside `scene.OBJECT_GROUPS`, so object renders skip them.
- Timestep 0.01 s, 2 substeps a control step (50 Hz), both presets (so native and MJX trials agree). Measured on
  10 generated cabinets' drawers plus the test drawer and door (native, grasp + 15 cm pull / 1.2 rad door): stable
  and >= 90 % of the pull at 0.005, 0.0075, 0.01, 0.0125 and 0.015; at 0.02 (1 substep) the pads pass through
  handles. 0.01 keeps a 1.5x margin for real CAD hulls. The cpu preset runs 20 Newton iterations, the gpu preset 6
  (/ 8 line search, as mujoco_playground's PandaOpenCabinet); both gave the same results on the 10 cabinets.
- MJX contact budget: MJX evaluates every possible hand-object pair each step and gives each its fixed contact slots
  (box-box: 8), all of them constraint rows in the solver: 3 hand boxes x 36 cabinet boxes = 432 slots. The MJCF
  numeric `max_contact_points` = 32 (native MuJoCo ignores it) keeps the 32 most penetrating: one batched MJX step
  (16 trials, 2-core CPU) 682 -> 59 ms, compile 157 -> 80 s, the 8 real contacts of a grasp kept. `max_geom_pairs`
  (a bounding-sphere cull before collision) is off: on that cabinet a cap of 16 kept the big carcass panels (large
  bounding spheres) and dropped the pad-handle pairs, so the hand grasped nothing.
- Touch: a touch sensor (normal contact force, N) on a box site 2 mm around each pad and the palm; their sum is
  `Observation.touch`, what a guarded move (`rollout.py`) stops on, as a real hand's fingertip or wrist sensing.
- `scene.sample_states` samples the hand's unlimited hinges over a full turn like any other joint: set the hand's
  entries with `rollout.initial_state(..., hand_qpos=primitives.start_qpos(...))`.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from gamma_jax.sim.scene import Scene, SpecExtra, build_scene

PREFIX = "gripper_"
HAND_GROUP = 5
HAND_CONTYPE, HAND_CONAFFINITY = 2, 1
TOUCH_SITES = ("touch_palm", "touch_left", "touch_right")
TOUCH_MARGIN = 0.002  # touch sites reach this far past the pads and palm (contact points lie on their surfaces)
SLIDE_AXES = ("x", "y", "z")
HINGE_AXES = ("a", "b", "c")  # about the wrist frame's z, y, x
REFERENCE_PITCH = math.pi / 4  # R_ref = Ry(45 deg): see the module docstring
# hand axes in the wrist frame: closing x_h -> y, y_h -> z, approach z_h -> x
HAND_AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
NU = 7  # [x, y, z, a, b, c, opening]


class GripperConfigError(ValueError):
    """A GripperConfig field with an unusable value; the message names the field."""


@dataclasses.dataclass(frozen=True)
class GripperConfig:
    """Hand geometry (m, kg), drive gains (N/m, N m/rad, N), contact and solver settings of the hand scene."""

    finger_travel: float = 0.04  # each finger's stroke: gap 0..2 x travel
    finger_length: float = 0.054
    finger_width: float = 0.02  # along the hand's y
    finger_thickness: float = 0.012  # along the closing axis
    tcp_depth: float = 0.045  # palm front face -> TCP along the approach (Franka: 0.1034 - 0.0584)
    palm_size: tuple[float, float, float] = (0.2, 0.063, 0.058)  # closing, y, approach extents
    hand_mass: float = 0.73
    finger_mass: float = 0.015
    pad_friction: float = 4.0
    palm_friction: float = 1.0
    condim: int = 3
    contact_timeconst: float = 0.02  # pad/palm/finger-limit solref time constant (s); MuJoCo clamps it to >= 2 dt
    contact_solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    kp_position: float = 1000.0
    kp_rotation: float = 50.0
    dampratio: float = 1.0
    max_force: float = 100.0
    max_torque: float = 10.0
    armature_rotation: float = 0.002  # hinge armature (kg m^2): keeps the rotational servos' frequency moderate
    finger_armature: float = 0.2  # finger slide armature (kg): slows the fingers so a squeeze cannot punch through
    finger_kp: float = 2000.0
    grip_force: float = 40.0
    cone: str = "elliptic"
    impratio: float = 10.0
    timestep: float = 0.01
    iterations: int = 10
    ls_iterations: int = 10
    control_substeps: int = 2  # physics steps per control step (50 Hz control at dt 0.01)
    max_contact_points: int = 32  # MJX only (native ignores it): keep the most penetrating contacts; -1 keeps all
    max_geom_pairs: int = -1  # MJX only: bounding-sphere cull of a collision function's pairs; -1 off (see above)

    def __post_init__(self):
        positive = ("finger_travel", "finger_length", "finger_width", "finger_thickness", "tcp_depth", "hand_mass",
                    "finger_mass", "pad_friction", "palm_friction", "kp_position", "kp_rotation", "max_force",
                    "max_torque", "finger_kp", "grip_force", "timestep", "contact_timeconst")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise GripperConfigError(f"GripperConfig.{name} must be a positive finite number, got {value!r}")
        for name in ("dampratio", "armature_rotation", "finger_armature"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise GripperConfigError(f"GripperConfig.{name} must be >= 0, got {value!r}")
        if len(self.palm_size) != 3 or not all(math.isfinite(s) and s > 0 for s in self.palm_size):
            raise GripperConfigError(f"GripperConfig.palm_size must be three positive numbers, got {self.palm_size!r}")
        if self.tcp_depth >= self.finger_length:
            raise GripperConfigError(f"GripperConfig.tcp_depth {self.tcp_depth} must be < finger_length "
                                     f"{self.finger_length} (the TCP lies between the fingertips)")
        if not (len(self.contact_solimp) == 3 and 0 < self.contact_solimp[0] <= self.contact_solimp[1] < 1
                and self.contact_solimp[2] > 0):
            raise GripperConfigError(f"GripperConfig.contact_solimp must be (dmin, dmax, width) with "
                                     f"0 < dmin <= dmax < 1, width > 0, got {self.contact_solimp!r}")
        if self.condim not in (1, 3, 4, 6):
            raise GripperConfigError(f"GripperConfig.condim must be 1, 3, 4 or 6, got {self.condim!r}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise GripperConfigError(f"GripperConfig.cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if not (math.isfinite(self.impratio) and self.impratio >= 1):
            raise GripperConfigError(f"GripperConfig.impratio must be >= 1, got {self.impratio!r}")
        for name in ("max_contact_points", "max_geom_pairs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value == 0 or value < -1:
                raise GripperConfigError(f"GripperConfig.{name} must be -1 (off) or a positive integer, got {value!r}")
        for name in ("iterations", "ls_iterations", "control_substeps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise GripperConfigError(f"GripperConfig.{name} must be a positive integer, got {value!r}")

    @property
    def max_opening(self) -> float:
        return 2 * self.finger_travel

    @property
    def closed_opening(self) -> float:
        """The opening target that closes the hand: below the stroke, so the servo squeezes at `grip_force`."""
        return -self.finger_travel

    @property
    def control_dt(self) -> float:
        return self.timestep * self.control_substeps

    @classmethod
    def cpu(cls) -> GripperConfig:
        """Native MuJoCo: the same timestep as MJX (so both engines agree), more solver iterations."""
        return cls(iterations=20, ls_iterations=20)

    @classmethod
    def gpu(cls) -> GripperConfig:
        """MJX: few Newton iterations (mujoco_playground's PandaOpenCabinet uses 5 / 8 at dt 0.005)."""
        return cls(iterations=6, ls_iterations=8)


def add_gripper(config: GripperConfig = GripperConfig()) -> SpecExtra:
    """A SpecExtra adding the hand (bodies, joints, actuators, tendon, sensors) and the hand-scene options."""

    def extra(spec: mujoco.MjSpec) -> None:
        object_joints = [j.name for j in spec.joints]
        _set_options(spec, config)
        floor = spec.geom("floor")
        if floor is not None:
            floor.contype, floor.conaffinity = 0, 0
        _add_hand(spec, config)
        for name in ("max_contact_points", "max_geom_pairs"):  # read by MJX's collision driver
            if getattr(config, name) > 0:
                spec.add_numeric(name=name, data=[float(getattr(config, name))])
        for name in object_joints:
            spec.add_sensor(name=f"{PREFIX}obs_{name}", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                            objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=name)

    return extra


def _set_options(spec: mujoco.MjSpec, config: GripperConfig) -> None:
    spec.compiler.degree = False
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if config.cone == "elliptic"
                        else mujoco.mjtCone.mjCONE_PYRAMIDAL)
    spec.option.impratio = config.impratio
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = config.iterations
    spec.option.ls_iterations = config.ls_iterations


@functools.lru_cache(maxsize=16)
def joint_damping(c: GripperConfig) -> tuple[float, ...]:
    """Damping (N s/m, N m s/rad) of the 8 hand joints [x, y, z, a, b, c, left, right]: `dampratio` x critical for
    each servo's stiffness (a finger feels 2 finger_kp through the tendon) and the joint's reflected inertia at the
    rest pose (the hand compiled on its own)."""
    spec = mujoco.MjSpec()
    _add_hand(spec, c, damping=(0.0,) * 8)
    inertia = spec.compile().dof_M0  # diagonal of the mass matrix at qpos0, armature included
    stiffness = np.array([c.kp_position] * 3 + [c.kp_rotation] * 3 + [2 * c.finger_kp] * 2)
    return tuple(float(v) for v in 2 * c.dampratio * np.sqrt(stiffness * inertia))


def _add_hand(spec: mujoco.MjSpec, c: GripperConfig, damping: tuple[float, ...] | None = None) -> None:
    damping = joint_damping(c) if damping is None else damping
    frames = dict(gravcomp=1.0, mass=1e-3, inertia=[1e-7] * 3, explicitinertial=True)  # joint frames, no geometry
    mount = spec.worldbody.add_body(name=f"{PREFIX}mount", **frames)
    for k, (axis, name) in enumerate(zip(np.eye(3), SLIDE_AXES)):
        mount.add_joint(name=f"{PREFIX}{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, damping=damping[k],
                        limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    wrist = mount.add_body(name=f"{PREFIX}wrist", quat=_quat(_rot_y(REFERENCE_PITCH)), **frames)
    for k, (axis, name) in enumerate(zip(np.eye(3)[::-1], HINGE_AXES)):  # z, y, x
        wrist.add_joint(name=f"{PREFIX}{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, damping=damping[3 + k],
                        armature=c.armature_rotation, limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    hand = wrist.add_body(name=f"{PREFIX}hand", quat=_quat(HAND_AXES), gravcomp=1.0)
    palm = np.asarray(c.palm_size, np.float64)
    common = dict(group=HAND_GROUP, contype=HAND_CONTYPE, conaffinity=HAND_CONAFFINITY, condim=c.condim,
                  solref=[c.contact_timeconst, 1.0], solimp=list(c.contact_solimp) + [0.5, 2.0])
    hand.add_geom(name=f"{PREFIX}palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=palm / 2,
                  pos=[0, 0, -c.tcp_depth - palm[2] / 2], mass=c.hand_mass, rgba=[0.9, 0.9, 0.9, 1],
                  friction=[c.palm_friction, 0.005, 0.0001], **common)
    hand.add_site(name=f"{PREFIX}tcp", size=[0.005, 0, 0], group=HAND_GROUP)
    box, margin = mujoco.mjtGeom.mjGEOM_BOX, TOUCH_MARGIN
    hand.add_site(name=f"{PREFIX}touch_palm", type=box, size=palm / 2 + margin, pos=[0, 0, -c.tcp_depth - palm[2] / 2],
                  group=HAND_GROUP)
    half = np.array([c.finger_thickness, c.finger_width, c.finger_length]) / 2
    for k, (side, sign) in enumerate((("left", 1.0), ("right", -1.0))):
        finger = hand.add_body(name=f"{PREFIX}finger_{side}", gravcomp=1.0)
        finger.add_joint(name=f"{PREFIX}finger_{side}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[sign, 0, 0],
                         range=[0.0, c.finger_travel], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                         armature=c.finger_armature, damping=damping[6 + k], solimp_limit=[0.95, 0.99, 0.001, 0.5, 2],
                         solref_limit=[c.contact_timeconst, 1.0])
        finger.add_geom(name=f"{PREFIX}pad_{side}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                        pos=[sign * half[0], 0, c.finger_length / 2 - c.tcp_depth], mass=c.finger_mass,
                        rgba=[0.2, 0.2, 0.2, 1], friction=[c.pad_friction, 0.02, 0.001], **common)
        finger.add_site(name=f"{PREFIX}touch_{side}", type=box, size=half + margin,
                        pos=[sign * half[0], 0, c.finger_length / 2 - c.tcp_depth], group=HAND_GROUP)
    spec.add_equality(name=f"{PREFIX}mimic", type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                      name1=f"{PREFIX}finger_left", name2=f"{PREFIX}finger_right",
                      data=[0, 1, 0, 0, 0] + [0] * 7)
    tendon = spec.add_tendon(name=f"{PREFIX}opening")
    tendon.wrap_joint(f"{PREFIX}finger_left", 1.0)
    tendon.wrap_joint(f"{PREFIX}finger_right", 1.0)

    for name, kp, limit in ([(n, c.kp_position, c.max_force) for n in SLIDE_AXES]
                            + [(n, c.kp_rotation, c.max_torque) for n in HINGE_AXES]):
        act = spec.add_actuator(name=f"{PREFIX}{name}", target=f"{PREFIX}{name}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp)  # damping is the joint's (see joint_damping)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-limit, limit]
    fingers = spec.add_actuator(name=f"{PREFIX}opening", target=f"{PREFIX}opening",
                                trntype=mujoco.mjtTrn.mjTRN_TENDON)
    fingers.set_to_position(kp=c.finger_kp)
    fingers.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    fingers.ctrlrange = [-c.finger_travel, c.max_opening]  # below 0: squeeze at the force cap
    fingers.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    fingers.forcerange = [-c.grip_force, c.grip_force]

    site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name=f"{PREFIX}tcp_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=site,
                    objname=f"{PREFIX}tcp")
    spec.add_sensor(name=f"{PREFIX}tcp_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=site,
                    objname=f"{PREFIX}tcp")
    spec.add_sensor(name=f"{PREFIX}opening", type=mujoco.mjtSensor.mjSENS_TENDONPOS,
                    objtype=mujoco.mjtObj.mjOBJ_TENDON, objname=f"{PREFIX}opening")
    for name in TOUCH_SITES:
        spec.add_sensor(name=f"{PREFIX}{name}", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=site,
                        objname=f"{PREFIX}{name}")


@dataclasses.dataclass(frozen=True)
class GripperScene:
    """A scene with the hand, and where the hand and the observations live in its qpos, ctrl and sensordata."""

    scene: Scene
    config: GripperConfig
    hand_qpos: np.ndarray  # (8,) qpos addresses: x, y, z, a, b, c, finger_left, finger_right
    hand_dof: np.ndarray  # (8,) dof addresses, same order
    actuators: np.ndarray  # (7,) actuator ids of ctrl = [x, y, z, a, b, c, opening]
    tcp_pos: slice  # sensordata slices
    tcp_quat: slice
    opening: int
    touch: np.ndarray  # (3,) sensordata index of each touch sensor (palm, left pad, right pad)
    part_values: np.ndarray  # (K,) sensordata index of each movable part's joint value (scene.part_links order)

    @property
    def model(self) -> mujoco.MjModel:
        return self.scene.model


def build_gripper_scene(xml_path, config: GripperConfig = GripperConfig(), *, extras=()) -> GripperScene:
    """`build_scene` with the hand added, and the hand's qpos/ctrl/sensor layout indexed."""
    scene = build_scene(xml_path, extras=[*extras, add_gripper(config)])
    model = scene.model

    def obj_id(kind, name):
        index = mujoco.mj_name2id(model, kind, f"{PREFIX}{name}")
        if index < 0:
            raise ValueError(f"{xml_path}: the gripper's {name!r} is missing from the model")
        return index

    joints = [obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in (*SLIDE_AXES, *HINGE_AXES, "finger_left",
                                                                 "finger_right")]
    actuators = np.array([obj_id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in (*SLIDE_AXES, *HINGE_AXES, "opening")])
    if model.nu != NU or not np.array_equal(actuators, np.arange(NU)):
        raise ValueError(f"{xml_path}: the scene has other actuators ({model.nu}); the hand's ctrl must be all 7")

    def sensor(name):
        index = obj_id(mujoco.mjtObj.mjOBJ_SENSOR, name)
        return int(model.sensor_adr[index]), int(model.sensor_dim[index])

    (pos, _), (quat, _), (opening, _) = sensor("tcp_pos"), sensor("tcp_quat"), sensor("opening")
    part_values = []
    for joint in scene.part_joints:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(joint))
        part_values.append(sensor(f"obs_{name}")[0])
    return GripperScene(
        scene=scene, config=config, hand_qpos=model.jnt_qposadr[joints].astype(np.int32),
        hand_dof=model.jnt_dofadr[joints].astype(np.int32), actuators=actuators.astype(np.int32),
        tcp_pos=slice(pos, pos + 3), tcp_quat=slice(quat, quat + 4), opening=opening,
        touch=np.array([sensor(name)[0] for name in TOUCH_SITES], np.int32),
        part_values=np.asarray(part_values, np.int32))


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).reshape(-1))
    return quat


def hand_rotation(angles):
    """(..., 3) hinge angles [a, b, c] -> (..., 3, 3) world rotation of the hand, columns [closing, y, approach]."""
    import jax.numpy as jnp

    angles = jnp.asarray(angles)
    a, b, c = angles[..., 0], angles[..., 1], angles[..., 2]
    chain = _rz(a) @ _ry(b) @ _rx(c)
    return jnp.asarray(_rot_y(REFERENCE_PITCH)) @ chain @ jnp.asarray(HAND_AXES)


def hand_angles(rotation):
    """(..., 3, 3) hand rotation (columns [closing, y, approach]) -> (..., 3) hinge angles in (-pi, pi]."""
    import jax.numpy as jnp

    m = jnp.asarray(_rot_y(REFERENCE_PITCH)).T @ jnp.asarray(rotation) @ jnp.asarray(HAND_AXES).T
    a = jnp.arctan2(m[..., 1, 0], m[..., 0, 0])
    b = jnp.arctan2(-m[..., 2, 0], jnp.hypot(m[..., 0, 0], m[..., 1, 0]))
    c = jnp.arctan2(m[..., 2, 1], m[..., 2, 2])
    return jnp.stack([a, b, c], axis=-1)


def _axis_rotation(angle, i: int, j: int):
    import jax.numpy as jnp

    cos, sin = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(angle), jnp.zeros_like(angle)
    rows = [[one, zero, zero], [zero, one, zero], [zero, zero, one]]
    rows[i][i], rows[i][j], rows[j][i], rows[j][j] = cos, -sin, sin, cos
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def _rx(angle):
    return _axis_rotation(angle, 1, 2)


def _ry(angle):
    return _axis_rotation(angle, 2, 0)


def _rz(angle):
    return _axis_rotation(angle, 0, 1)
