"""Writing an observation to disk: per-camera images, camera parameters, the fused cloud and its preview.

Files (``N`` = camera index 0..3):

- ``camN_rgb.png``: 8-bit RGB.
- ``camN_depth.png``: 16-bit z-depth in millimetres, 0 = invalid.
- ``camN_seg.png``: 16-bit labels, value = (object id + 1) * 256 + part id
  (object id -1 background/robot, 0 table, i >= 1 scene object i; part ids
  index the shared vocabulary).
- ``cameras.json``: per camera ``K`` (OpenCV intrinsics, pixels) and
  ``T_world_cam`` (4x4, OpenCV camera to world, m), plus the scene's objects
  and the part vocabulary.
- ``cloud.ply``: the segmented, downsampled object cloud, world frame, with
  view, object and part ids; ``cloud.png`` a preview of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from naf_bench.io import atomic_write_bytes, atomic_write_json, atomic_write_png
from naf_bench.objects.parts import PART_NAMES
from naf_bench.sensing.observe import Observation
from naf_bench.sensing.pictures import cloud_preview
from naf_bench.sensing.pointcloud import write_ply


def encode_segmentation(object_id: np.ndarray, part_id: np.ndarray) -> np.ndarray:
    """16-bit label image: (object id + 1) * 256 + part id."""
    return ((object_id.astype(np.int64) + 1) * 256 + part_id.astype(np.int64)).astype(np.uint16)


def write_observation(obs: Observation, out: Path, title: str = "") -> list[Path]:
    """Write every file of the module docstring into ``out`` (which must exist); returns the paths."""
    written: list[Path] = []
    cameras = {}
    for i, view in enumerate(obs.views):
        stem = out / f"cam{i}"
        atomic_write_png(f"{stem}_rgb.png", view.rgb)
        depth_mm = np.clip(np.round(view.depth * 1000.0), 0, 65535).astype(np.uint16)
        atomic_write_png(f"{stem}_depth.png", depth_mm)
        atomic_write_png(f"{stem}_seg.png", encode_segmentation(view.object_id, view.part_id))
        written += [Path(f"{stem}_{k}.png") for k in ("rgb", "depth", "seg")]
        cameras[view.camera.name] = {"K": view.camera.K, "T_world_cam": view.camera.T_world_cam,
                                     "width": view.camera.width, "height": view.camera.height}
    meta = {
        "convention": "OpenCV intrinsics (pixel centres at integers; x right, y down, z forward); "
        "T_world_cam maps camera to world; world z up, origin at table-top centre; metres",
        "depth_png": "uint16 millimetres, 0 invalid",
        "seg_png": "uint16 (object_id + 1) * 256 + part_id",
        "cameras": cameras,
        "objects": {str(i + 1): p.model.name for i, p in enumerate(obs.world.scene.objects)},
        "parts": list(PART_NAMES),
    }
    atomic_write_json(out / "cameras.json", meta)
    tmp = out / ".cloud.ply.tmp"
    write_ply(tmp, obs.cloud)
    tmp.replace(out / "cloud.ply")
    atomic_write_bytes(out / "cloud.png", cloud_preview(obs.cloud.points, obs.cloud.colors, title))
    return written + [out / "cameras.json", out / "cloud.ply", out / "cloud.png"]
