"""The lift test: execute a grasp with the UR10e and Shadow Hand in physics, and judge it.

Protocol (DESIGN.md section 4, after DexGraspBench's tabletop test plus a hold; docs/lift_test.md has the
settings and the measurements behind them). One controller for every grasp (:mod:`naf_bench.lift.controller`):

1. pre-shape ``q_pre``: every finger joint of the grasp opened ``open_fraction`` of the way to flat;
2. IK for the grasp pose of the hand root (palm), checked clear of the table with the grasp's joints. A palm,
   forearm or arm link (not a finger link) more than ``penetration_limit_m`` inside an object or the table there,
   fingers in the pre-shape, is ``penetration`` (fingertips are not judged: closing resolves them; a pose the IK
   refuses for a collision is re-solved without the check to measure this); otherwise an IK failure is
   ``unreachable``;
3. IK for the pre-grasp (``pregrasp_offset_m`` back along the palm's +y, the approach axis; pre-shape) and the
   lift pose (grasp joints);
4. approach: the arm moves from the pre-grasp to the grasp (joint targets interpolated; a 10 cm move at a fixed
   orientation), fingers in the pre-shape; the target's tilt and shift over it are measured;
5. close and squeeze each finger to contact (:class:`~naf_bench.lift.controller.FingerCloser`), lift the palm
   ``lift_height_m`` straight up (IK), hold ``hold_time_s``; from the close on every finger servo's error is
   bounded by ``grip_max_error_rad``.

Success (all measured in physics, with :mod:`naf_bench.lift.measure`, as the gym env measures):

- lift: the target ends at least ``success_height_m`` above its rest height,
  touches the hand and not the table, and moves less than ``max_drift_m``
  relative to the palm during the hold;
- semantic: most hand-target contacts (counted over the squeeze and the hold)
  lie on the demo's target parts; a contact's part is that of the nearest
  labelled face of the object's surface;
- trial success = lift and semantic.

Outcomes: success, slipped, dropped, knocked_over (not lifted, and the approach tipped the target more than
``knocked_tilt_deg`` or moved it more than ``knocked_shift_m`` before the fingers closed), missed, wrong_part,
launched (not lifted, and the target was flung: it rose more than ``launch_margin_m`` above the lift height, or ended
more than that below the table top), unreachable, penetration, sim_error (a physics blow-up is an outcome, never a
crash).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import mujoco
import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.hand.constants import HAND_JOINTS, PREFIX
from naf_bench.lift import controller, measure
from naf_bench.lift.config import LiftConfig
from naf_bench.objects.parts import PART_NAMES
from naf_bench.robot.arm_ik import ArmIK
from naf_bench.robot.config import RobotConfig
from naf_bench.robot.model import ARM_JOINTS, ARM_PREFIX, RobotIndex, hand_ctrl_from_joints, robot_attacher
from naf_bench.scene.world import Scene, SimulationError, build_world

OUTCOMES = ("success", "slipped", "dropped", "knocked_over", "missed", "wrong_part", "launched", "unreachable", "penetration",
            "sim_error")
"""Every outcome a trial can end in."""


@dataclass(frozen=True)
class Grasp:
    """A hand pose: the hand root (palm) in the world and the 22 finger joints (order HAND_JOINTS)."""

    position: np.ndarray
    """Palm position in the world frame (m)."""
    rotation: np.ndarray
    """Palm orientation, 3x3 rotation matrix (palm axes in the world frame)."""
    joints: np.ndarray
    """22 finger joint angles (rad), order :data:`naf_bench.hand.constants.HAND_JOINTS`."""

    def __post_init__(self):
        for name, shape in (("position", (3,)), ("rotation", (3, 3)), ("joints", (len(HAND_JOINTS),))):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise NafBenchError(f"grasp {name} must be {shape} finite numbers, got shape {value.shape}")
            object.__setattr__(self, name, value)
        r = self.rotation
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-5 or np.linalg.det(r) < 0:
            raise NafBenchError("grasp rotation is not a rotation matrix")

    def to_dict(self) -> dict:
        return {"position": self.position.tolist(), "rotation": self.rotation.tolist(), "joints": self.joints.tolist(),
                "joint_names": list(HAND_JOINTS)}

    @staticmethod
    def from_dict(data: dict) -> "Grasp":
        try:
            return Grasp(np.asarray(data["position"]), np.asarray(data["rotation"]), np.asarray(data["joints"]))
        except KeyError as exc:
            raise NafBenchError(f"grasp is missing field {exc.args[0]!r} (needs position, rotation, joints)") from None

    def pregrasp_position(self, offset_m: float) -> np.ndarray:
        """Palm position ``offset_m`` back along the approach axis (palm +y, away from the palm normal)."""
        return self.position + offset_m * self.rotation[:, 1]


@dataclass
class LiftResult:
    """What one lift test measured. ``to_dict`` gives the record's JSON form."""

    outcome: str
    lift_success: bool = False
    semantic_success: bool = False
    success: bool = False
    reason: str = ""
    measures: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def _reach_reasons(at_grasp, at_pre, at_lift) -> dict[str, str]:
    return {"grasp": at_grasp.reason or "ok",
            "pregrasp": (at_pre.reason or "ok") if at_pre is not None else "not tried",
            "lift": (at_lift.reason or "ok") if at_lift is not None else "not tried"}


def reachable(reasons: dict[str, str]) -> bool:
    """True if every pose of :meth:`LiftTest.reachability` is reachable."""
    return all(v == "ok" for v in reasons.values())


class LiftTest:
    """Executes grasps in one scene. The scene's objects start at their (settled) poses.

    ``target`` is the object to lift; ``target_parts`` the demo's part labels a
    grasp must touch.
    """

    def __init__(self, scene: Scene, target: str, target_parts, cfg: BenchConfig, robot_cfg: RobotConfig | None = None,
                 lift_cfg: LiftConfig | None = None):
        self.scene = scene
        self.cfg = cfg
        self.robot_cfg = robot_cfg if robot_cfg is not None else cfg.robot
        self.lift_cfg = lift_cfg if lift_cfg is not None else cfg.lift
        try:
            self.target_index = scene.object_index(target)
        except KeyError:
            names = ", ".join(p.model.name for p in scene.objects)
            raise NafBenchError(f"scene {scene.name!r} has no object {target!r}; objects: {names}") from None
        self.target = target
        self.target_parts = tuple(target_parts)
        self.target_part_ids = measure.part_ids(self.target_parts, "target parts")
        self.world = build_world(scene, cfg.world, cfg.camera, robot=robot_attacher(self.robot_cfg))
        self.index = RobotIndex.from_model(self.world.model)
        self.ik = ArmIK(self.world.model, self.robot_cfg)
        self._ik_ignoring_collisions: ArmIK | None = None
        m = self.world.model
        self._sensor = measure.ContactSensor(self.world)
        self._finger_geom = controller.finger_of_geom(m)
        self._robot_geom = measure.robot_geom_mask(m, (PREFIX, ARM_PREFIX))
        self._palm_and_arm_geom = self._robot_geom & (self._finger_geom < 0)
        self._joint_ranges = m.jnt_range[[m.joint(j).id for j in HAND_JOINTS]].copy()
        self._free_objects = [p.model.name for p in scene.objects if not p.fixed]
        self._body_of_object = {p.model.name: m.body(p.model.name).id for p in scene.objects}
        self._parts = measure.PartLookup(scene.objects[self.target_index - 1].model)
        self._initial_qpos = self.world.data.qpos.copy()

    # -- helpers -----------------------------------------------------------------

    def _reset(self, arm_qpos: np.ndarray, hand_qpos: np.ndarray) -> None:
        d = self.world.data
        mujoco.mj_resetData(self.world.model, d)
        d.qpos[:] = self._initial_qpos
        self.index.set_joints(d, arm_qpos=arm_qpos, hand_qpos=hand_qpos)
        self.index.set_targets(d, arm_qpos=arm_qpos, hand_qpos=hand_qpos)
        mujoco.mj_forward(self.world.model, d)

    def _object_pos(self, name: str) -> np.ndarray:
        return self.world.data.xpos[self._body_of_object[name]].copy()

    def _run(self, duration_s: float, arm_from, arm_to, hand, sampler, grip_limit: float | None = None, each_step=None) -> None:
        """Interpolate the arm targets over ``duration_s``, stepping physics; ``hand`` gives the finger targets (22
        joints, rad): an array held for the whole phase, or ``hand(t)`` ``t`` s into the phase; ``each_step(t)`` runs
        after every step, ``sampler`` every sample period.

        A held hand pose is converted to actuator targets once a phase (:meth:`RobotIndex.set_hand_ctrl`), and the
        physics is checked for divergence once a sample period and at the end of the phase, not after every step:
        Python around ``mj_step`` was about a third of the lift test's time. MuJoCo's warnings persist until the
        next reset, so a blow-up is still caught, in the same phase."""
        m, d = self.world.model, self.world.data
        dt = m.opt.timestep
        steps = max(1, int(round(duration_s / dt)))
        every = max(1, int(round(self.lift_cfg.sample_period_s / dt)))
        arm_ids = self.index.arm_actuator_ids
        fixed = None if callable(hand) else hand_ctrl_from_joints(np.asarray(hand, dtype=np.float64))
        arm_from, arm_to = np.asarray(arm_from, dtype=np.float64), np.asarray(arm_to, dtype=np.float64)
        for k in range(1, steps + 1):
            a = k / steps
            s = 0.5 - 0.5 * np.cos(np.pi * a)  # smooth start and stop
            d.ctrl[arm_ids] = (1 - s) * arm_from + s * arm_to
            self.index.set_hand_ctrl(d, fixed if fixed is not None else hand_ctrl_from_joints(hand((k - 1) * dt)), grip_limit)
            mujoco.mj_step(m, d)
            if each_step is not None:
                each_step(k * dt)
            if k % every == 0 or k == steps:
                self.world.check()
                sampler()

    def _palm_penetration(self, arm_qpos: np.ndarray, q_pre: np.ndarray) -> tuple[float, str]:
        """Deepest palm, forearm or arm-link penetration of an object or the table, robot placed kinematically."""
        self._reset(arm_qpos, q_pre)
        return self._sensor.deepest_penetration(self._palm_and_arm_geom)

    # -- the protocol ----------------------------------------------------------------

    def _solve_poses(self, grasp: Grasp):
        """IK for the grasp, pre-grasp and lift poses, each tried only if the one before is reachable; the robot's
        clearance from the table is checked with the grasp's joints, at the pre-grasp with the pre-shape."""
        lc = self.lift_cfg
        q_pre = controller.preshape(grasp.joints, lc.open_fraction)
        at_grasp = self.ik.solve(grasp.position, grasp.rotation, grasp.joints)
        pre_pos = grasp.pregrasp_position(lc.pregrasp_offset_m)
        at_pre = self.ik.solve(pre_pos, grasp.rotation, q_pre) if at_grasp.ok else None
        lift_pos = grasp.position + np.array([0.0, 0.0, lc.lift_height_m])
        at_lift = self.ik.solve(lift_pos, grasp.rotation, grasp.joints) if at_pre is not None and at_pre.ok else None
        return at_grasp, at_pre, at_lift

    def reachability(self, grasp: Grasp) -> dict[str, str]:
        """Whether the arm reaches the grasp, pre-grasp and lift poses of ``grasp`` without touching the table, floor
        or pedestal: {"grasp"|"pregrasp"|"lift": "ok" | why not | "not tried"}. Uses no object geometry."""
        return _reach_reasons(*self._solve_poses(grasp))

    def _blocked_pose_penetration(self, grasp: Grasp, q_pre: np.ndarray) -> tuple[float, str] | None:
        """For a grasp pose the IK rejected: the palm/arm penetration at the pose solved without collision checks
        (None if the arm cannot reach it even so)."""
        if self._ik_ignoring_collisions is None:
            self._ik_ignoring_collisions = ArmIK(self.world.model, replace(self.robot_cfg, ik_clearance_m=-1.0))
        free = self._ik_ignoring_collisions.solve(grasp.position, grasp.rotation, grasp.joints)
        return self._palm_penetration(free.arm_qpos, q_pre) if free.ok else None

    def run(self, grasp: Grasp, recording=None) -> LiftResult:
        """Execute ``grasp``; never raises for physics failures (they become ``sim_error``)."""
        t_start = time.perf_counter()
        lc = self.lift_cfg
        timings: dict[str, float] = {}
        measures: dict = {"physics": self.physics_settings()}

        t0 = time.perf_counter()
        at_grasp, at_pre, at_lift = self._solve_poses(grasp)
        closer = controller.FingerCloser(grasp.joints, self._joint_ranges, lc)
        q_pre = closer.start
        measures["reachability"] = _reach_reasons(at_grasp, at_pre, at_lift)
        pen = self._palm_penetration(at_grasp.arm_qpos, q_pre) if at_grasp.ok else self._blocked_pose_penetration(grasp, q_pre)
        timings["ik"] = time.perf_counter() - t0
        if pen is not None:
            measures["penetration_m"], measures["penetration_geom"] = pen
            if pen[0] > lc.penetration_limit_m:
                return self._finish("penetration", f"palm or arm inside {pen[1]} by {pen[0] * 1000:.1f} mm at the grasp pose",
                                    measures, timings, t_start)
        if not at_grasp.ok:
            return self._finish("unreachable", f"grasp pose: {at_grasp.reason}", measures, timings, t_start)
        self._reset(at_grasp.arm_qpos, grasp.joints)  # the old pre-check's quantity, recorded, not judged
        measures["closed_hand_penetration_m"] = self._sensor.deepest_penetration()[0]
        if not at_pre.ok:
            return self._finish("unreachable", f"pre-grasp pose: {at_pre.reason}", measures, timings, t_start)
        if not at_lift.ok:
            return self._finish("unreachable", f"lift pose: {at_lift.reason}", measures, timings, t_start)

        t0 = time.perf_counter()
        c0 = time.thread_time()  # CPU time of this thread: the speed measure a shared machine does not blur
        self._reset(at_pre.arm_qpos, q_pre)
        d = self.world.data
        measures["pregrasp_penetration_m"] = self._sensor.deepest_penetration(self._robot_geom)[0]  # recorded, not judged
        rest = {name: self._object_pos(name) for name in self._free_objects}
        target_body = self._body_of_object[self.target]
        target_start = (d.xmat[target_body].reshape(3, 3).copy(), d.xipos[target_body].copy())
        target_dof = self.world.model.body_dofadr[target_body]
        phase = {"name": "approach"}
        touched: set[int] = set()
        part_counts = np.zeros(len(PART_NAMES), dtype=np.int64)
        hold_rel: list[np.ndarray] = []
        peak = {"rise": 0.0, "speed": 0.0, "approach_touch": False}
        palm = self.index.hand_root_body_id
        joint_ids = [self.world.model.joint(n).id for n in ARM_JOINTS + HAND_JOINTS]
        joint_adr = self.world.model.jnt_qposadr[joint_ids]
        if recording is not None:  # every link's pose, the scene's geometry, the contacts' force directions
            recording.attach(self.world, self.target)

        def sampler() -> None:
            contacts = self._sensor.contacts()
            touched.update(contacts.in_hand)
            points, forces = contacts.of_object(self.target_index)
            parts = self._parts.of_world_points(d, target_body, points)
            if phase["name"] in ("squeeze", "hold"):
                np.add.at(part_counts, parts, 1)
            if phase["name"] == "approach" and len(points):
                peak["approach_touch"] = True
            peak["rise"] = max(peak["rise"], float(d.xpos[target_body][2] - rest[self.target][2]))
            if target_dof >= 0:
                peak["speed"] = max(peak["speed"], float(np.linalg.norm(d.qvel[target_dof:target_dof + 3])))
            if phase["name"] == "hold":
                hold_rel.append(measure.in_body_frame(d, palm, d.xpos[target_body]))
            if recording is not None:
                poses = {name: (d.xpos[self._body_of_object[name]], d.xquat[self._body_of_object[name]]) for name in self._free_objects}
                poses["palm"] = (d.xpos[palm], d.xquat[palm])
                recording.sample(d.time, d.qpos[joint_adr], poses, points, [PART_NAMES[i] for i in parts], forces)

        def disturbance(prefix: str) -> None:
            tilt, shift = measure.tilt_and_shift(*target_start, d.xmat[target_body].reshape(3, 3), d.xipos[target_body])
            measures[prefix + "_tilt_deg"], measures[prefix + "_shift_m"] = tilt, shift

        def feel(t: float) -> None:
            touching = controller.fingers_touching(d, self._finger_geom, self._sensor.object_of_geom, self.target_index)
            if touching.any():
                closer.touch(touching, self.index.hand_qpos(d), t)

        grip = lc.grip_max_error_rad
        try:
            self._run(lc.approach_time_s, at_pre.arm_qpos, at_grasp.arm_qpos, q_pre, sampler)
            disturbance("approach")
            phase["name"] = "close"
            self._run(lc.close_time_s, at_grasp.arm_qpos, at_grasp.arm_qpos, closer.targets, sampler, grip, feel)
            phase["name"] = "squeeze"
            t_close = lc.close_time_s
            self._run(lc.squeeze_time_s, at_grasp.arm_qpos, at_grasp.arm_qpos, lambda t: closer.targets(t_close + t), sampler,
                      grip, lambda t: feel(t_close + t))
            disturbance("closed")
            measures.update(closer.summary(self.index.hand_qpos(d)))
            final = closer.targets(t_close + lc.squeeze_time_s)
            phase["name"] = "lift"
            self._run(lc.lift_time_s, at_grasp.arm_qpos, at_lift.arm_qpos, final, sampler, grip)
            phase["name"] = "hold"
            self._run(lc.hold_time_s, at_lift.arm_qpos, at_lift.arm_qpos, final, sampler, grip)
        except (SimulationError, mujoco.FatalError) as exc:
            timings["physics"], timings["physics_cpu"] = time.perf_counter() - t0, time.thread_time() - c0
            measures["simulated_s"] = float(d.time)
            return self._finish("sim_error", f"{phase['name']}: {exc}", measures, timings, t_start)
        timings["physics"], timings["physics_cpu"] = time.perf_counter() - t0, time.thread_time() - c0
        measures["simulated_s"] = float(d.time)
        measures["approach_hand_touched_target"] = peak["approach_touch"]
        measures["max_target_speed_m_s"] = peak["speed"]
        return self._judge(rest, touched, part_counts, hold_rel, peak["rise"], measures, timings, t_start)

    def _judge(self, rest, touched, part_counts, hold_rel, peak_rise, measures, timings, t_start) -> LiftResult:
        lc = self.lift_cfg
        contacts = self._sensor.contacts()
        in_hand, on_table = contacts.in_hand, contacts.on_table
        rises = {name: float(self._object_pos(name)[2] - rest[name][2]) for name in self._free_objects}
        drift = float(np.max(np.linalg.norm(np.array(hold_rel) - hold_rel[0], axis=1))) if hold_rel else float("inf")
        target_rise = rises[self.target]
        lifted = (target_rise >= lc.success_height_m and self.target_index in in_hand
                  and self.target_index not in on_table and drift < lc.max_drift_m)
        on_target_part, total, semantic = measure.majority_on_parts(part_counts, self.target_part_ids)
        knocked = measures["approach_tilt_deg"] > lc.knocked_tilt_deg or measures["approach_shift_m"] > lc.knocked_shift_m
        measures.update({
            "height_gain_m": target_rise,
            "peak_height_gain_m": peak_rise,
            "hold_drift_m": drift,
            "target_in_hand": self.target_index in in_hand,
            "target_on_table": self.target_index in on_table,
            "knocked_before_close": bool(knocked),
            "contacts_by_part": measure.counts_by_part(part_counts),
            "contacts_on_target_parts": on_target_part,
            "contacts_total": total,
            "touched_objects": sorted(self.scene.objects[o - 1].model.name for o in touched),
            "height_gain_by_object_m": rises,
        })
        other_lifted = [n for n in self._free_objects if n != self.target and rises[n] >= lc.success_height_m
                        and self.scene.object_index(n) in in_hand]
        if lifted and semantic:
            outcome, reason = "success", ""
        elif lifted:
            outcome, reason = "wrong_part", f"lifted, but {on_target_part} of {total} contacts on {', '.join(self.target_parts)}"
        elif other_lifted:
            outcome, reason = "wrong_part", f"lifted {', '.join(other_lifted)} instead of {self.target}"
        elif knocked:
            outcome, reason = "knocked_over", (f"the approach tipped the target {measures['approach_tilt_deg']:.0f} deg and moved it "
                                               f"{measures['approach_shift_m'] * 100:.1f} cm before the fingers closed")
        elif not touched:
            outcome, reason = "missed", "the hand never touched an object"
        elif self.target_index not in touched:
            outcome, reason = "wrong_part", f"touched {', '.join(measures['touched_objects'])}, never {self.target}"
        elif peak_rise > lc.lift_height_m + lc.launch_margin_m or target_rise < -lc.launch_margin_m:
            outcome, reason = "launched", (f"the target was flung: peak rise {peak_rise * 100:.0f} cm (the hand rose "
                                           f"{lc.lift_height_m * 100:.0f} cm), final {target_rise * 100:.0f} cm")
        elif self.target_index in in_hand and target_rise > 0.02:
            outcome, reason = "slipped", f"rose {target_rise * 100:.1f} cm, drifted {drift * 100:.1f} cm in the hand"
        else:
            outcome, reason = "dropped", f"peak rise {peak_rise * 100:.1f} cm, final {target_rise * 100:.1f} cm, not held"
        result = self._finish(outcome, reason, measures, timings, t_start)
        result.lift_success, result.semantic_success, result.success = bool(lifted), bool(semantic), outcome == "success"
        return result

    def _finish(self, outcome, reason, measures, timings, t_start) -> LiftResult:
        timings["total"] = time.perf_counter() - t_start
        return LiftResult(outcome=outcome, reason=reason, measures=measures, timings_s=timings)

    def pose_kinematically(self, grasp: Grasp) -> bool:
        """Put the robot at ``grasp`` without dynamics (for pictures); False if the pose is unreachable."""
        ik = self.ik.solve(grasp.position, grasp.rotation, grasp.joints)
        if not ik.ok:
            return False
        self._reset(ik.arm_qpos, grasp.joints)
        return True

    def physics_settings(self) -> dict:
        """The physics settings in force, for the trial record."""
        opt = self.world.model.opt
        return {
            "mujoco": mujoco.__version__,
            "timestep_s": float(opt.timestep),
            "noslip_iterations": int(opt.noslip_iterations),
            "cone": "elliptic" if opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal",
            "iterations": int(opt.iterations),
            "impratio": float(opt.impratio),
            "hand_kp_scale": float(self.robot_cfg.hand_kp_scale),
            "hand_forcerange_scale": float(self.robot_cfg.hand_forcerange_scale),
            "controller": asdict(self.lift_cfg),
        }
