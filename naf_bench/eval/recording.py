"""MCAP recordings of executed trials, readable in Foxglove.

Messages are JSON-encoded with JSON schemas named after Foxglove's message
types, so Foxglove's 3D panel shows them directly:

- ``/joint_states`` (``naf_bench.JointState``): arm and hand joint names and angles (rad).
- ``/tf`` (``foxglove.FrameTransforms``): world poses of the target object and the palm.
- ``/contacts`` (``naf_bench.Contacts``): hand-object contact points (world, m), parts and normal forces (N).
- ``/cloud`` (``foxglove.PointCloud``): the fused object cloud once, at time 0 (float32 x, y, z and uint8 rgba).
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FRAME_TRANSFORMS_SCHEMA = {
    "title": "foxglove.FrameTransforms",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
                    "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"},
                    "translation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}},
                    "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
                },
            },
        }
    },
}

POINT_CLOUD_SCHEMA = {
    "title": "foxglove.PointCloud",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "pose": {"type": "object"},
        "point_stride": {"type": "integer"},
        "fields": {"type": "array", "items": {"type": "object"}},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
}

JOINT_STATE_SCHEMA = {
    "title": "naf_bench.JointState",
    "type": "object",
    "properties": {"name": {"type": "array", "items": {"type": "string"}}, "position": {"type": "array", "items": {"type": "number"}}},
}

CONTACTS_SCHEMA = {
    "title": "naf_bench.Contacts",
    "type": "object",
    "properties": {
        "points": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
        "parts": {"type": "array", "items": {"type": "string"}},
        "normal_force": {"type": "array", "items": {"type": "number"}},
    },
}

TOPICS = {
    "/joint_states": JOINT_STATE_SCHEMA,
    "/tf": FRAME_TRANSFORMS_SCHEMA,
    "/contacts": CONTACTS_SCHEMA,
    "/cloud": POINT_CLOUD_SCHEMA,
}


def _stamp(t_s: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _transform(t_s: float, child: str, pos, quat_wxyz) -> dict:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return {
        "timestamp": _stamp(t_s),
        "parent_frame_id": "world",
        "child_frame_id": child,
        "translation": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


@dataclass
class TrialRecording:
    """Samples of one executed trial, gathered during the lift test and written by :meth:`write`."""

    joint_names: list[str]
    times_s: list[float] = field(default_factory=list)
    joint_positions: list[np.ndarray] = field(default_factory=list)
    poses: list[dict[str, tuple[np.ndarray, np.ndarray]]] = field(default_factory=list)
    contacts: list[tuple[np.ndarray, list[str], np.ndarray]] = field(default_factory=list)
    cloud_points: np.ndarray | None = None
    cloud_colors: np.ndarray | None = None

    def sample(self, t_s: float, joints: np.ndarray, poses: dict, contact_points: np.ndarray, contact_parts: list[str], forces: np.ndarray) -> None:
        self.times_s.append(float(t_s))
        self.joint_positions.append(np.asarray(joints, dtype=float).copy())
        self.poses.append({k: (np.asarray(p).copy(), np.asarray(q).copy()) for k, (p, q) in poses.items()})
        self.contacts.append((np.asarray(contact_points, dtype=float).reshape(-1, 3), list(contact_parts), np.asarray(forces, dtype=float)))

    def write(self, path: str | Path) -> None:
        """Write the recording as an MCAP file (atomically: a temporary file, then a rename)."""
        from mcap.writer import CompressionType, Writer

        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as fh:
            writer = Writer(fh, compression=CompressionType.LZ4)
            writer.start(profile="", library="naf-bench")
            channels = {}
            for topic, schema in TOPICS.items():
                sid = writer.register_schema(name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode())
                channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)

            def emit(topic: str, t_s: float, message: dict, seq: int) -> None:
                ns = int(round(t_s * 1e9))
                writer.add_message(channels[topic], log_time=ns, data=json.dumps(message).encode(), publish_time=ns, sequence=seq)

            if self.cloud_points is not None:
                pts = np.asarray(self.cloud_points, dtype=np.float32)
                cols = np.asarray(self.cloud_colors if self.cloud_colors is not None else np.full((len(pts), 3), 200), dtype=np.uint8)
                rec = np.zeros(len(pts), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgba", "u1", 4)])
                rec["x"], rec["y"], rec["z"] = pts.T
                rec["rgba"][:, :3] = cols
                rec["rgba"][:, 3] = 255
                emit("/cloud", 0.0, {
                    "timestamp": _stamp(0.0),
                    "frame_id": "world",
                    "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                    "point_stride": 16,
                    "fields": [
                        {"name": "x", "offset": 0, "type": 7},
                        {"name": "y", "offset": 4, "type": 7},
                        {"name": "z", "offset": 8, "type": 7},
                        {"name": "red", "offset": 12, "type": 1},
                        {"name": "green", "offset": 13, "type": 1},
                        {"name": "blue", "offset": 14, "type": 1},
                        {"name": "alpha", "offset": 15, "type": 1},
                    ],
                    "data": base64.b64encode(rec.tobytes()).decode("ascii"),
                }, 0)
            for i, t in enumerate(self.times_s):
                emit("/joint_states", t, {"name": self.joint_names, "position": self.joint_positions[i].tolist()}, i)
                emit("/tf", t, {"transforms": [_transform(t, k, p, q) for k, (p, q) in self.poses[i].items()]}, i)
                pts, parts, forces = self.contacts[i]
                emit("/contacts", t, {"points": pts.tolist(), "parts": parts, "normal_force": forces.tolist()}, i)
            writer.finish()
        tmp.replace(path)


def read_channels(path: str | Path) -> dict[str, int]:
    """Message count per topic of an MCAP file (for checks and tests)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    with open(path, "rb") as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts
