"""The synthetic backbone's flaw model: each flaw is there when set and gone when off (docs/features.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from naf_bench.config import CameraConfig
from naf_bench.features.backbones import make_backbone
from naf_bench.features.backproject import visibility
from naf_bench.features.config import FeatureConfig, SyntheticBackboneConfig
from naf_bench.features.synthetic import FixedCodes, clean_codes, part_frames
from naf_bench.objects.parts import part_id
from naf_bench.scene.camera_rig import camera_layout
from naf_bench.sensing.cameras import RGBDView

DEFAULT = SyntheticBackboneConfig()
OFF = SyntheticBackboneConfig.without_flaws()
HORSE_RGB = np.array([0.50, 0.28, 0.15])
GIRAFFE_RGB = np.array([0.85, 0.66, 0.28])


def _cos(a, b) -> float:
    return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))


def _ellipsoid(centre, axes, n, rng):
    d = rng.normal(size=(n, 3))
    return np.asarray(centre) + d / np.linalg.norm(d, axis=1, keepdims=True) * np.asarray(axes)


def _mirror_arms_and_ball(rng):
    """Object 1: a torso, a head and two mirror-image arms (+-y); object 2: a ball (its only part "body")."""
    pts, obj, part = [], [], []
    for label, centre, axes in [("torso", (0, 0, 0.08), (0.05, 0.04, 0.07)), ("head", (0, 0, 0.18), (0.04, 0.04, 0.04)),
                                ("left_arm", (0, 0.08, 0.09), (0.015, 0.04, 0.015)),
                                ("right_arm", (0, -0.08, 0.09), (0.015, 0.04, 0.015))]:
        p = _ellipsoid(centre, axes, 300, rng)
        pts.append(p), obj.append(np.ones(len(p), int)), part.append(np.full(len(p), part_id(label)))
    ball = _ellipsoid((0.3, 0.0, 0.04), (0.04, 0.04, 0.04), 300, rng)
    pts.append(ball), obj.append(np.full(len(ball), 2)), part.append(np.full(len(ball), part_id("body")))
    return np.concatenate(pts), np.concatenate(obj), np.concatenate(part)


def _codes(cfg):
    pts, obj, part = _mirror_arms_and_ball(np.random.default_rng(0))
    rgb = {1: HORSE_RGB, 2: np.array([0.9, 0.8, 0.15])}
    return pts, obj, part, clean_codes(pts, obj, part, rgb, part_frames(pts, obj, part), FixedCodes(cfg), cfg)


def test_symmetric_confusion_makes_left_and_right_arm_features_close_and_off_tells_them_apart():
    pts, obj, part, on = _codes(DEFAULT)
    _, _, _, off = _codes(OFF)
    left, right = part == part_id("left_arm"), part == part_id("right_arm")
    assert _cos(on[left].mean(0), on[right].mean(0)) > 0.85  # shared code, mirror position codes
    assert _cos(off[left].mean(0), off[right].mean(0)) < 0.6
    codes = FixedCodes(DEFAULT)
    assert _cos(codes.paired_code("left_arm"), codes.paired_code("right_arm")) == pytest.approx(DEFAULT.symmetric_confusion, abs=1e-9)
    # a weak cue is left: the left arm's points are still nearer the left arm's mean code than the right arm's
    lm, rm = on[left].mean(0), on[right].mean(0)
    assert np.mean(on[left] @ lm / np.linalg.norm(lm)) > np.mean(on[left] @ rm / np.linalg.norm(rm))


def test_drift_makes_one_role_similar_but_not_equal_across_categories():
    drifted, clean = FixedCodes(DEFAULT), FixedCodes(OFF)
    back = part_id("back")
    cos = _cos(drifted.role_code(back, HORSE_RGB, None), drifted.role_code(back, GIRAFFE_RGB, None))
    assert 0.55 < cos < 0.95  # similar, not equal (about 1 - drift for unrelated paint)
    assert _cos(drifted.role_code(back, HORSE_RGB, None), drifted.role_code(back, HORSE_RGB + 0.005, None)) > 0.99  # lighting
    assert _cos(clean.role_code(back, HORSE_RGB, None), clean.role_code(back, GIRAFFE_RGB, None)) == pytest.approx(1.0)
    # the drifted role stays nearer its own role on the other object than any other role there
    others = [drifted.role_code(part_id(n), GIRAFFE_RGB, None) for n in ("head", "belly", "leg", "neck", "tail")]
    assert cos > max(_cos(drifted.role_code(back, HORSE_RGB, None), o) for o in others)


def test_distractor_aliasing_makes_a_ball_resemble_a_head():
    pts, obj, part, on = _codes(DEFAULT)
    _, _, _, off = _codes(OFF)
    ball, head = obj == 2, (obj == 1) & (part == part_id("head"))
    assert _cos(on[ball].mean(0), on[head].mean(0)) > 0.45
    assert _cos(off[ball].mean(0), off[head].mean(0)) < 0.3
    codes = FixedCodes(DEFAULT)
    # elongated part-less objects resemble legs and handles instead
    assert _cos(codes.role_code(part_id("body"), None, 1.0), codes.paired_code("leg")) > 0.35
    assert _cos(codes.role_code(part_id("body"), None, 0.0), codes.paired_code("head")) == pytest.approx(DEFAULT.distractor_aliasing)


def _plane_views(shape=(48, 64)):
    """Two corner views of a plane: background in the left fifth, object 1 (one part) elsewhere."""
    cams = camera_layout(CameraConfig(width_px=shape[1], height_px=shape[0]))[:2]
    views = []
    for cam in cams:
        depth = np.full(shape, 1.2, dtype=np.float32)
        obj = np.ones(shape, dtype=np.int32)
        obj[:, : shape[1] // 5] = -1
        depth[obj < 0] = 0.0
        views.append(RGBDView(cam, np.full((*shape, 3), 128, np.uint8), depth, obj, np.full(shape, part_id("head"), np.int16)))
    return views


def test_boundary_bleed_mixes_background_into_silhouette_pixels_and_off_keeps_them_clean():
    views = _plane_views()
    edge_col = 64 // 5  # the first object column
    bleed = make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws(boundary_bleed=1.0)))
    clean = make_backbone(FeatureConfig(synthetic=OFF))
    bg = bleed.codes.background
    f_bleed = bleed.extract(views, np.random.default_rng(0))[0].sample(np.array([20.0]), np.array([float(edge_col)]))[0]
    f_clean = clean.extract(views, np.random.default_rng(0))[0].sample(np.array([20.0]), np.array([float(edge_col)]))[0]
    inside = clean.extract(views, np.random.default_rng(0))[0].sample(np.array([20.0]), np.array([edge_col + 2.0]))[0]
    assert _cos(f_bleed, bg) > 0.6  # the patch holds mostly background
    assert _cos(f_clean, bg) < 0.5 and _cos(f_clean, inside) > 0.95  # its own code, like its object neighbour's
    double = make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws(boundary_bleed=2.0)))
    far = double.extract(views, np.random.default_rng(0))[0].sample(np.array([20.0]), np.array([27.0]))[0]
    near_only = bleed.extract(views, np.random.default_rng(0))[0].sample(np.array([20.0]), np.array([27.0]))[0]
    assert _cos(far, bg) > _cos(near_only, bg) + 0.05  # 2: the neighbouring patches bleed in too


def _shared_points(obs, n=300):
    """Interior object points seen by both view 0 and view 1 of an observation, with their pixels there."""
    cloud = obs.cloud
    seen = []
    for v in (0, 1):
        s, rows, cols = visibility(cloud.points, obs.views[v], 0.004)
        r, c = np.rint(rows).astype(int), np.rint(cols).astype(int)
        ok = s.copy()
        H, W = obs.views[v].depth.shape
        for dr, dc in ((-3, 0), (3, 0), (0, -3), (0, 3)):  # away from silhouettes
            rr, cc = np.clip(r + dr, 0, H - 1), np.clip(c + dc, 0, W - 1)
            ok &= obs.views[v].object_id[rr, cc] == cloud.object_ids
        seen.append((ok, rows, cols))
    both = np.flatnonzero(seen[0][0] & seen[1][0] & (cloud.object_ids >= 1))
    both = both[np.linspace(0, len(both) - 1, min(n, len(both))).astype(int)]
    return both, seen


def _per_view_features(backbone, obs, seed=0):
    both, seen = _shared_points(obs)
    maps = backbone.extract(obs.views, np.random.default_rng(seed))
    return [maps[v].sample(seen[v][1][both], seen[v][2][both]) for v in (0, 1)], both


def test_with_every_flaw_off_one_point_has_the_same_feature_from_two_cameras(primitives_clean):
    (f0, f1), both = _per_view_features(make_backbone(FeatureConfig(synthetic=OFF)), primitives_clean)
    assert len(both) > 50
    cos = np.sum(f0 * f1, axis=1) / np.linalg.norm(f0, axis=1) / np.linalg.norm(f1, axis=1)
    assert np.median(cos) > 0.995 and np.percentile(cos, 5) > 0.97


def test_view_inconsistency_makes_one_point_differ_between_cameras(primitives_clean):
    (f0, f1), _ = _per_view_features(make_backbone(FeatureConfig(synthetic=DEFAULT)), primitives_clean)
    cos = np.sum(f0 * f1, axis=1) / np.linalg.norm(f0, axis=1) / np.linalg.norm(f1, axis=1)
    assert np.median(cos) < 0.97
    # each part of it alone: the correlated noise field, and the view-dependent shift
    for part in (dict(view_noise=0.3), dict(view_shift=0.5)):
        (g0, g1), _ = _per_view_features(make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws(**part))),
                                         primitives_clean)
        c = np.sum(g0 * g1, axis=1) / np.linalg.norm(g0, axis=1) / np.linalg.norm(g1, axis=1)
        assert np.median(c) < 0.99, part


def test_flawed_features_are_deterministic_under_the_generator_and_flawless_ones_ignore_it():
    views = _plane_views()
    backbone = make_backbone(FeatureConfig(synthetic=DEFAULT))
    a, b = backbone.extract(views, np.random.default_rng(5)), backbone.extract(views, np.random.default_rng(5))
    c = backbone.extract(views, np.random.default_rng(6))
    assert all(np.array_equal(x.grid, y.grid) for x, y in zip(a, b))
    assert not np.allclose(a[0].grid, c[0].grid)
    clean = make_backbone(FeatureConfig(synthetic=OFF))
    x, y = clean.extract(views, np.random.default_rng(5)), clean.extract(views, np.random.default_rng(6))
    assert x[0].grid.shape == (48, 64, DEFAULT.dim)  # full resolution: no patch pooling
    assert all(np.array_equal(p.grid, q.grid) for p, q in zip(x, y))


def test_without_flaws_switches_off_every_flaw_and_keeps_other_settings():
    off = SyntheticBackboneConfig.without_flaws(dim=32)
    assert off.dim == 32 and off.quality == 1.0
    flaws = ("symmetric_confusion", "drift", "view_noise", "view_shift", "distractor_aliasing", "boundary_bleed")
    assert all(getattr(off, f) == 0.0 for f in flaws)
    assert all(getattr(DEFAULT, f) > 0.0 for f in flaws)
    with pytest.raises(ValueError, match="boundary_bleed"):
        make_backbone(FeatureConfig(synthetic=dataclasses.replace(DEFAULT, boundary_bleed=3.0)))


def test_the_angle_code_tells_the_top_of_a_part_from_its_side_and_mirror_parts_share_it():
    from naf_bench.features.synthetic import axial_angle

    axis = np.array([1.0, 0.0, 0.0])  # a quadruped's back: along its body; dorsal up, forward +x
    reference = (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    top, left, right, under = [0, 0, 0.05], [0, 0.05, 0], [0, -0.05, 0], [0, 0, -0.05]
    angles = axial_angle(np.array([top, left, right, under], dtype=float), axis, reference)
    np.testing.assert_allclose(angles, [0.0, 0.5, 0.5, 1.0], atol=1e-9)  # the sides share 0.5: mirror points agree
    # a leg runs along the dorsal direction: the angle is measured from the forward one instead
    leg = axial_angle(np.array([[0.05, 0, 0], [-0.05, 0, 0]]), np.array([0.0, 0.0, 1.0]), reference)
    np.testing.assert_allclose(leg, [0.0, 1.0], atol=1e-9)


def test_with_the_angle_code_the_top_and_the_side_of_a_part_differ_and_without_it_they_do_not():
    back = part_id("back")
    frames = {(1, back): (np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.1, 0.05)}  # no head or belly: world reference
    points = np.array([[0.02, 0.0, 0.04], [0.02, 0.04, 0.0]])  # the same along and radial, top and side
    ids, parts = np.array([1, 1]), np.array([back, back])

    def codes(weight):
        cfg = dataclasses.replace(SyntheticBackboneConfig.without_flaws(), angle_weight=weight)
        return clean_codes(points, ids, parts, {1: np.full(3, 0.5)}, frames, FixedCodes(cfg), cfg)

    without, with_angle = codes(0.0), codes(0.5)
    np.testing.assert_allclose(without[0], without[1], atol=1e-6)
    assert np.linalg.norm(with_angle[0] - with_angle[1]) > 0.05
