"""The ``synthetic`` backbone: a documented stand-in for a 2D foundation model, with DINOv2's flaws. It is not DINOv2.

What a foundation model such as DINOv2 gives the methods is a feature that
says *which part* of an object a pixel shows, roughly consistently across
objects, *where* on that part it lies, and a little of *which object* it is,
at patch resolution. What it gets wrong is what the methods must cope with.
This backbone builds the feature from the renderer's ground truth and then
adds those errors, each a named setting of
:class:`~naf_bench.features.config.SyntheticBackboneConfig` that is off at 0
(:meth:`~naf_bench.features.config.SyntheticBackboneConfig.without_flaws`
turns them all off; docs/features.md gives the calibration):

1. **role code** of a pixel's part (unit vector, from ``code_seed``): one code
   per name of the shared vocabulary, then
   - *symmetric-part confusion* (``symmetric_confusion`` = c): the paired
     parts (left_arm/right_arm) share a pair code; each side keeps only a
     ``sqrt(1 - c)`` share of its own code (Gram-Schmidt, so the cosine of
     the two sides' codes is exactly c); that weak side cue is blurred further
     by the noise below. Parts whose pieces share one name (the four legs, the
     two ears, the horns) carry one code;
   - *cross-instance and cross-category drift* (``drift`` = d): the role code
     on an object is ``sqrt(1 - d) * code + sqrt(d) * drift``, the drift being
     a unit vector orthogonal to the code, a smooth function (random Fourier
     features, length scale ``drift_colour_scale``) of the object's mean
     colour and of the part name (one drift for both sides of a pair): objects of unrelated paint (a horse and a
     giraffe) code "back" with cosine about 1 - d, instances of one category
     (same paint) alike;
   - *distractor aliasing* (``distractor_aliasing`` = a): an object whose
     every part is "body" (a household distractor, a primitive) gets a code
     of cosine a to the part it resembles: an elongated one (a can, a bottle;
     principal half length over radial extent 2 or more) the mean of "leg" and
     "handle", a compact one (a ball, a block) "head", blended in between;
2. **clean code** = ``part_weight * role code + position_weight * position code``
   (random Fourier features of the pixel's 3D point in its part's frame: signed
   coordinate along the part's principal axis, which points towards the
   object's centroid so the two ends of a handle differ, and the radial
   distance from that axis, both normalised by the part's extent; mirror
   points of two mirror parts get the same position code)
   ``+ angle_weight * angle code`` (random Fourier features of the point's
   angle about the part's axis, measured from the object's dorsal direction,
   back - belly, or its forward one, head - back, where the axis runs along the
   dorsal one; unsigned, so mirror points of mirror parts share it: the top and
   the side of a back differ)
   ``+ position_weight * sqrt(1 - c) * tanh(lateral / 2 cm) * side code`` for
   mirror-paired parts (arms, legs, ears, horns) of objects with a head, a back
   and a belly (*the weak geometric side cue*: ``lateral`` is the signed distance
   from the object's midline along its left axis, (back - belly) x (head - back)
   of the parts' centroids, so upright or toppled it is the animal's +y; the
   side code is one fixed vector per pair; symmetric-part confusion c scales it)
   ``+ object_weight * appearance code`` (a fixed projection of the object's
   mean colour) ``+ view_shift * viewpoint code`` (*view-dependent shift*:
   random Fourier features of the direction from the point to the camera, the
   only way a feature depends on the viewing direction), normalised to unit
   length; table and background pixels get their own fixed codes;
3. **boundary bleed** (``boundary_bleed`` = b): 0 keeps each pixel's own code
   (the feature map is full resolution); 1 averages the codes over
   ``patch_px`` square patches, bilinearly read, so features mix foreground
   and background within a patch of a silhouette as ViT/14 tokens do; between
   0 and 1 the two are mixed per pixel; from 1 to 2 each patch is further
   mixed with the mean of its 3 x 3 neighbourhood, weight b - 1;
4. **view inconsistency**, per view, drawn from the generator handed to
   :meth:`SyntheticBackbone.extract`: a spatially correlated Gaussian noise
   field (``view_noise``: its standard deviation as a vector norm, a unit
   code being 1; correlation length ``view_noise_scale_patches`` patches,
   bilinear between independent nodes) plus per-patch white noise of norm
   ``0.6 * (1 - quality)``; with the view-dependent shift of 2. this makes one
   surface point's feature differ between cameras.

Part frames (centroid, principal axis, extents) come from the objects' own
labelled surfaces at their true poses, which the simulator attaches to the
views (:class:`~naf_bench.sensing.cameras.PartSurfaces`), so a surface point's
position code is a property of the object, the same however the cameras see
or the distractors hide its part, and however the object lies. Views without
them (built by hand) have their frames estimated from the object pixels of all
views together (their back-projected depth); either way every view codes a 3D
point alike. The fixed codes
come from ``code_seed`` (the stand-in's "weights"); the noise only from the
generator, in a fixed order, so a seed gives the same features. With every
flaw off the features of a surface point are the same from every camera and in
every scene that holds the same object instance (up to the depth noise of the
point itself).
"""

from __future__ import annotations

import hashlib

import numpy as np
import scipy.sparse

from naf_bench.features.backbones import BACKBONES, Backbone, FeatureMap
from naf_bench.features.config import FeatureConfig, SyntheticBackboneConfig
from naf_bench.objects.parts import PART_IDS, PART_NAMES
from naf_bench.scene.world import TABLE_OBJECT_ID
from naf_bench.sensing.cameras import RGBDView

POSITION_FREQUENCIES = 16
"""Random Fourier features of the in-part position (before projection to C channels)."""
ANGLE_FREQUENCIES = 8
"""Random Fourier features of the angle about a part's axis (before projection to C channels)."""
VIEWPOINT_FREQUENCIES = 8
"""Random Fourier features of the viewing direction (before projection to C channels)."""
DRIFT_FREQUENCIES = 64
"""Random Fourier features of the object's mean colour that the drift is drawn from."""
PATCH_NOISE_AT_ZERO_QUALITY = 0.6
"""Per-patch white-noise norm (relative to a unit code) at quality 0."""
SYMMETRIC_PAIRS: dict[str, str] = {"left_arm": "arm", "right_arm": "arm"}
"""Paired part names of the vocabulary and the name of the code they share."""
SIDED_PARTS = frozenset({"left_arm", "right_arm", "leg", "ear", "horn"})
"""Part names whose pieces come in mirror pairs (left/right): they carry the side cue."""
SIDE_SCALE_M = 0.02
"""Lateral distance from an object's midline at which the side cue reaches tanh(1) (m)."""
ALIAS_ELONGATED = ("leg", "handle")
"""What an elongated part-less object (a can, a bottle) resembles."""
ALIAS_COMPACT = ("head",)
"""What a compact part-less object (a ball, a block) resembles."""
DISTRACTOR_PART = PART_IDS["body"]
"""The one part of every household distractor and primitive."""


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-12)


def _blend(target: np.ndarray, own: np.ndarray, cosine: float) -> np.ndarray:
    """The unit vector of cosine ``cosine`` to unit ``target`` in the plane of ``target`` and ``own``."""
    if cosine <= 0.0:
        return own
    ortho = _unit(own - (own @ target) * target)
    return cosine * target + np.sqrt(max(1.0 - cosine ** 2, 0.0)) * ortho


class FixedCodes:
    """The stand-in model's fixed random 'weights', drawn from ``code_seed`` only."""

    def __init__(self, cfg: SyntheticBackboneConfig):
        if cfg.dim < 4:
            raise ValueError(f"synthetic backbone dim must be at least 4, got {cfg.dim}")
        self.dim = cfg.dim
        self.cfg = cfg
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
        # Drift: colour -> random Fourier features whose inner products approximate a Gaussian kernel of length
        # scale drift_colour_scale (frequencies N(0, 1 / scale^2)).
        self.drift_freqs = rng.normal(0.0, 1.0, size=(DRIFT_FREQUENCIES, 3)) / max(cfg.drift_colour_scale, 1e-6)
        self.drift_phase = rng.uniform(0, 2 * np.pi, size=DRIFT_FREQUENCIES)
        self.seed = cfg.code_seed
        self._role_cache: dict[tuple, np.ndarray] = {}

    def _named(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        digest = hashlib.sha256(f"{self.seed}:{key}".encode()).digest()
        return np.random.default_rng(int.from_bytes(digest[:8], "little")).normal(size=shape)

    def part_code(self, name: str) -> np.ndarray:
        """Unit code of a part name before any flaw: a function of the name alone (the shared vocabulary)."""
        return _unit(self._named(name, (self.dim,)))

    def paired_code(self, name: str) -> np.ndarray:
        """Unit code of a part name after symmetric-part confusion: paired sides share most of it."""
        c = self.cfg.symmetric_confusion
        if name not in SYMMETRIC_PAIRS or c <= 0.0:
            return self.part_code(name)
        shared = self.part_code(f"pair:{SYMMETRIC_PAIRS[name]}")
        sides = sorted(n for n, p in SYMMETRIC_PAIRS.items() if p == SYMMETRIC_PAIRS[name])
        # Gram-Schmidt of (shared, side codes) so that the sides' cosine is exactly c
        basis = [shared]
        for side in sides:
            v = self.part_code(side)
            for b in basis:
                v = v - (v @ b) * b
            basis.append(_unit(v))
        own = basis[1 + sides.index(name)]
        return np.sqrt(c) * shared + np.sqrt(1.0 - c) * own

    def side_code(self, name: str) -> np.ndarray:
        """Unit direction of the side cue of a mirror-paired part (one per pair): + on the left, - on the right."""
        return _unit(self._named(f"side:{SYMMETRIC_PAIRS.get(name, name)}", (self.dim,)))

    def drift_direction(self, name: str, rgb: np.ndarray) -> np.ndarray:
        """Unit drift of part ``name`` on an object of mean colour ``rgb`` (3,) in [0, 1] (not yet orthogonalised)."""
        phi = np.cos(self.drift_freqs @ np.asarray(rgb, np.float64) + self.drift_phase) * np.sqrt(2.0 / DRIFT_FREQUENCIES)
        proj = self._named(f"drift:{name}", (DRIFT_FREQUENCIES, self.dim))
        return _unit(phi @ proj)

    def alias_code(self, elongation: float) -> np.ndarray:
        """Unit code a part-less object resembles: elongation 1 -> mean of leg and handle, 0 -> head."""
        long_code = _unit(sum(self.paired_code(n) for n in ALIAS_ELONGATED))
        compact = _unit(sum(self.paired_code(n) for n in ALIAS_COMPACT))
        return _unit(elongation * long_code + (1.0 - elongation) * compact)

    def role_code(self, part: int, rgb: np.ndarray | None, elongation: float | None) -> np.ndarray:
        """Unit role code of part id ``part`` on an object of mean colour ``rgb``; ``elongation`` in [0, 1] marks a
        part-less object (None: an object with parts)."""
        key = (part, None if rgb is None else tuple(np.round(rgb, 6)), None if elongation is None else round(elongation, 6))
        if key in self._role_cache:
            return self._role_cache[key]
        name = PART_NAMES[part]
        code = self.paired_code(name)
        d = self.cfg.drift
        if d > 0.0 and rgb is not None:
            # paired sides drift together (one drift per pair), so the drift does not tell them apart
            drift = self.drift_direction(SYMMETRIC_PAIRS.get(name, name), rgb)
            code = np.sqrt(1.0 - d) * code + np.sqrt(d) * _unit(drift - (drift @ code) * code)
        if elongation is not None and self.cfg.distractor_aliasing > 0.0:
            code = _blend(self.alias_code(elongation), code, self.cfg.distractor_aliasing)
        code = _unit(code)
        if len(self._role_cache) > 4096:  # keys carry each scene's colours: keep the cache bounded
            self._role_cache.clear()
        self._role_cache[key] = code
        return code

    def viewpoint_code(self, directions: np.ndarray) -> np.ndarray:
        """(N, C) code of unit directions (N, 3) from the points to the camera (world frame)."""
        phi = np.cos(np.pi * directions @ self.view_freqs.T + self.view_phase) * np.sqrt(2.0 / VIEWPOINT_FREQUENCIES)
        return phi @ self.view_proj

    def position_code(self, along: np.ndarray, radial: np.ndarray) -> np.ndarray:
        """(N, C) code of normalised part-frame coordinates (N,), (N,)."""
        uv = np.stack([along, radial], axis=1)
        phi = np.cos(np.pi * uv @ self.position_freqs.T + self.position_phase) * np.sqrt(2.0 / POSITION_FREQUENCIES)
        return phi @ self.position_proj

    def angle_code(self, angle: np.ndarray) -> np.ndarray:
        """(N, C) code of angles about a part's axis (N,), normalised to [0, 1] (0: the dorsal side, 1: opposite).
        Drawn by name, not from the generator of the other codes, so those stay what they were."""
        freqs = self._named("angle:freqs", (ANGLE_FREQUENCIES,))
        phase = 2 * np.pi * (self._named("angle:phase", (ANGLE_FREQUENCIES,)) % 1.0)
        proj = self._named("angle:proj", (ANGLE_FREQUENCIES, self.dim)) / np.sqrt(self.dim)
        phi = np.cos(np.pi * angle[:, None] * freqs[None] + phase[None]) * np.sqrt(2.0 / ANGLE_FREQUENCIES)
        return phi @ proj


def _weighted_percentile(values: np.ndarray, weights: np.ndarray | None, q: float) -> float:
    """The ``q``-th percentile (0-100) of ``values`` (N,) under non-negative ``weights`` (N,): the first value whose
    cumulative weight reaches q% (None: all alike, numpy's interpolated percentile)."""
    if weights is None:
        return float(np.percentile(values, q))
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    k = int(np.searchsorted(cumulative, q / 100.0 * cumulative[-1]))
    return float(values[order][min(k, len(values) - 1)])


def part_frames(points: np.ndarray, object_ids: np.ndarray, part_ids: np.ndarray,
                weights: np.ndarray | None = None) -> dict[tuple[int, int], tuple]:
    """Frame of each (object, part) from its points: centroid, principal axis, half length, radial extent (m).

    ``weights`` (N,) weigh the points (surface samples: their areas; None: all
    alike) in the means, covariances and percentiles. The principal axis
    points from the part's centroid towards its object's centroid; for a part
    that holds its object's centroid (a one-part object) it points up.
    """
    w_all = np.ones(len(points)) if weights is None else np.asarray(weights, np.float64)
    frames = {}
    for obj in np.unique(object_ids[object_ids >= 1]):
        in_obj = object_ids == obj
        if w_all[in_obj].sum() <= 0:
            continue
        obj_centre = np.average(points[in_obj].astype(np.float64), axis=0, weights=w_all[in_obj])
        for part in np.unique(part_ids[in_obj]):
            sel = in_obj & (part_ids == part)
            p, w = points[sel].astype(np.float64), w_all[sel]
            w_pct = None if weights is None else w  # unweighted: numpy's interpolated percentiles, as before weights
            if len(p) < 3 or w.sum() <= 0:
                continue
            centre = np.average(p, axis=0, weights=w)
            _, vecs = np.linalg.eigh(np.cov((p - centre).T, aweights=w))
            axis = vecs[:, -1]
            along = (p - centre) @ axis
            half = max(_weighted_percentile(np.abs(along), w_pct, 98), 1e-3)
            towards = float((obj_centre - centre) @ axis)
            if abs(towards) > 0.05 * half:
                axis = axis if towards > 0 else -axis
            elif axis[2] < 0 or (axis[2] == 0 and axis[0] < 0):
                axis = -axis
            radial = np.linalg.norm((p - centre) - np.outer((p - centre) @ axis, axis), axis=1)
            frames[(int(obj), int(part))] = (centre, axis, half, max(_weighted_percentile(radial, w_pct, 98), 1e-3))
    return frames


def surface_frames(surfaces) -> dict[tuple[int, int], tuple]:
    """:func:`part_frames` of the simulator's labelled surfaces (:class:`~naf_bench.sensing.cameras.PartSurfaces`):
    each part's frame from its whole mesh at the object's true pose, area weighted."""
    return part_frames(surfaces.points, surfaces.object_ids, surfaces.part_ids, surfaces.areas)


def object_elongations(frames: dict) -> dict[int, float]:
    """Elongation in [0, 1] of each part-less object (its only part is "body"): principal half length over radial
    extent, minus 1, clipped; objects with named parts are left out."""
    parts_of: dict[int, set[int]] = {}
    for obj, part in frames:
        parts_of.setdefault(obj, set()).add(part)
    out = {}
    for obj, parts in parts_of.items():
        if parts == {DISTRACTOR_PART}:
            _, _, half, radial = frames[(obj, DISTRACTOR_PART)]
            out[obj] = float(np.clip(half / radial - 1.0, 0.0, 1.0))
    return out


def side_axes(frames: dict) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Midline point and left axis (unit, world frame) of each object with a head, a back and a belly.

    The left axis is (back - belly) x (head - back) of the parts' centroids:
    +y of every animal's object frame, upright or toppled (the monkey's back
    faces -x, a quadruped's +z). Objects without those parts get no side cue.
    """
    head, back, belly = PART_IDS["head"], PART_IDS["back"], PART_IDS["belly"]
    out = {}
    for obj in {o for o, _ in frames}:
        if all((obj, p) in frames for p in (head, back, belly)):
            c_head, c_back, c_belly = (frames[(obj, p)][0] for p in (head, back, belly))
            left = np.cross(c_back - c_belly, c_head - c_back)
            if np.linalg.norm(left) > 1e-9:
                out[obj] = (c_back, left / np.linalg.norm(left))
    return out


def reference_axes(frames: dict) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Dorsal and forward directions (unit, world frame) of each object with a head, a back and a belly: back - belly
    and head - back of the parts' centroids (a quadruped's up and forward; the sitting monkey's backward and up)."""
    head, back, belly = PART_IDS["head"], PART_IDS["back"], PART_IDS["belly"]
    out = {}
    for obj in {o for o, _ in frames}:
        if all((obj, p) in frames for p in (head, back, belly)):
            c_head, c_back, c_belly = (frames[(obj, p)][0] for p in (head, back, belly))
            dorsal, forward = c_back - c_belly, c_head - c_back
            if np.linalg.norm(dorsal) > 1e-9 and np.linalg.norm(forward) > 1e-9:
                out[obj] = (_unit(dorsal), _unit(forward))
    return out


WORLD_REFERENCE = (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
"""Dorsal and forward directions of objects without a head, a back and a belly (tools, distractors): world z and x."""


def axial_angle(rel: np.ndarray, axis: np.ndarray, reference: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Angles (N,) in [0, 1] (a half turn is 1) of offsets ``rel`` (N, 3) from a part's centre about its unit
    ``axis``, from the object's dorsal direction projected across the axis (its forward one where the axis runs
    nearly along the dorsal one, as a quadruped's legs do). Unsigned, so mirror points of mirror parts agree."""
    dorsal, forward = reference
    ref = dorsal - (dorsal @ axis) * axis
    if np.linalg.norm(ref) < 0.3:
        ref = forward - (forward @ axis) * axis
    if np.linalg.norm(ref) < 1e-6:
        return np.zeros(len(rel))
    ref = ref / np.linalg.norm(ref)
    across = rel - np.outer(rel @ axis, axis)
    cosine = (across @ ref) / np.linalg.norm(across, axis=1).clip(1e-9)
    return np.arccos(np.clip(cosine, -1.0, 1.0)) / np.pi


def clean_codes(points: np.ndarray, object_ids: np.ndarray, part_ids: np.ndarray, object_rgb: dict[int, np.ndarray],
                frames: dict, codes: FixedCodes, cfg: SyntheticBackboneConfig,
                camera_position: np.ndarray | None = None) -> np.ndarray:
    """Unit clean codes (N, C) of points (N, 3) with their object and part ids (table 0, background -1).

    ``object_rgb`` maps an object id to its mean colour in [0, 1] (drift and
    appearance; a missing object counts as grey); ``frames`` comes from
    :func:`part_frames`; ``camera_position`` (3,) (m), when given and
    ``cfg.view_shift`` is not 0, adds the viewpoint code of the direction towards it.
    """
    out = np.zeros((len(points), codes.dim))
    out[object_ids < 0] = codes.background
    out[object_ids == TABLE_OBJECT_ID] = codes.table
    elongation = object_elongations(frames)
    sides = side_axes(frames)
    references = reference_axes(frames) if cfg.angle_weight > 0.0 else {}
    # weak, geometric side cue of mirror-paired parts: what symmetric-part confusion leaves of it
    side_weight = cfg.position_weight * np.sqrt(max(1.0 - cfg.symmetric_confusion, 0.0))
    done = object_ids < 1
    for (obj, part), (centre, axis, half, radial_ext) in frames.items():
        sel = (object_ids == obj) & (part_ids == part)
        if not sel.any():
            continue
        done |= sel
        rel = points[sel].astype(np.float64) - centre
        along = np.clip(rel @ axis / half, -1.5, 1.5)
        radial = np.clip(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1) / radial_ext, 0.0, 1.5)
        rgb = object_rgb.get(obj, np.full(3, 0.5))
        code = cfg.part_weight * codes.role_code(part, rgb, elongation.get(obj)) + cfg.position_weight * codes.position_code(along, radial)
        if cfg.angle_weight > 0.0:
            angle = axial_angle(rel, axis, references.get(obj, WORLD_REFERENCE))
            code = code + cfg.angle_weight * codes.angle_code(angle)
        code = code + cfg.object_weight * (rgb - 0.5) @ codes.colour_proj
        if side_weight > 0.0 and obj in sides and PART_NAMES[part] in SIDED_PARTS:
            midline, left = sides[obj]
            side = np.tanh((points[sel].astype(np.float64) - midline) @ left / SIDE_SCALE_M)
            code = code + side_weight * side[:, None] * codes.side_code(PART_NAMES[part])[None, :]
        if camera_position is not None and cfg.view_shift:
            to_camera = np.asarray(camera_position, np.float64) - points[sel]
            to_camera /= np.linalg.norm(to_camera, axis=1, keepdims=True).clip(1e-9)
            code = code + cfg.view_shift * codes.viewpoint_code(to_camera)
        out[sel] = code
    # Object points whose part had too few points for a frame: role and appearance codes only.
    for obj, part in _pairs(object_ids[~done], part_ids[~done]):
        sel = ~done & (object_ids == obj) & (part_ids == part)
        out[sel] = role_only_code(obj, part, object_rgb, elongation, codes, cfg)
    return _unit(out).astype(np.float32)


def role_only_code(obj: int, part: int, object_rgb: dict, elongation: dict, codes: FixedCodes,
                   cfg: SyntheticBackboneConfig) -> np.ndarray:
    """Unit code of an object pixel without a 3D point (no position, no viewpoint): role and appearance."""
    rgb = object_rgb.get(obj, np.full(3, 0.5))
    return _unit(cfg.part_weight * codes.role_code(part, rgb, elongation.get(obj)) + cfg.object_weight * (rgb - 0.5) @ codes.colour_proj)


def _pairs(object_ids: np.ndarray, part_ids: np.ndarray) -> list[tuple[int, int]]:
    if len(object_ids) == 0:
        return []
    return [(int(o), int(p)) for o, p in np.unique(np.stack([object_ids, part_ids]).astype(np.int64), axis=1).T]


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


def _pooled_view(view: RGBDView, fg: np.ndarray, fg_codes: np.ndarray, codes: FixedCodes, patch: int) -> np.ndarray:
    """:func:`pool_patches` of the view's code image without building it: background and table by counts,
    the foreground pixels ``fg`` (H, W) with codes ``fg_codes`` (N, C) by a sparse sum."""
    H, W = fg.shape
    h, w = -(-H // patch), -(-W // patch)
    rows, cols = np.indices((H, W))
    cell = ((rows // patch) * w + cols // patch).ravel()
    n_all = np.bincount(cell, minlength=h * w).astype(np.float64)
    n_bg = np.bincount(cell, weights=(view.object_id < 0).ravel(), minlength=h * w)
    n_table = np.bincount(cell, weights=(view.object_id == TABLE_OBJECT_ID).ravel(), minlength=h * w)
    fg_cell = cell[fg.ravel()]
    summer = scipy.sparse.csr_matrix((np.ones(len(fg_cell)), (fg_cell, np.arange(len(fg_cell)))), shape=(h * w, len(fg_cell)))
    sums = summer @ fg_codes.astype(np.float64) + np.outer(n_bg, codes.background) + np.outer(n_table, codes.table)
    return (sums / n_all[:, None]).reshape(h, w, codes.dim)


def upsample_bilinear(grid: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W, C) bilinear upsampling of an (h, w, C) grid, as :meth:`FeatureMap.sample` reads it (PyTorch's
    ``align_corners=False``), separably: rows, then columns."""
    def taps(n_dst: int, n_src: int):
        src = np.maximum((np.arange(n_dst) + 0.5) * (n_src / n_dst) - 0.5, 0.0)
        i0 = np.minimum(np.floor(src).astype(np.int64), n_src - 1)
        return i0, np.minimum(i0 + 1, n_src - 1), (src - i0)

    (r0, r1, wr), (c0, c1, wc) = taps(shape[0], grid.shape[0]), taps(shape[1], grid.shape[1])
    wr, wc = wr.astype(grid.dtype), wc.astype(grid.dtype)
    rows = grid[r0] * (1 - wr)[:, None, None] + grid[r1] * wr[:, None, None]
    return rows[:, c0] * (1 - wc)[None, :, None] + rows[:, c1] * wc[None, :, None]


def _neighbour_mean(grid: np.ndarray) -> np.ndarray:
    """Mean of each cell's 3 x 3 neighbourhood (edges replicated) of an (h, w, C) grid."""
    padded = np.pad(grid, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = grid.shape[:2]
    return sum(padded[i:i + h, j:j + w] for i in range(3) for j in range(3)) / 9.0


def correlated_noise(shape: tuple[int, int], dim: int, sigma: float, scale_cells: float, rng: np.random.Generator) -> np.ndarray:
    """(h, w, C) Gaussian noise, bilinear between independent nodes every ``scale_cells`` cells, scaled so the mean
    squared vector norm is ``sigma`` squared."""
    h, w = shape
    step = max(float(scale_cells), 1.0)
    nodes = rng.normal(size=(int(np.ceil(h / step)) + 1, int(np.ceil(w / step)) + 1, dim))
    rows, cols = np.meshgrid(np.arange(h) / step, np.arange(w) / step, indexing="ij")
    r0, c0 = np.floor(rows).astype(int), np.floor(cols).astype(int)
    fr, fc = (rows - r0)[..., None], (cols - c0)[..., None]
    field = (nodes[r0, c0] * (1 - fr) * (1 - fc) + nodes[r0 + 1, c0] * fr * (1 - fc)
             + nodes[r0, c0 + 1] * (1 - fr) * fc + nodes[r0 + 1, c0 + 1] * fr * fc)
    rms = np.sqrt(np.mean(np.sum(field ** 2, axis=-1)))
    return field * (sigma / max(rms, 1e-12))


@BACKBONES.register
class SyntheticBackbone(Backbone):
    name = "synthetic"
    description = ("Offline stand-in for a 2D foundation model (not DINOv2): part-role, in-part position and object codes "
                   "from the renderer's segmentation, with DINOv2's flaws as settings (docs/features.md).")

    def __init__(self, cfg: FeatureConfig, device: str = "cpu"):
        super().__init__(cfg, device)
        s = self.scfg = cfg.synthetic
        if not 0.0 <= s.quality <= 1.0:
            raise ValueError(f"synthetic quality must lie in [0, 1], got {s.quality}")
        if s.patch_px < 1:
            raise ValueError(f"synthetic patch_px must be at least 1, got {s.patch_px}")
        for name in ("symmetric_confusion", "drift", "distractor_aliasing"):
            if not 0.0 <= getattr(s, name) <= 1.0:
                raise ValueError(f"synthetic {name} must lie in [0, 1], got {getattr(s, name)}")
        if not 0.0 <= s.boundary_bleed <= 2.0:
            raise ValueError(f"synthetic boundary_bleed must lie in [0, 2], got {s.boundary_bleed}")
        for name in ("view_noise", "view_shift", "drift_colour_scale", "view_noise_scale_patches"):
            if getattr(s, name) < 0.0:
                raise ValueError(f"synthetic {name} must not be negative, got {getattr(s, name)}")
        self.codes = FixedCodes(s)

    @property
    def dim(self) -> int:
        return self.scfg.dim

    def extract(self, views: list[RGBDView], rng: np.random.Generator) -> list[FeatureMap]:
        s = self.scfg
        fg_masks = [v.object_id >= 1 for v in views]
        with_depth = [fg & (v.depth > 0) for v, fg in zip(views, fg_masks)]
        pts = [_points(v, m) for v, m in zip(views, with_depth)]
        all_pts = np.concatenate(pts)
        all_obj = np.concatenate([v.object_id[m] for v, m in zip(views, with_depth)])
        all_part = np.concatenate([v.part_id[m] for v, m in zip(views, with_depth)])
        all_rgb = np.concatenate([v.rgb[m] for v, m in zip(views, with_depth)]).astype(np.float64) / 255.0
        # Part frames from the objects' own surfaces where the views carry them (the simulator's), so a surface
        # point's position code does not move with what the cameras see of its part; else from the views' points.
        surfaces = views[0].surfaces if views else None
        frames = surface_frames(surfaces) if surfaces is not None else part_frames(all_pts, all_obj, all_part)
        elongation = object_elongations(frames)
        object_rgb = {int(o): all_rgb[all_obj == o].mean(axis=0) for o in np.unique(all_obj)}
        patch_sigma = PATCH_NOISE_AT_ZERO_QUALITY * (1.0 - s.quality)
        maps = []
        for view, fg, depth_ok, p in zip(views, fg_masks, with_depth, pts):
            H, W = fg.shape
            # foreground codes, in the row-major order of the fg pixels
            fg_codes = np.empty((int(fg.sum()), self.dim), dtype=np.float32)
            in_fg_depth = depth_ok[fg]
            fg_codes[in_fg_depth] = clean_codes(p, view.object_id[depth_ok], view.part_id[depth_ok], object_rgb, frames,
                                                self.codes, s, view.camera.position)
            no_depth = ~in_fg_depth
            if no_depth.any():  # object pixels without valid depth (edge dropouts) still show the object
                obj_nd, part_nd = view.object_id[fg][no_depth], view.part_id[fg][no_depth]
                block = np.empty((int(no_depth.sum()), self.dim), dtype=np.float32)
                for obj, part in _pairs(obj_nd, part_nd):
                    block[(obj_nd == obj) & (part_nd == part)] = role_only_code(obj, part, object_rgb, elongation, self.codes, s)
                fg_codes[no_depth] = block
            b = s.boundary_bleed
            if b >= 1.0:
                grid = _pooled_view(view, fg, fg_codes, self.codes, s.patch_px)
                if b > 1.0:
                    grid = (2.0 - b) * grid + (b - 1.0) * _neighbour_mean(grid)
            else:
                grid = np.empty((H, W, self.dim), dtype=np.float32)
                grid[:] = self.codes.background
                grid[view.object_id == TABLE_OBJECT_ID] = self.codes.table
                grid[fg] = fg_codes
            noise = self._view_noise((-(-H // s.patch_px), -(-W // s.patch_px)), patch_sigma, rng)
            if b >= 1.0:
                if noise is not None:
                    grid = grid + noise
            else:  # full resolution: the pixel's own code mixed with the bilinearly read patch means, plus the noise
                coarse = b * _pooled_view(view, fg, fg_codes, self.codes, s.patch_px) if b > 0.0 else None
                if noise is not None:
                    coarse = noise if coarse is None else coarse + noise
                if coarse is not None:
                    grid *= np.float32(1.0 - b)
                    grid += upsample_bilinear(coarse.astype(np.float32), (H, W))
            maps.append(FeatureMap(np.ascontiguousarray(grid, dtype=np.float32), (H, W)))
        return maps

    def _view_noise(self, shape: tuple[int, int], patch_sigma: float, rng: np.random.Generator) -> np.ndarray | None:
        """Per-patch noise of one view (h, w, C): correlated field plus white noise; None when both are off."""
        s = self.scfg
        noise = None
        if s.view_noise > 0.0:
            noise = correlated_noise(shape, self.dim, s.view_noise, s.view_noise_scale_patches, rng)
        if patch_sigma > 0.0:
            white = rng.normal(0.0, patch_sigma / np.sqrt(self.dim), size=(*shape, self.dim))
            noise = white if noise is None else noise + white
        return noise


def _points(view: RGBDView, mask: np.ndarray) -> np.ndarray:
    """World points (N, 3) of a view's pixels ``mask`` (valid depth), row-major."""
    rows, cols = np.nonzero(mask)
    uv = np.stack([cols, rows], axis=1).astype(np.float64)
    return view.camera.back_project(uv, view.depth[rows, cols].astype(np.float64))
