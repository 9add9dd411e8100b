"""MCAP recordings of executed trials, written with foxglove-sdk's typed messages so that Foxglove's 3D panel
draws the scene, the cloud, the hand and the contacts natively (docs/foxglove.md; layout docs/foxglove_layout.json).

Log time of every message = simulation time (ns from the start of the lift test). Topics:

- ``/scene`` (``foxglove.SceneUpdate``), once at t = 0: every visible geom of the world (table, objects, arm and
  hand links; the groups pictures show), one entity per body, in that body's frame and locked to it, meshes as
  triangle lists. Written only for a recording :meth:`~TrialRecording.attach`-ed to the trial's world.
- ``/tf`` (``foxglove.FrameTransforms``), each sample: ``world`` -> each drawn body (attached recordings) and
  ``world`` -> each pose handed to :meth:`~TrialRecording.sample` (the free objects, ``palm``); attached with a
  target, also ``world`` -> ``target`` (the target object's body frame, for plots of its height).
- ``/joint_states`` (``foxglove.JointStates``), each sample: arm and hand joint angles (rad).
- ``/contacts`` (``foxglove.SceneUpdate``), each sample: a sphere at each hand-target contact point in its part's
  colour and, for attached recordings, an arrow along the force on the object, its length proportional to the
  normal force (:data:`ARROW_M_PER_N`), tip at the contact.
- ``/contact_forces`` (``naf_bench.ContactForces``, JSON, the numbers behind ``/contacts``), each sample: contact
  points (world, m), parts, normal forces (N) and their sum.
- ``/cloud`` (``foxglove.PointCloud``), once at t = 0: the fused object cloud (float32 x, y, z, uint8 rgba).

Same samples -> same bytes: the SDK's writer puts no wall-clock time into the file (header, channel ids and
sequence numbers depend only on what is logged), and compression runs single-threaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from naf_bench.errors import NafBenchError

TARGET_FRAME = "target"
"""Extra frame on ``/tf`` that follows the target object's body (attached recordings given a target)."""

ARROW_M_PER_N = 0.004
"""Length of a contact-force arrow per newton of normal force (m/N)."""

ARROW_MIN_M, ARROW_MAX_M = 0.01, 0.12
"""Shortest and longest contact-force arrow drawn (m): small forces stay visible, large ones stay on screen."""

CONTACT_SPHERE_M = 0.008
"""Diameter of the sphere drawn at each contact point (m)."""

CONTACT_FORCES_SCHEMA = {
    "title": "naf_bench.ContactForces",
    "type": "object",
    "properties": {
        "points": {"type": "array", "items": {"type": "array", "items": {"type": "number"}},
                   "description": "hand-target contact points, world frame (m)"},
        "parts": {"type": "array", "items": {"type": "string"}, "description": "object part of each contact"},
        "normal_force": {"type": "array", "items": {"type": "number"}, "description": "normal force of each contact (N)"},
        "total_normal_force": {"type": "number", "description": "sum of the normal forces (N)"},
    },
}

TOPICS = ("/scene", "/tf", "/joint_states", "/contacts", "/contact_forces", "/cloud")
"""Every topic a recording may hold (``/scene`` only when attached to a world)."""

_PLANE_HALF_M = 2.5
"""Half-size drawn for an infinite MuJoCo plane (m)."""


@dataclass(frozen=True)
class BodyShapes:
    """The visible geoms of one body as plain arrays, in the body's frame (m; quaternions w, x, y, z)."""

    frame: str
    """Frame id: the body's name (``world`` for geoms fixed to the world)."""
    primitives: tuple
    """(kind, pos (3,), quat_wxyz (4,), size (3,) full extents, rgba (4,)) with kind cube|sphere|cylinder, and
    ("mesh", pos, quat_wxyz, vertices (V, 3), faces (F, 3), rgba) for meshes."""


def _body_frame(model, body: int) -> str:
    return "world" if body == 0 else (model.body(body).name or f"body{body}")


def scene_shapes(model, groups=None) -> list[BodyShapes]:
    """The geoms of ``model`` that pictures show (geom ``groups``; default 0, 1, 2 and the robot's visual group),
    grouped by body. Capsules become a cylinder and two spheres; planes a thin box."""
    import mujoco

    from naf_bench.robot.model import ROBOT_GEOM_GROUP

    shown = set((0, 1, 2, ROBOT_GEOM_GROUP) if groups is None else groups)
    gt = mujoco.mjtGeom
    by_body: dict[int, list] = {}
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in shown:
            continue
        mat = int(model.geom_matid[g])
        rgba = np.array(model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g], dtype=float)
        if rgba[3] <= 0:
            continue
        kind, size = int(model.geom_type[g]), np.asarray(model.geom_size[g], dtype=float)
        pos, quat = np.array(model.geom_pos[g], dtype=float), np.array(model.geom_quat[g], dtype=float)
        prims = by_body.setdefault(int(model.geom_bodyid[g]), [])
        if kind == gt.mjGEOM_PLANE:
            half = [s if s > 0 else _PLANE_HALF_M for s in size[:2]]
            prims.append(("cube", pos, quat, np.array([2 * half[0], 2 * half[1], 1e-3]), rgba))
        elif kind == gt.mjGEOM_SPHERE:
            prims.append(("sphere", pos, quat, np.full(3, 2 * size[0]), rgba))
        elif kind == gt.mjGEOM_ELLIPSOID:
            prims.append(("sphere", pos, quat, 2 * size, rgba))
        elif kind == gt.mjGEOM_BOX:
            prims.append(("cube", pos, quat, 2 * size, rgba))
        elif kind in (gt.mjGEOM_CYLINDER, gt.mjGEOM_CAPSULE):
            prims.append(("cylinder", pos, quat, np.array([2 * size[0], 2 * size[0], 2 * size[1]]), rgba))
            if kind == gt.mjGEOM_CAPSULE:
                axis = np.zeros(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, size[1]]), quat)
                for end in (pos + axis, pos - axis):
                    prims.append(("sphere", end, quat, np.full(3, 2 * size[0]), rgba))
        elif kind == gt.mjGEOM_MESH:
            mesh = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
            prims.append(("mesh", pos, quat, np.array(model.mesh_vert[v0:v0 + nv], dtype=float),
                          np.array(model.mesh_face[f0:f0 + nf], dtype=np.int64), rgba))
        # height fields and SDF geoms are not drawn (no scene uses them)
    return [BodyShapes(_body_frame(model, b), tuple(p)) for b, p in sorted(by_body.items())]


@dataclass
class TrialRecording:
    """Samples of one executed trial, gathered during the lift test and written by :meth:`write`.

    :meth:`attach` it to the trial's world before the first sample to record every link's pose, the scene's
    geometry and the contacts' force directions; without it the file holds the joints, the poses handed to
    :meth:`sample`, the contacts' points and forces, and the cloud.
    """

    joint_names: list[str]
    times_s: list[float] = field(default_factory=list)
    joint_positions: list[np.ndarray] = field(default_factory=list)
    poses: list[dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=list)
    contacts: list[tuple[np.ndarray, list[str], np.ndarray]] = field(default_factory=list)
    cloud_points: np.ndarray | None = None
    cloud_colors: np.ndarray | None = None
    shapes: list[BodyShapes] = field(default_factory=list)
    """Geometry of the drawn bodies (from :meth:`attach`)."""
    body_poses: list[np.ndarray] = field(default_factory=list)
    """Per sample, (B, 7) world pose (position m, quaternion w, x, y, z) of each body of :attr:`shapes` (attached)."""
    contact_directions: list[np.ndarray] = field(default_factory=list)
    """Per sample, (M, 3) unit direction of the force on the object at each contact (attached), world frame."""
    target: str | None = None
    """Body name of the target object (attached with a target): followed by the ``target`` frame."""
    _world: object = field(default=None, init=False, repr=False, compare=False)
    _bodies: np.ndarray = field(default=None, init=False, repr=False, compare=False)

    def attach(self, world, target: str | None = None) -> None:
        """Record, from each later :meth:`sample` on, the poses of every drawn body of ``world``
        (:class:`naf_bench.scene.world.World`, its current ``data``) and the force direction of each contact;
        ``target``: the target object's body name. Call before the first sample."""
        if self.times_s:
            raise NafBenchError("attach a recording to its world before the first sample")
        model = world.model
        self.shapes = scene_shapes(model)
        names = {_body_frame(model, b): b for b in range(model.nbody)}
        self._bodies = np.array([names[s.frame] for s in self.shapes], dtype=np.int64)
        if target is not None and target not in names:
            raise NafBenchError(f"no body called {target!r} in the world to record")
        self.target, self._world = target, world

    def sample(self, t_s: float, joints: np.ndarray, poses: dict, contact_points: np.ndarray, contact_parts: list[str], forces: np.ndarray) -> None:
        """One sample at simulation time ``t_s`` (s): joint angles (rad, order :attr:`joint_names`), world poses
        {frame: (position m, quaternion w, x, y, z)}, hand-target contact points (world, m), their parts and normal
        forces (N)."""
        points = np.asarray(contact_points, dtype=float).reshape(-1, 3)
        self.times_s.append(float(t_s))
        self.joint_positions.append(np.asarray(joints, dtype=float).copy())
        self.poses.append({k: (np.asarray(p, dtype=float).copy(), np.asarray(q, dtype=float).copy()) for k, (p, q) in poses.items()})
        self.contacts.append((points.copy(), list(contact_parts), np.asarray(forces, dtype=float).copy()))
        if self._world is not None:
            d = self._world.data
            self.body_poses.append(np.concatenate([d.xpos[self._bodies], d.xquat[self._bodies]], axis=1))
            self.contact_directions.append(self._force_directions(points))

    def _force_directions(self, points: np.ndarray) -> np.ndarray:
        """Unit direction of the force on the object at each of ``points``: the normal of the simulator's contact at
        that point (contact normals point from the first geom to the second, and push the second away)."""
        from naf_bench.scene.world import TABLE_OBJECT_ID

        d = self._world.data
        out = np.zeros((len(points), 3))
        if not len(points) or d.ncon == 0:
            return out
        pos = np.array(d.contact.pos[:d.ncon])
        frame = np.array(d.contact.frame[:d.ncon])
        geom2 = np.array(d.contact.geom2[:d.ncon])
        for i, p in enumerate(points):
            k = int(np.argmin(np.linalg.norm(pos - p, axis=1)))
            normal = frame[k, :3]
            out[i] = normal if self._world.geom_object_id[geom2[k]] > TABLE_OBJECT_ID else -normal
        return out

    def write(self, path: str | Path) -> None:
        """Write the recording as an MCAP file (atomically: a temporary file, then a rename)."""
        import foxglove
        from foxglove.channels import FrameTransformsChannel, JointStatesChannel, PointCloudChannel, SceneUpdateChannel
        from foxglove.mcap import MCAPWriteOptions

        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        # a context of its own: nothing logged elsewhere in the process reaches this file, and its channels go with it
        ctx = foxglove.Context()
        options = MCAPWriteOptions(profile="", compression_threads=0)  # one thread: the same bytes on every machine
        try:
            with foxglove.open_mcap(tmp, allow_overwrite=True, context=ctx, writer_options=options):
                channels = [SceneUpdateChannel("/scene", context=ctx) if self.shapes else None,
                            FrameTransformsChannel("/tf", context=ctx), JointStatesChannel("/joint_states", context=ctx),
                            SceneUpdateChannel("/contacts", context=ctx),
                            foxglove.Channel("/contact_forces", schema=CONTACT_FORCES_SCHEMA, context=ctx),
                            PointCloudChannel("/cloud", context=ctx) if self.cloud_points is not None else None]
                scene, tf, joints, contacts, forces, cloud = channels
                if scene is not None:
                    scene.log(_scene_update(self.shapes), log_time=0)
                if cloud is not None:
                    cloud.log(_point_cloud(self.cloud_points, self.cloud_colors), log_time=0)
                for i, t in enumerate(self.times_s):
                    ns = _ns(t)
                    joints.log(self._joint_states(i), log_time=ns)
                    tf.log(self._transforms(i), log_time=ns)
                    contacts.log(self._contact_scene(i), log_time=ns)
                    pts, parts, f = self.contacts[i]
                    forces.log({"points": pts.tolist(), "parts": parts, "normal_force": f.tolist(),
                                "total_normal_force": float(f.sum())}, log_time=ns)
                for channel in channels:
                    if channel is not None:
                        channel.close()
            tmp.replace(path)
        finally:
            tmp.unlink(missing_ok=True)

    # -- messages ----------------------------------------------------------------------

    def _joint_states(self, i: int):
        from foxglove.messages import JointState, JointStates

        q = self.joint_positions[i]
        return JointStates(timestamp=_stamp(self.times_s[i]),
                           joints=[JointState(name=n, position=float(v)) for n, v in zip(self.joint_names, q)])

    def _transforms(self, i: int):
        from foxglove.messages import FrameTransforms

        t = self.times_s[i]
        frames: dict[str, tuple] = {}
        if self.body_poses:
            for shape, pose in zip(self.shapes, self.body_poses[i]):
                if shape.frame != "world":
                    frames[shape.frame] = (pose[:3], pose[3:])
        for name, (p, q) in self.poses[i].items():
            frames.setdefault(name, (p, q))
        if self.target is not None and self.body_poses:
            d_target = self._target_pose(i)
            if d_target is not None:
                frames[TARGET_FRAME] = d_target
        return FrameTransforms(transforms=[_transform(t, name, p, q) for name, (p, q) in frames.items()])

    def _target_pose(self, i: int):
        frames = [s.frame for s in self.shapes]
        if self.target in frames:
            pose = self.body_poses[i][frames.index(self.target)]
            return pose[:3], pose[3:]
        return self.poses[i].get(self.target)

    def _contact_scene(self, i: int):
        from foxglove.messages import ArrowPrimitive, SceneEntity, SceneUpdate, SpherePrimitive

        from naf_bench.objects.gallery import part_colour

        pts, parts, forces = self.contacts[i]
        dirs = self.contact_directions[i] if self.contact_directions else None
        spheres, arrows = [], []
        for k, (p, part) in enumerate(zip(pts, parts)):
            colour = _color(part_colour(part))
            spheres.append(SpherePrimitive(pose=_pose(p, (1.0, 0.0, 0.0, 0.0)), size=_vec(np.full(3, CONTACT_SPHERE_M)), color=colour))
            if dirs is not None and np.linalg.norm(dirs[k]) > 0:
                length = float(np.clip(forces[k] * ARROW_M_PER_N, ARROW_MIN_M, ARROW_MAX_M))
                head = min(0.3 * length, 0.02)
                arrows.append(ArrowPrimitive(pose=_pose(p - dirs[k] * length, _quat_x_to(dirs[k])), shaft_length=length - head,
                                             shaft_diameter=0.003, head_length=head, head_diameter=0.008, color=colour))
        entity = SceneEntity(timestamp=_stamp(self.times_s[i]), frame_id="world", id="contacts", spheres=spheres, arrows=arrows)
        return SceneUpdate(entities=[entity])


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _stamp(t_s: float):
    from foxglove.messages import Timestamp

    ns = _ns(t_s)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _vec(v):
    from foxglove.messages import Vector3

    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(q_wxyz):
    from foxglove.messages import Quaternion

    w, x, y, z = (float(v) for v in q_wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def _pose(p, q_wxyz):
    from foxglove.messages import Pose

    return Pose(position=_vec(p), orientation=_quat(q_wxyz))


def _color(rgba):
    from foxglove.messages import Color

    r, g, b, a = (float(v) for v in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _transform(t_s: float, child: str, pos, quat_wxyz):
    from foxglove.messages import FrameTransform

    return FrameTransform(timestamp=_stamp(t_s), parent_frame_id="world", child_frame_id=child,
                          translation=_vec(pos), rotation=_quat(quat_wxyz))


def _quat_x_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) turning +x onto the unit vector ``direction`` (arrows point along their +x)."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    if d[0] < -1 + 1e-9:
        return np.array([0.0, 0.0, 0.0, 1.0])  # half a turn about z
    q = np.array([1.0 + d[0], 0.0, -d[2], d[1]])  # (1 + x.d, x cross d)
    return q / np.linalg.norm(q)


def _scene_update(shapes: list[BodyShapes]):
    from foxglove.messages import (CubePrimitive, CylinderPrimitive, Point3, SceneEntity, SceneUpdate, SpherePrimitive,
                                   TriangleListPrimitive)

    entities = []
    for body in shapes:
        cubes, spheres, cylinders, triangles = [], [], [], []
        for prim in body.primitives:
            kind, pos, quat = prim[:3]
            if kind == "mesh":
                verts, faces, rgba = prim[3:]
                triangles.append(TriangleListPrimitive(
                    pose=_pose(pos, quat), points=[Point3(x=float(a), y=float(b), z=float(c)) for a, b, c in verts],
                    color=_color(rgba), indices=faces.reshape(-1).tolist()))
                continue
            size, rgba = prim[3:]
            make, into = {"cube": (CubePrimitive, cubes), "sphere": (SpherePrimitive, spheres),
                          "cylinder": (CylinderPrimitive, cylinders)}[kind]
            into.append(make(pose=_pose(pos, quat), size=_vec(size), color=_color(rgba)))
        entities.append(SceneEntity(timestamp=_stamp(0.0), frame_id=body.frame, id=body.frame, frame_locked=True,
                                    cubes=cubes, spheres=spheres, cylinders=cylinders, triangles=triangles))
    return SceneUpdate(entities=entities)


def _point_cloud(points, colors):
    from foxglove.messages import PackedElementField, PackedElementFieldNumericType, PointCloud

    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    cols = np.asarray(colors if colors is not None else np.full((len(pts), 3), 200), dtype=np.uint8).reshape(-1, 3)
    rec = np.zeros(len(pts), dtype=[("xyz", "<f4", 3), ("rgba", "u1", 4)])
    rec["xyz"] = pts
    rec["rgba"][:, :3], rec["rgba"][:, 3] = cols, 255
    f32, u8 = PackedElementFieldNumericType.Float32, PackedElementFieldNumericType.Uint8
    fields = [PackedElementField(name=n, offset=o, type=f32) for n, o in (("x", 0), ("y", 4), ("z", 8))]
    fields += [PackedElementField(name=n, offset=12 + k, type=u8) for k, n in enumerate(("red", "green", "blue", "alpha"))]
    return PointCloud(timestamp=_stamp(0.0), frame_id="world", pose=_pose(np.zeros(3), (1.0, 0.0, 0.0, 0.0)),
                      point_stride=rec.dtype.itemsize, fields=fields, data=rec.tobytes())


# -- reading back ----------------------------------------------------------------------


def read_channels(path: str | Path) -> dict[str, int]:
    """Message count per topic of an MCAP file (for checks and tests)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    with open(path, "rb") as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def read_schemas(path: str | Path) -> dict[str, str]:
    """Schema name per topic of an MCAP file (e.g. ``{"/tf": "foxglove.FrameTransforms"}``)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    return {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}


def read_messages(path: str | Path, topic: str) -> list[tuple[int, dict]]:
    """The messages of one topic as (log time ns, message as a dict): protobuf messages (the Foxglove types) are
    decoded with the file's own schema (field names as in the schema; bytes fields base64), JSON ones parsed."""
    import json

    from mcap.reader import make_reader

    decoders: dict[int, object] = {}
    out = []
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(topics=[topic]):
            if channel.message_encoding == "json":
                out.append((message.log_time, json.loads(message.data)))
                continue
            if channel.message_encoding != "protobuf":
                raise NafBenchError(f"{topic}: cannot decode message encoding {channel.message_encoding!r}")
            if schema.id not in decoders:
                decoders[schema.id] = _protobuf_class(schema.name, schema.data)
            out.append((message.log_time, _protobuf_dict(decoders[schema.id].FromString(message.data))))
    return out


def _protobuf_class(name: str, descriptor_set: bytes):
    """The message class of protobuf type ``name`` from a serialized FileDescriptorSet (an MCAP protobuf schema)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = list(descriptor_pb2.FileDescriptorSet.FromString(descriptor_set).file)
    pool = descriptor_pool.DescriptorPool()
    added: set[str] = set()
    while files:  # a file's imports must be in the pool before it
        ready = [f for f in files if set(f.dependency) <= added]
        if not ready:
            raise NafBenchError(f"schema {name!r}: unresolvable imports in its descriptor set")
        for f in ready:
            pool.Add(f)
            added.add(f.name)
        files = [f for f in files if f.name not in added]
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _protobuf_dict(message) -> dict:
    from google.protobuf.json_format import MessageToDict

    try:
        return MessageToDict(message, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
    except TypeError:  # protobuf before 5.26 names that option differently
        return MessageToDict(message, preserving_proto_field_name=True, including_default_value_fields=True)
