"""The ``synthetic`` backbone: a documented stand-in for a 2D foundation model. It is not DINOv2.

What a foundation model such as DINOv2 gives the methods is a feature that
says *which part* of an object a pixel shows, consistently across objects of
a category, *where* on that part it lies, and a little of *which object* it
is, at patch resolution and with view-dependent noise. This backbone builds
exactly that from the renderer's ground truth, so the benchmark runs offline
and its difficulty is a dial:

1. clean code of a pixel = ``part_weight * part_code[part name]`` (one fixed
   random unit vector per name of the shared vocabulary, so "back" is coded
   alike on a horse and a giraffe) ``+ position_weight * position code``
   (random Fourier features of the pixel's 3D point in its part's frame:
   signed coordinate along the part's principal axis, which points towards
   the object's centroid so the two ends of a handle differ, and the radial
   distance from that axis, both normalised by the part's extent)
   ``+ object_weight * appearance code`` (a fixed projection of the object's
   mean colour) ``+ viewpoint_weight * viewpoint code`` (random Fourier
   features of the direction from the point to the camera: as in a real
   ViT, the same point looks different from another side, along directions
   that are the same for every scene, which SparseDFF's refinement can learn
   to remove), normalised to unit length; table and background pixels get
   their own codes;
2. degraded as ViT features are: averaged over ``patch_px`` square patches
   and bilinearly upsampled (features bleed across silhouettes), plus
   per-patch Gaussian noise and a per-view linear distortion whose strength
   grows as ``quality`` falls from 1 to 0.

Part frames are estimated from the pixels of all views together (their
back-projected depth), so every view codes a 3D point alike. The fixed codes
come from ``code_seed`` (the stand-in's "weights"); the noise from the
generator handed to :meth:`SyntheticBackbone.extract`.
"""

from __future__ import annotations

import hashlib

import numpy as np

from naf_bench.features.backbones import BACKBONES, Backbone, FeatureMap
from naf_bench.features.config import FeatureConfig, SyntheticBackboneConfig
from naf_bench.objects.parts import PART_NAMES
from naf_bench.scene.world import TABLE_OBJECT_ID
from naf_bench.sensing.cameras import RGBDView

POSITION_FREQUENCIES = 16
"""Random Fourier features of the in-part position (before projection to C channels)."""
VIEWPOINT_FREQUENCIES = 8
"""Random Fourier features of the viewing direction (before projection to C channels)."""
PATCH_NOISE_AT_ZERO_QUALITY = 0.6
"""Per-patch noise standard deviation (relative to a unit code) at quality 0."""
VIEW_DISTORTION_AT_ZERO_QUALITY = 0.5
"""Per-view linear distortion strength at quality 0."""


class FixedCodes:
    """The stand-in model's fixed random 'weights', drawn from ``code_seed`` only."""

    def __init__(self, cfg: SyntheticBackboneConfig):
        if cfg.dim < 4:
            raise ValueError(f"synthetic backbone dim must be at least 4, got {cfg.dim}")
        self.dim = cfg.dim
        rng = np.random.default_rng(cfg.code_seed)
        self.position_freqs = rng.normal(0.0, 1.0, size=(POSITION_FREQUENCIES, 2))
        self.position_phase = rng.uniform(0, 2 * np.pi, size=POSITION_FREQUENCIES)
        self.position_proj = rng.normal(0.0, 1.0, size=(POSITION_FREQUENCIES, cfg.dim)) / np.sqrt(cfg.dim)
        self.colour_proj = rng.normal(0.0, 1.0, size=(3, cfg.dim)) / np.sqrt(cfg.dim) * 2.0
        self.view_freqs = rng.normal(0.0, 1.0, size=(VIEWPOINT_FREQUENCIES, 3))
        self.view_phase = rng.uniform(0, 2 * np.pi, size=VIEWPOINT_FREQUENCIES)
        self.view_proj = rng.normal(0.0, 1.0, size=(VIEWPOINT_FREQUENCIES, cfg.dim)) / np.sqrt(cfg.dim)
        self.background = _unit(rng.normal(size=cfg.dim))
        self.table = _unit(rng.normal(size=cfg.dim))
        self.seed = cfg.code_seed

    def part_code(self, name: str) -> np.ndarray:
        """Unit code of a part name: a function of the name alone (the shared vocabulary)."""
        digest = hashlib.sha256(f"{self.seed}:{name}".encode()).digest()
        return _unit(np.random.default_rng(int.from_bytes(digest[:8], "little")).normal(size=self.dim))

    def viewpoint_code(self, directions: np.ndarray) -> np.ndarray:
        """(N, C) code of unit directions (N, 3) from the points to the camera (world frame)."""
        phi = np.cos(np.pi * directions @ self.view_freqs.T + self.view_phase) * np.sqrt(2.0 / VIEWPOINT_FREQUENCIES)
        return phi @ self.view_proj

    def position_code(self, along: np.ndarray, radial: np.ndarray) -> np.ndarray:
        """(N, C) code of normalised part-frame coordinates (N,), (N,)."""
        uv = np.stack([along, radial], axis=1)
        phi = np.cos(np.pi * uv @ self.position_freqs.T + self.position_phase) * np.sqrt(2.0 / POSITION_FREQUENCIES)
        return phi @ self.position_proj


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-12)


def part_frames(points: np.ndarray, object_ids: np.ndarray, part_ids: np.ndarray) -> dict[tuple[int, int], tuple]:
    """Frame of each (object, part) from its points: centroid, principal axis, half length, radial extent (m).

    The principal axis points from the part's centroid towards its object's
    centroid; for a part that holds its object's centroid (a one-part object)
    it points up.
    """
    frames = {}
    for obj in np.unique(object_ids[object_ids >= 1]):
        in_obj = object_ids == obj
        obj_centre = points[in_obj].mean(axis=0)
        for part in np.unique(part_ids[in_obj]):
            p = points[in_obj & (part_ids == part)].astype(np.float64)
            if len(p) < 3:
                continue
            centre = p.mean(axis=0)
            _, vecs = np.linalg.eigh(np.cov((p - centre).T))
            axis = vecs[:, -1]
            along = (p - centre) @ axis
            half = max(float(np.percentile(np.abs(along), 98)), 1e-3)
            towards = float((obj_centre - centre) @ axis)
            if abs(towards) > 0.05 * half:
                axis = axis if towards > 0 else -axis
            elif axis[2] < 0 or (axis[2] == 0 and axis[0] < 0):
                axis = -axis
            radial = np.linalg.norm((p - centre) - np.outer((p - centre) @ axis, axis), axis=1)
            frames[(int(obj), int(part))] = (centre, axis, half, max(float(np.percentile(radial, 98)), 1e-3))
    return frames


def clean_codes(points: np.ndarray, object_ids: np.ndarray, part_ids: np.ndarray, object_rgb: dict[int, np.ndarray],
                frames: dict, codes: FixedCodes, cfg: SyntheticBackboneConfig,
                camera_position: np.ndarray | None = None) -> np.ndarray:
    """Unit clean codes (N, C) of points (N, 3) with their object and part ids (table 0, background -1).

    ``object_rgb`` maps an object id to its mean colour in [0, 1]; ``frames``
    comes from :func:`part_frames`; ``camera_position`` (3,) (m), when given,
    adds the viewpoint code of the direction towards it.
    """
    out = np.zeros((len(points), codes.dim))
    out[object_ids < 0] = codes.background
    out[object_ids == TABLE_OBJECT_ID] = codes.table
    for (obj, part), (centre, axis, half, radial_ext) in frames.items():
        sel = (object_ids == obj) & (part_ids == part)
        if not sel.any():
            continue
        rel = points[sel].astype(np.float64) - centre
        along = np.clip(rel @ axis / half, -1.5, 1.5)
        radial = np.clip(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1) / radial_ext, 0.0, 1.5)
        code = cfg.part_weight * codes.part_code(PART_NAMES[part]) + cfg.position_weight * codes.position_code(along, radial)
        code = code + cfg.object_weight * (object_rgb.get(obj, np.full(3, 0.5)) - 0.5) @ codes.colour_proj
        if camera_position is not None and cfg.viewpoint_weight:
            to_camera = np.asarray(camera_position, np.float64) - points[sel]
            to_camera /= np.linalg.norm(to_camera, axis=1, keepdims=True).clip(1e-9)
            code = code + cfg.viewpoint_weight * codes.viewpoint_code(to_camera)
        out[sel] = code
    # Object pixels whose part had too few points for a frame keep the part code alone.
    missing = (object_ids >= 1) & ~np.any(out != 0, axis=1)
    for part in np.unique(part_ids[missing]):
        out[missing & (part_ids == part)] = codes.part_code(PART_NAMES[part])
    return _unit(out).astype(np.float32)


def pool_patches(image: np.ndarray, patch: int) -> np.ndarray:
    """Mean over ``patch`` x ``patch`` blocks of an (H, W, C) image; partial blocks at the edges average what they hold."""
    H, W, C = image.shape
    h, w = -(-H // patch), -(-W // patch)
    padded = np.zeros((h * patch, w * patch, C), dtype=np.float32)
    padded[:H, :W] = image
    counts = np.zeros((h * patch, w * patch))
    counts[:H, :W] = 1
    sums = padded.reshape(h, patch, w, patch, C).sum(axis=(1, 3))
    n = counts.reshape(h, patch, w, patch).sum(axis=(1, 3))
    return (sums / n[..., None]).astype(np.float32)


@BACKBONES.register
class SyntheticBackbone(Backbone):
    name = "synthetic"
    description = ("Offline stand-in for a 2D foundation model (not DINOv2): part-label, in-part position and object "
                   "codes from the renderer's segmentation, patch-pooled and noised; quality is a parameter.")

    def __init__(self, cfg: FeatureConfig, device: str = "cpu"):
        super().__init__(cfg, device)
        self.scfg = cfg.synthetic
        if not 0.0 <= self.scfg.quality <= 1.0:
            raise ValueError(f"synthetic quality must lie in [0, 1], got {self.scfg.quality}")
        if self.scfg.patch_px < 1:
            raise ValueError(f"synthetic patch_px must be at least 1, got {self.scfg.patch_px}")
        self.codes = FixedCodes(self.scfg)

    @property
    def dim(self) -> int:
        return self.scfg.dim

    def extract(self, views: list[RGBDView], rng: np.random.Generator) -> list[FeatureMap]:
        pixel_points = [_view_points(v) for v in views]
        all_pts = np.concatenate([p for p, _ in pixel_points])
        all_obj = np.concatenate([v.object_id[m] for v, (_, m) in zip(views, pixel_points)])
        all_part = np.concatenate([v.part_id[m] for v, (_, m) in zip(views, pixel_points)])
        all_rgb = np.concatenate([v.rgb[m] for v, (_, m) in zip(views, pixel_points)]).astype(np.float64) / 255.0
        frames = part_frames(all_pts, all_obj, all_part)
        object_rgb = {int(o): all_rgb[all_obj == o].mean(axis=0) for o in np.unique(all_obj[all_obj >= 1])}
        q = self.scfg.quality
        patch_sigma = PATCH_NOISE_AT_ZERO_QUALITY * (1.0 - q)
        view_sigma = VIEW_DISTORTION_AT_ZERO_QUALITY * (1.0 - q)
        maps = []
        for view, (pts, mask) in zip(views, pixel_points):
            H, W = view.depth.shape
            image = np.empty((H, W, self.dim), dtype=np.float32)
            image[:] = self.codes.background
            image[view.object_id == TABLE_OBJECT_ID] = self.codes.table
            # Object pixels without valid depth (edge dropouts) still show the object: part and object codes only.
            for obj, part in zip(*np.unique(np.stack([view.object_id, view.part_id])[:, ~mask & (view.object_id >= 1)], axis=1)):
                code = self.scfg.part_weight * self.codes.part_code(PART_NAMES[part])
                code = code + self.scfg.object_weight * (object_rgb.get(int(obj), np.full(3, 0.5)) - 0.5) @ self.codes.colour_proj
                image[~mask & (view.object_id == obj) & (view.part_id == part)] = _unit(code)
            image[mask] = clean_codes(pts, view.object_id[mask], view.part_id[mask], object_rgb, frames, self.codes, self.scfg,
                                      view.camera.position)
            grid = pool_patches(image, self.scfg.patch_px).astype(np.float64)
            grid += rng.normal(0.0, patch_sigma / np.sqrt(self.dim), size=grid.shape)
            distortion = np.eye(self.dim) + rng.normal(0.0, view_sigma / np.sqrt(self.dim), size=(self.dim, self.dim))
            maps.append(FeatureMap((grid @ distortion).astype(np.float32), (H, W)))
        return maps


def _view_points(view: RGBDView) -> tuple[np.ndarray, np.ndarray]:
    """World points of a view's valid-depth pixels, and the mask of those pixels."""
    mask = view.depth > 0
    rows, cols = np.nonzero(mask)
    uv = np.stack([cols, rows], axis=1).astype(np.float64)
    return view.camera.back_project(uv, view.depth[rows, cols].astype(np.float64)), mask
