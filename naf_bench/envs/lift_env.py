"""A Gymnasium environment over the lift test's scene and robot: ``NafBench/Lift-v0``.

``import naf_bench.envs.lift_env`` registers the id, then
``gymnasium.make("NafBench/Lift-v0", task="primitives")`` builds a
:class:`LiftEnv`. It is the same world the lift test (:mod:`naf_bench.lift.protocol`)
runs: the task's table scene, the UR10e with the Shadow Hand, the same physics
settings and the same success terms, but the policy drives the joints.

Episode:

- ``reset(seed=s)`` samples the task's scene from the numpy stream
  :func:`naf_bench.scene.tasks.scene_for` (the scene the
  sensors and the demos use, so ``seed`` = a demo's seed gives the demo's
  scene), builds the world with the robot, puts the arm at
  :data:`~naf_bench.robot.arm_ik.HOME_ARM_QPOS` (palm 35 cm above the table,
  fingers down) with a flat open hand, and lets everything settle for
  ``settle_s`` with the robot holding still. ``reset()`` without a seed draws
  the scene seed from the env's ``np_random``. ``options`` may give
  ``arm_qpos`` (6, rad) and/or ``hand_qpos`` (22, rad) to start elsewhere
  (not collision-checked).
- action: ``Box(-1, 1, (28,), float32)``, normalised joint *targets*: the six
  arm joints (order :data:`~naf_bench.robot.model.ARM_JOINTS`), then the 22
  hand joints (order :data:`~naf_bench.hand.constants.HAND_JOINTS`); -1 and 1
  are each joint's lower and upper limit, linearly in between (values outside
  [-1, 1] are clipped). The 22 hand targets become the 18 finger actuators'
  targets through :func:`~naf_bench.robot.model.hand_ctrl_from_joints`.
  :meth:`LiftEnv.action_from_targets` / :meth:`LiftEnv.targets_from_action`
  convert from and to radians.
- step: holds the targets for ``control_dt_s`` of physics (an integer number
  of ``world.timestep_s`` steps), then measures.
- observation: ``Box((48,), float64)``: arm qpos (6, rad), hand qpos (22,
  rad), palm (hand root body) position (3, m) and quaternion (4, w x y z),
  target object position (3, m) and quaternion (4), target object velocity
  (6: linear m/s then angular rad/s, both world frame). Values are clipped to
  the space's finite bounds (joint limits widened by pi, positions +-10 m,
  velocities +-100), which a sane state never reaches.
- reward: ``clip(height_gain_m / success_height_m, 0, 1)`` while the hand
  touches the target, else 0. It is a shaping aid only: the benchmark's
  success is the info terms below, never the reward.
- terminated: lift success held for ``success_hold_s`` in a row, or a physics
  blow-up (``info["sim_error"]``; the observation is then the last finite
  one, and stepping further keeps returning it). truncated: ``episode_s``
  reached.

``info`` (every reset and step), measured as the lift test measures (both use :mod:`naf_bench.lift.measure`):

- ``height_gain_m``: target height above its settled rest height (m);
- ``target_in_hand``: a hand geom touches the target now;
- ``target_on_table``: the target touches the table now;
- ``lift_success``: height gain >= ``lift.success_height_m``, in hand, not on
  the table (instantaneous; the lift test's drift bound is reported as
  ``hold_drift_m``, the target's palm-relative motion since the success run began);
- ``lift_held_s``: how long lift success has held without a break (s);
- ``contacts_by_part``: hand-target contacts counted at the end of every step
  of the episode so far, by the target part they touch (nearest labelled
  surface face, as in the lift test);
- ``on_target_part_fraction``: share of those contacts on ``target_parts``;
- ``semantic_success``: most contacts (more than half) on the target parts;
- ``sim_error``, ``scene_seed``, ``time_s`` (simulated time since reset, s).

``target_parts`` default to the task's (any part a demo may target); a task
that lists none (the primitives smoke task) counts every part of the target,
so semantic success then only says the target was touched.
"""

from __future__ import annotations

import math

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.hand.constants import HAND_JOINTS
from naf_bench.hand.mjcf import hand_joint_ranges
from naf_bench.lift import measure
from naf_bench.objects.parts import PART_NAMES
from naf_bench.robot.arm_ik import HOME_ARM_QPOS
from naf_bench.robot.model import (
    ARM_JOINTS,
    ARM_PREFIX,
    RobotIndex,
    arm_spec,
    joint_vector,
    robot_attacher,
)
from naf_bench.robot.figures import free_camera, robot_view_option
from naf_bench.scene.tasks import TASKS, scene_for
from naf_bench.scene.world import SimulationError, World, build_world

ENV_ID = "NafBench/Lift-v0"
"""The id :func:`gymnasium.make` knows the environment by (after importing this module)."""
N_ARM = len(ARM_JOINTS)
N_HAND = len(HAND_JOINTS)
OBS_SIZE = N_ARM + N_HAND + 7 + 7 + 6
"""arm qpos, hand qpos, palm pose, target pose, target velocity."""
_POSITION_BOUND_M = 10.0
_VELOCITY_BOUND = 100.0
_OPTION_KEYS = ("arm_qpos", "hand_qpos")


class LiftEnv(gymnasium.Env):
    """Drive the UR10e + Shadow Hand with joint targets to lift a task's target object (see the module doc).

    ``task``: a name in :data:`naf_bench.scene.tasks.TASKS`; ``target``: the
    object to lift (default the scene's target); ``target_parts``: part labels
    for semantic success (default the task's). ``control_dt_s``: physics time
    per step (s); ``episode_s``: time limit (s); ``settle_s``: settling time at
    reset (s, default ``cfg.world.settle_time_s``); ``success_hold_s``: how long
    lift success must hold to end the episode (s).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        task: str = "primitives",
        target: str | None = None,
        target_parts=None,
        cfg: BenchConfig = BenchConfig(),
        control_dt_s: float = 0.02,
        episode_s: float = 10.0,
        settle_s: float | None = None,
        success_hold_s: float = 1.0,
        render_mode: str | None = None,
        render_width_px: int = 640,
        render_height_px: int = 480,
    ):
        self.task = TASKS.get(task)  # unknown names raise, listing the valid ones
        self.cfg = cfg
        timestep = cfg.world.timestep_s
        for name, value in (("control_dt_s", control_dt_s), ("episode_s", episode_s), ("success_hold_s", success_hold_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise NafBenchError(f"{name} must be a positive number of seconds, got {value!r}")
        self.substeps = int(round(control_dt_s / timestep))
        if self.substeps < 1 or abs(self.substeps * timestep - control_dt_s) > 1e-9:
            raise NafBenchError(f"control_dt_s ({control_dt_s}) must be a whole multiple of world.timestep_s ({timestep})")
        self.control_dt_s = self.substeps * timestep
        self.episode_steps = max(1, int(round(episode_s / self.control_dt_s)))
        self.hold_steps = max(1, int(round(success_hold_s / self.control_dt_s)))
        self.settle_s = cfg.world.settle_time_s if settle_s is None else float(settle_s)
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise NafBenchError(f"settle_s must be >= 0 seconds, got {settle_s!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise NafBenchError(f"render_mode {render_mode!r} is not supported; use one of: {', '.join(self.metadata['render_modes'])} (or None)")
        self.render_mode = render_mode
        self.render_size_px = (int(render_width_px), int(render_height_px))
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.control_dt_s}
        self._target_arg = target
        self._target_parts_arg = None if target_parts is None else tuple(target_parts)
        if self._target_parts_arg is not None:
            measure.part_ids(self._target_parts_arg, "target_parts")  # raises for unknown names

        # the joint limits do not depend on the scene: read them from the arm's and the hand's own models
        arm_model = arm_spec(cfg.robot).compile()
        arm_ranges = np.array([arm_model.joint(n.removeprefix(ARM_PREFIX)).range for n in ARM_JOINTS], dtype=np.float64)
        self.joint_low = np.concatenate([arm_ranges[:, 0], hand_joint_ranges()[:, 0]])
        """Lower limits of the 28 target joints (rad): arm then hand."""
        self.joint_high = np.concatenate([arm_ranges[:, 1], hand_joint_ranges()[:, 1]])
        """Upper limits of the 28 target joints (rad)."""
        self.action_space = spaces.Box(-1.0, 1.0, shape=(N_ARM + N_HAND,), dtype=np.float32)
        self.observation_space = spaces.Box(*self._observation_bounds(), dtype=np.float64)

        self._renderer: mujoco.Renderer | None = None
        self.world: World | None = None
        self.index: RobotIndex | None = None
        self.target: str | None = None
        self.target_parts: tuple[str, ...] = ()
        self.scene_seed: int | None = None

    # -- spaces ------------------------------------------------------------------

    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        # joints can pass their limits a little (soft constraints): pi of margin keeps every sane state inside
        lo = [self.joint_low - np.pi]
        hi = [self.joint_high + np.pi]
        for _ in range(2):  # palm pose, target pose
            lo += [np.full(3, -_POSITION_BOUND_M), -np.ones(4)]
            hi += [np.full(3, _POSITION_BOUND_M), np.ones(4)]
        lo.append(np.full(6, -_VELOCITY_BOUND))
        hi.append(np.full(6, _VELOCITY_BOUND))
        return np.concatenate(lo), np.concatenate(hi)

    def targets_from_action(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Arm (6) and hand (22) joint targets (rad) of a normalised action (clipped to [-1, 1])."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise NafBenchError(f"action must be {self.action_space.shape[0]} finite numbers in [-1, 1] (6 arm then 22 hand joints), got shape {a.shape}")
        q = self.joint_low + (np.clip(a, -1.0, 1.0) + 1.0) / 2.0 * (self.joint_high - self.joint_low)
        return q[:N_ARM], q[N_ARM:]

    def action_from_targets(self, arm_qpos, hand_qpos) -> np.ndarray:
        """The normalised action (float32) that sets these arm (6) and hand (22) joint targets (rad); out-of-range targets clip."""
        q = np.concatenate([joint_vector(arm_qpos, N_ARM, "arm_qpos"), joint_vector(hand_qpos, N_HAND, "hand_qpos")])
        a = 2.0 * (q - self.joint_low) / (self.joint_high - self.joint_low) - 1.0
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    # -- episode ---------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = sorted(set(options) - set(_OPTION_KEYS))
        if unknown:
            raise NafBenchError(f"unknown reset options {unknown}; allowed: {', '.join(_OPTION_KEYS)}")
        arm = HOME_ARM_QPOS.copy() if options.get("arm_qpos") is None else joint_vector(options["arm_qpos"], N_ARM, "options['arm_qpos']")
        hand = np.zeros(N_HAND) if options.get("hand_qpos") is None else joint_vector(options["hand_qpos"], N_HAND, "options['hand_qpos']")

        self.scene_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        scene = scene_for(self.task, self.scene_seed, self.cfg.world)
        self._build(scene)
        w, d = self.world, self.world.data
        self.index.set_joints(d, arm_qpos=arm, hand_qpos=hand)
        self.index.set_targets(d, arm_qpos=arm, hand_qpos=hand)
        mujoco.mj_forward(w.model, d)

        self._sim_error = False
        self._steps = 0
        self._held = 0
        self._hold_start_rel: np.ndarray | None = None
        self._hold_drift = 0.0
        self._part_counts = np.zeros(len(PART_NAMES), dtype=np.int64)
        self._last_obs = self._observation()
        self._rest_z, self._start_time_s = float(d.xpos[self._target_body][2]), 0.0
        try:
            w.settle(self.settle_s)
        except (SimulationError, mujoco.FatalError):
            # the first step then reports the error as a terminal transition
            self._sim_error = True
        if not self._sim_error:
            self._last_obs = self._observation()
            self._rest_z, self._start_time_s = float(d.xpos[self._target_body][2]), float(d.time)
        info = self._info(self._measure() if not self._sim_error else None)
        return self._last_obs.copy(), info

    def _build(self, scene) -> None:
        target = self._target_arg or scene.target
        if target is None:
            raise NafBenchError(f"task {self.task.name!r} has no target object; pass target= one of: {', '.join(p.model.name for p in scene.objects)}")
        names = [p.model.name for p in scene.objects]
        if target not in names:
            raise NafBenchError(f"scene of task {self.task.name!r} has no object {target!r}; objects: {', '.join(names)}")
        placed = scene.objects[names.index(target)]
        parts = self._target_parts_arg or tuple(self.task.target_parts) or tuple(p.label for p in placed.model.parts)
        self.target, self.target_parts = target, parts
        self._target_part_ids = measure.part_ids(parts, "target_parts")
        self._close_renderer()  # it is bound to the previous world's model
        self.world = build_world(scene, self.cfg.world, self.cfg.camera, robot=robot_attacher(self.cfg.robot))
        self.index = RobotIndex.from_model(self.world.model)
        self._sensor = measure.ContactSensor(self.world)
        self._target_index = scene.object_index(target)
        self._target_body = self.world.model.body(target).id
        self._parts = measure.PartLookup(placed.model)

    def step(self, action):
        if self.world is None:
            raise NafBenchError("call reset() before step()")
        arm, hand = self.targets_from_action(action)
        if self._sim_error:
            return self._last_obs.copy(), 0.0, True, False, self._info(None)
        d = self.world.data
        self.index.set_targets(d, arm_qpos=arm, hand_qpos=hand)
        try:
            self.world.step(self.substeps)
        except (SimulationError, mujoco.FatalError):
            self._sim_error = True
            self._steps += 1
            return self._last_obs.copy(), 0.0, True, False, self._info(None)
        self._steps += 1
        self._last_obs = self._observation()
        measured = self._measure()
        info = self._info(measured)
        reward = float(np.clip(info["height_gain_m"] / self.cfg.lift.success_height_m, 0.0, 1.0)) if info["target_in_hand"] else 0.0
        terminated = self._held >= self.hold_steps
        truncated = not terminated and self._steps >= self.episode_steps
        return self._last_obs.copy(), reward, bool(terminated), bool(truncated), info

    # -- measurement -------------------------------------------------------------

    def _observation(self) -> np.ndarray:
        m, d = self.world.model, self.world.data
        palm = self.index.hand_root_body_id
        body = self._target_body
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)  # [angular, linear], world frame
        obs = np.concatenate([
            d.qpos[self.index.arm_qpos_adr], d.qpos[self.index.hand_qpos_adr],
            d.xpos[palm], d.xquat[palm], d.xpos[body], d.xquat[body], vel[3:], vel[:3],
        ])
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _measure(self) -> dict:
        """Measure the current state and update the episode's counters (contacts, success run)."""
        d = self.world.data
        contacts = self._sensor.contacts()
        points, _ = contacts.of_object(self._target_index)
        np.add.at(self._part_counts, self._parts.of_world_points(d, self._target_body, points), 1)
        gain = float(d.xpos[self._target_body][2] - self._rest_z)
        in_hand = self._target_index in contacts.in_hand
        on_table = self._target_index in contacts.on_table
        lifted = gain >= self.cfg.lift.success_height_m and in_hand and not on_table
        rel = measure.in_body_frame(d, self.index.hand_root_body_id, d.xpos[self._target_body])
        if lifted:
            if self._held == 0:
                self._hold_start_rel, self._hold_drift = rel, 0.0
            self._held += 1
            self._hold_drift = max(self._hold_drift, float(np.linalg.norm(rel - self._hold_start_rel)))
        else:
            self._held, self._hold_drift = 0, 0.0
        return {"height_gain_m": gain, "target_in_hand": in_hand, "target_on_table": on_table, "lift_success": lifted}

    def _info(self, measured: dict | None) -> dict:
        if measured is None:  # after a blow-up nothing physical can be measured
            measured = {"height_gain_m": 0.0, "target_in_hand": False, "target_on_table": False, "lift_success": False}
        on_target, total, semantic = measure.majority_on_parts(self._part_counts, self._target_part_ids)
        return {
            **measured,
            "lift_held_s": self._held * self.control_dt_s,
            "hold_drift_m": self._hold_drift,
            "contacts_by_part": measure.counts_by_part(self._part_counts),
            "on_target_part_fraction": on_target / total if total else 0.0,
            "semantic_success": semantic,
            "sim_error": self._sim_error,
            "scene_seed": self.scene_seed,
            "time_s": float(self.world.data.time) - self._start_time_s,
        }

    # -- rendering ---------------------------------------------------------------------

    def render(self):
        """An RGB frame (H, W, 3) uint8 from a free camera on the robot and the table (render_mode "rgb_array").

        The view is :func:`~naf_bench.robot.figures.free_camera`'s default one; the renderer is kept
        for the episode (building one per frame costs several times the frame itself).
        """
        if self.render_mode is None or self.world is None:
            return None
        if self._renderer is None:
            width, height = self.render_size_px
            m = self.world.model
            m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
            m.vis.global_.offheight = max(m.vis.global_.offheight, height)
            self._renderer = mujoco.Renderer(m, height, width)
            self._camera, self._scene_option = free_camera(), robot_view_option()
        self._renderer.update_scene(self.world.data, camera=self._camera, scene_option=self._scene_option)
        return self._renderer.render().copy()

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self):
        self._close_renderer()
        self.world = None
        self.index = None


if ENV_ID not in gymnasium.registry:  # importing twice (or reloading) must not register twice
    gymnasium.register(id=ENV_ID, entry_point="naf_bench.envs.lift_env:LiftEnv")
