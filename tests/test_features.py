"""Backbones, back-projection of pixel features, and SparseDFF's pruning and refinement."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from naf_bench.config import CameraConfig
from naf_bench.errors import NafBenchError
from naf_bench.features.backbones import BACKBONES, FeatureMap, make_backbone
from naf_bench.features.backproject import multiview_features, own_view_features, scene_features, visibility
from naf_bench.features.config import Dinov2BackboneConfig, FeatureConfig, SparseDFFConfig, SyntheticBackboneConfig
from naf_bench.features.dinov2 import IMAGENET_MEAN, IMAGENET_STD, resized_shape
from naf_bench.features.pointscenes import toy_scene
from naf_bench.features.sparsedff import (
    cross_view_agreement,
    cross_view_pairs,
    cross_view_votes,
    learning_rate_at,
    prune_by_votes,
    refine,
    train_refiner,
)
from naf_bench.features.synthetic import FixedCodes, clean_codes, part_frames, pool_patches
from naf_bench.objects.parts import part_id
from naf_bench.scene.camera_rig import camera_layout
from naf_bench.sensing.cameras import RGBDView
from naf_bench.sensing.pointcloud import PointCloud


# ---------------------------------------------------------------- feature maps


@pytest.mark.parametrize("grid_hw, image_hw", [((3, 4), (42, 56)), ((5, 7), (40, 61))], ids=["integer-ratio", "odd-ratio"])
def test_feature_map_sampling_equals_torch_bilinear_upsampling(grid_hw, image_hw):
    rng = np.random.default_rng(0)
    grid = rng.normal(size=(*grid_hw, 6)).astype(np.float32)
    fmap = FeatureMap(grid, image_hw)
    ref = torch.nn.functional.interpolate(torch.from_numpy(grid).permute(2, 0, 1)[None], size=image_hw,
                                          mode="bilinear", align_corners=False)[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(fmap.dense(), ref, atol=1e-5)


def test_pool_patches_averages_blocks_and_partial_edges():
    image = np.arange(5 * 3 * 1, dtype=np.float32).reshape(5, 3, 1)
    pooled = pool_patches(image, 2)
    assert pooled.shape == (3, 2, 1)
    assert pooled[0, 0, 0] == pytest.approx(np.mean([0, 1, 3, 4]))
    assert pooled[0, 1, 0] == pytest.approx(np.mean([2, 5]))  # right edge: one column
    assert pooled[2, 1, 0] == pytest.approx(14.0)  # bottom-right corner: one pixel


# ---------------------------------------------------------------- synthetic codes


def _two_animals():
    """Two objects, each with a 'head' and a 'tail' (ellipsoid point sets), offset from each other."""
    rng = np.random.default_rng(1)
    pts, obj, part = [], [], []
    for o, offset in [(1, (0.0, 0.0, 0.0)), (2, (0.4, 0.1, 0.0))]:
        for label, centre in [("head", (0.1, 0.0, 0.1)), ("tail", (-0.1, 0.0, 0.05))]:
            d = rng.normal(size=(200, 3))
            pts.append(np.asarray(centre) + np.asarray(offset) + 0.03 * d / np.linalg.norm(d, axis=1, keepdims=True) * [2, 1, 1])
            obj.append(np.full(200, o))
            part.append(np.full(200, part_id(label)))
    return np.concatenate(pts), np.concatenate(obj), np.concatenate(part)


def test_synthetic_codes_share_part_vocabulary_across_objects():
    cfg = SyntheticBackboneConfig.without_flaws(dim=48)  # drift off: the role code is the name's code on every object
    pts, obj, part = _two_animals()
    codes = clean_codes(pts, obj, part, {1: np.array([0.6, 0.4, 0.2]), 2: np.array([0.5, 0.5, 0.3])},
                        part_frames(pts, obj, part), FixedCodes(cfg), cfg)
    mean = {(o, p): codes[(obj == o) & (part == part_id(p))].mean(0) for o in (1, 2) for p in ("head", "tail")}
    cos = lambda a, b: float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))  # noqa: E731
    same_part = cos(mean[1, "head"], mean[2, "head"])
    other_part = cos(mean[1, "head"], mean[1, "tail"])
    assert same_part > 0.9 and same_part > other_part + 0.3


def test_synthetic_codes_tell_the_two_ends_of_a_part_apart():
    cfg = SyntheticBackboneConfig(dim=48)
    pts, obj, part = _two_animals()
    frames = part_frames(pts, obj, part)
    codes = clean_codes(pts, obj, part, {}, frames, FixedCodes(cfg), cfg)
    centre, axis, half, _ = frames[(1, part_id("head"))]
    head = (obj == 1) & (part == part_id("head"))
    along = (pts[head] - centre) @ axis / half
    near_end, far_end = codes[head][along > 0.7].mean(0), codes[head][along < -0.7].mean(0)
    assert axis @ (pts[obj == 1].mean(0) - centre) > 0  # the axis points towards the object's centroid
    assert float(near_end @ far_end / np.linalg.norm(near_end) / np.linalg.norm(far_end)) < 0.9


def _hand_made_views(shape=(48, 64), n_views=2, seed=0):
    """Views of a tilted plane (object 1, parts alternating by column) for the corner cameras, small images."""
    cams = camera_layout(CameraConfig(width_px=shape[1], height_px=shape[0]))[:n_views]
    rng = np.random.default_rng(seed)
    views = []
    for cam in cams:
        depth = np.full(shape, 1.2, dtype=np.float32) + 0.05 * np.linspace(0, 1, shape[1], dtype=np.float32)[None]
        obj = np.ones(shape, dtype=np.int32)
        obj[:, : shape[1] // 5] = -1
        depth[obj < 0] = 0.0
        part = np.where(np.arange(shape[1])[None] % 16 < 8, part_id("head"), part_id("tail")).astype(np.int16).repeat(shape[0], 0)
        views.append(RGBDView(cam, rng.integers(0, 255, (*shape, 3), dtype=np.uint8), depth, obj, part))
    return views


def test_synthetic_backbone_is_deterministic_and_quality_controls_noise():
    views = _hand_made_views()
    # patch pooling kept (boundary_bleed 1), every noise source off
    clean = make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws(boundary_bleed=1.0)))
    noisy = make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws(boundary_bleed=1.0, quality=0.3)))
    a = noisy.extract(views, np.random.default_rng(3))
    b = noisy.extract(views, np.random.default_rng(3))
    c = noisy.extract(views, np.random.default_rng(4))
    assert all(np.array_equal(x.grid, y.grid) for x, y in zip(a, b))
    assert not np.allclose(a[0].grid, c[0].grid)
    ref = clean.extract(views, np.random.default_rng(3))
    assert ref[0].grid.shape == (-(-48 // 14), -(-64 // 14), 48)
    np.testing.assert_allclose(ref[0].grid, clean.extract(views, np.random.default_rng(99))[0].grid)  # quality 1: no noise
    assert np.abs(a[0].grid - ref[0].grid).mean() > 0.01


def _toy_surface(n=400, seed=2):
    """Surface samples (object frame) of a two-part toy: an elongated 'tail' and a round 'head' (ellipsoids)."""
    rng = np.random.default_rng(seed)
    pts, part = [], []
    for label, centre, axes in [("tail", (-0.08, 0.0, 0.05), (0.06, 0.015, 0.015)), ("head", (0.05, 0.0, 0.08), (0.04, 0.035, 0.035))]:
        d = rng.normal(size=(n, 3))
        pts.append(np.asarray(centre) + d / np.linalg.norm(d, axis=1, keepdims=True) * axes)
        part.append(np.full(n, part_id(label)))
    return np.concatenate(pts), np.concatenate(part)


def test_weighted_part_frames_count_a_point_of_weight_two_as_two_points():
    pts, part = _toy_surface()
    obj = np.ones(len(pts), dtype=np.int32)
    w = np.where(np.arange(len(pts)) % 3 == 0, 2.0, 1.0)
    doubled = np.concatenate([pts, pts[w == 2.0]]), np.concatenate([part, part[w == 2.0]])
    weighted = part_frames(pts, obj, part, w)
    repeated = part_frames(doubled[0], np.ones(len(doubled[0]), dtype=np.int32), doubled[1])
    for key, (centre, axis, half, radial) in repeated.items():
        np.testing.assert_allclose(weighted[key][0], centre, atol=1e-12)
        assert abs(weighted[key][1] @ axis) == pytest.approx(1.0, abs=1e-9)
        assert weighted[key][2] == pytest.approx(half, rel=0.03) and weighted[key][3] == pytest.approx(radial, rel=0.03)
    plain = part_frames(pts, obj, part)
    np.testing.assert_allclose(part_frames(pts, obj, part, np.ones(len(pts)))[(1, part_id("head"))][0], plain[(1, part_id("head"))][0])


def test_with_frames_from_the_whole_surface_a_point_keeps_its_code_when_the_object_moves_and_is_half_hidden():
    """The synthetic backbone's frames from the simulator's surfaces (surface_frames): a surface point's clean code
    is a property of the object, not of its pose or of what the cameras see; frames estimated from the visible
    half of the object (the fallback for views without surfaces) move it."""
    cfg = SyntheticBackboneConfig.without_flaws(dim=48)
    codes = FixedCodes(cfg)
    pts, part = _toy_surface()
    obj = np.ones(len(pts), dtype=np.int32)
    yaw = np.deg2rad(70.0)
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    moved = pts @ rot.T + [0.05, -0.03, 0.0]
    rgb = {1: np.array([0.6, 0.4, 0.2])}
    area = np.ones(len(pts))
    at_rest = clean_codes(pts, obj, part, rgb, part_frames(pts, obj, part, area), codes, cfg)
    visible = moved[:, 0] > np.median(moved[:, 0])  # what cameras on one side would see of the moved toy
    from_surface = clean_codes(moved[visible], obj[visible], part[visible], rgb, part_frames(moved, obj, part, area), codes, cfg)
    np.testing.assert_allclose(from_surface, at_rest[visible], atol=1e-5)
    from_visible = clean_codes(moved[visible], obj[visible], part[visible], rgb,
                               part_frames(moved[visible], obj[visible], part[visible]), codes, cfg)
    assert np.linalg.norm(from_visible - at_rest[visible], axis=1).mean() > 0.05


def test_observed_views_carry_the_scenes_part_surfaces_at_the_objects_poses(primitives_clean):
    from naf_bench.sensing.observe import part_surfaces

    views, scene, cloud = primitives_clean.views, primitives_clean.scene, primitives_clean.cloud
    surfaces = views[0].surfaces
    assert surfaces is not None and all(v.surfaces is surfaces for v in views)
    assert set(np.unique(surfaces.object_ids)) == set(range(1, len(scene.objects) + 1))
    fresh = part_surfaces(scene)
    np.testing.assert_array_equal(fresh.points, surfaces.points)
    for i, placed in enumerate(scene.objects, start=1):
        mesh_area = sum(0.5 * np.linalg.norm(np.cross(*(p.vertices[p.faces[:, k]] - p.vertices[p.faces[:, 0]] for k in (1, 2))),
                                             axis=1).sum() for p in placed.model.parts)
        assert surfaces.areas[surfaces.object_ids == i].sum() == pytest.approx(mesh_area, rel=1e-9)
        seen = cloud.points[cloud.object_ids == i]
        if len(seen):  # the cloud the cameras saw of the object lies inside its surface's box (world frame, 1 cm slack)
            own = surfaces.points[surfaces.object_ids == i]
            assert (seen >= own.min(0) - 0.01).all() and (seen <= own.max(0) + 0.01).all(), placed.model.name


def test_the_synthetic_backbone_reads_its_part_frames_from_the_views_surfaces():
    from naf_bench.sensing.cameras import PartSurfaces

    views = _hand_made_views()
    backbone = make_backbone(FeatureConfig(synthetic=SyntheticBackboneConfig.without_flaws()))
    estimated = backbone.extract(views, np.random.default_rng(0))
    # surfaces that put the parts' frames elsewhere than the visible plane: the position codes change
    rng = np.random.default_rng(1)
    n = 300
    pts = rng.normal(size=(2 * n, 3)) * [0.1, 0.02, 0.02] + [0.0, 0.0, 0.5]
    surfaces = PartSurfaces(pts, np.ones(2 * n), np.ones(2 * n, np.int32),
                            np.repeat([part_id("head"), part_id("tail")], n).astype(np.int16))
    given = backbone.extract([dataclasses.replace(v, surfaces=surfaces) for v in views], np.random.default_rng(0))
    assert np.abs(given[0].grid - estimated[0].grid).max() > 0.05


# ---------------------------------------------------------------- back-projection


def _cloud_of(views, n_per_view=30, seed=0):
    rng = np.random.default_rng(seed)
    parts = []
    for v, view in enumerate(views):
        rows, cols = np.nonzero(view.depth > 0)
        pick = rng.choice(len(rows), n_per_view, replace=False)
        r, c = rows[pick], cols[pick]
        pts = view.camera.back_project(np.stack([c, r], 1).astype(float), view.depth[r, c].astype(float)).astype(np.float32)
        parts.append(PointCloud(pts, view.rgb[r, c], np.full(n_per_view, v, np.int16), np.stack([r, c], 1).astype(np.int32),
                                view.object_id[r, c], view.part_id[r, c]))
    return PointCloud.concatenate(parts)


def test_own_view_features_read_each_point_at_its_pixel():
    views = _hand_made_views()
    cloud = _cloud_of(views)
    rng = np.random.default_rng(0)
    maps = [FeatureMap(rng.normal(size=(4, 5, 3)).astype(np.float32), (48, 64)) for _ in views]
    own = own_view_features(cloud, maps)
    for i in range(len(cloud)):
        v = cloud.view_ids[i]
        np.testing.assert_allclose(own[i], maps[v].sample(cloud.pixels[i : i + 1, 0], cloud.pixels[i : i + 1, 1])[0], atol=1e-6)


def test_multiview_features_average_the_views_that_see_a_point_and_skip_occluded_ones():
    views = _hand_made_views()
    cam1 = views[1].camera
    # A point seen by view 1 only (view 0's depth images say something is in front of it there)
    target = np.array([[0.02, -0.01, 0.05]], dtype=np.float32)
    rng = np.random.default_rng(0)
    maps = [FeatureMap(rng.normal(size=(4, 5, 3)).astype(np.float32), (48, 64)) for _ in views]
    new_views = []
    for view in views:
        uv, z = view.camera.project(target.astype(float))
        depth = view.depth.copy()
        r, c = int(round(uv[0, 1])), int(round(uv[0, 0]))
        depth[r, c] = z[0]
        new_views.append(dataclasses.replace(view, depth=depth))
    occluded = [new_views[0], new_views[1]]
    d0 = occluded[0].depth.copy()
    uv0, z0 = occluded[0].camera.project(target.astype(float))
    d0[int(round(uv0[0, 1])), int(round(uv0[0, 0]))] = z0[0] - 0.1  # something 10 cm in front
    occluded[0] = dataclasses.replace(occluded[0], depth=d0)
    uv1, _ = cam1.project(target.astype(float))
    cloud = PointCloud(target, np.zeros((1, 3), np.uint8), np.array([1], np.int16),
                       np.array([[int(round(uv1[0, 1])), int(round(uv1[0, 0]))]], np.int32), np.ones(1, np.int32), np.ones(1, np.int16))
    seen0, rows0, cols0 = visibility(target, new_views[0], 0.01)
    assert seen0[0] and not visibility(target, occluded[0], 0.01)[0][0]
    both = multiview_features(cloud, new_views, maps, 0.01)
    expected = 0.5 * (maps[0].sample(rows0, cols0)[0] + maps[1].sample(cloud.pixels[:, 0], cloud.pixels[:, 1])[0])
    np.testing.assert_allclose(both[0], expected, atol=1e-6)
    only_own = multiview_features(cloud, occluded, maps, 0.01)
    np.testing.assert_allclose(only_own[0], maps[1].sample(cloud.pixels[:, 0], cloud.pixels[:, 1])[0], atol=1e-6)


def test_scene_features_normalise_and_keep_point_attributes():
    views = _hand_made_views()
    cloud = _cloud_of(views)
    sf = scene_features(cloud, views, make_backbone(FeatureConfig()), FeatureConfig(), np.random.default_rng(0))
    assert sf.view_features.shape == sf.fused_features.shape == (len(cloud), 48)
    np.testing.assert_allclose(np.linalg.norm(sf.fused_features, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(sf.view_ids, cloud.view_ids)
    with pytest.raises(ValueError, match="empty"):
        scene_features(cloud.select(np.zeros(len(cloud), bool)), views, make_backbone(FeatureConfig()), FeatureConfig(),
                       np.random.default_rng(0))


# ---------------------------------------------------------------- dinov2


@pytest.fixture(scope="module")
def tiny_dinov2(tmp_path_factory):
    from transformers import Dinov2Config, Dinov2Model

    torch.manual_seed(0)  # transformers' own initialiser draws from the global generator
    model = Dinov2Model(Dinov2Config(hidden_size=32, num_hidden_layers=2, num_attention_heads=2, intermediate_size=64,
                                     patch_size=14, image_size=56))
    folder = tmp_path_factory.mktemp("tiny-dinov2")
    model.save_pretrained(folder)
    return folder, model.eval()


def test_dinov2_backend_runs_end_to_end_on_a_tiny_random_model(tiny_dinov2):
    folder, reference = tiny_dinov2
    cfg = FeatureConfig(backbone="dinov2", dinov2=Dinov2BackboneConfig(local_path=str(folder), image_short_side_px=56))
    backbone = make_backbone(cfg)
    assert backbone.dim == 32
    views = _hand_made_views()
    maps = backbone.extract(views, np.random.default_rng(0))
    h_px, w_px = resized_shape(48, 64, 56, 14)
    assert (h_px % 14, w_px % 14) == (0, 0)
    assert maps[0].grid.shape == (h_px // 14, w_px // 14, 32) and maps[0].image_shape == (48, 64)
    # Same tokens as running the saved model by hand on the normalised, resized image
    img = (views[1].rgb.astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
    pix = torch.nn.functional.interpolate(torch.tensor(img, dtype=torch.float32).permute(2, 0, 1)[None], size=(h_px, w_px),
                                          mode="bilinear", align_corners=False, antialias=True)
    with torch.no_grad():
        tokens = reference(pixel_values=pix).last_hidden_state[0, 1:]
    np.testing.assert_allclose(maps[1].grid.reshape(-1, 32), tokens.numpy(), atol=1e-4)
    sf = scene_features(_cloud_of(views), views, backbone, cfg, np.random.default_rng(0))
    assert sf.dim == 32 and np.isfinite(sf.fused_features).all()
    # the simulator's labelled surfaces, where views carry them, are no input of a real model
    from naf_bench.sensing.cameras import PartSurfaces

    surfaces = PartSurfaces(np.zeros((3, 3)), np.ones(3), np.ones(3, np.int32), np.full(3, part_id("head"), np.int16))
    with_surfaces = backbone.extract([dataclasses.replace(v, surfaces=surfaces) for v in views], np.random.default_rng(0))
    assert all(np.array_equal(a.grid, b.grid) for a, b in zip(maps, with_surfaces))


def test_dinov2_missing_weights_raise_a_clear_error(tmp_path):
    cfg = FeatureConfig(backbone="dinov2", dinov2=Dinov2BackboneConfig(local_path=str(tmp_path / "nowhere")))
    with pytest.raises(NafBenchError, match="save_pretrained") as err:
        make_backbone(cfg)
    assert "local_path" in str(err.value) and "never downloads" in str(err.value)
    with pytest.raises(NafBenchError, match="variant"):
        make_backbone(FeatureConfig(backbone="dinov2", dinov2=Dinov2BackboneConfig(variant="vitg14")))


def test_cli_exits_2_when_dinov2_weights_are_absent(tmp_path):
    env = dict(os.environ, HF_HOME=str(tmp_path / "hf"), HF_HUB_OFFLINE="1", MUJOCO_GL="egl")
    proc = subprocess.run([sys.executable, "-m", "naf_bench", "field", "--task", "primitives", "--method", "dff",
                           "--backbone", "dinov2", "--out", str(tmp_path / "out")], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "DINOv2 weights" in proc.stderr and "save_pretrained" in proc.stderr
    assert not (tmp_path / "out").exists()  # nothing written before the error


def test_backbones_registry_lists_both():
    assert BACKBONES.names() == ["dinov2", "synthetic"]
    assert "not DINOv2" in BACKBONES.get("synthetic").description


# ---------------------------------------------------------------- SparseDFF pruning and refinement


def test_cross_view_votes_by_hand():
    # view 0: points a (0,0,0), b (0.5,0,0); view 1: c (0.01,0,0), d (0.02,0,0)
    pts = np.array([[0, 0, 0], [0.5, 0, 0], [0.01, 0, 0], [0.02, 0, 0]], dtype=np.float32)
    views = np.array([0, 0, 1, 1])
    # a's nearest in view 1 is c; b has none within 0.1 m; c's and d's nearest in view 0 are both a.
    np.testing.assert_array_equal(cross_view_votes(pts, views, 0.1), [2, 0, 1, 0])
    keep = prune_by_votes(pts, views, SparseDFFConfig(keep_fraction=0.5))
    np.testing.assert_array_equal(keep, [0, 2])


def test_pruning_removes_a_stray_cluster_seen_by_one_view():
    scene = toy_scene(np.random.default_rng(0)).features
    stray = np.random.default_rng(1).normal([0.6, 0.6, 0.3], 0.01, size=(40, 3)).astype(np.float32)
    pts = np.concatenate([scene.points, stray])
    views = np.concatenate([scene.view_ids, np.zeros(40, np.int16)])
    keep = prune_by_votes(pts, views, SparseDFFConfig())
    assert len(keep) == round(0.8 * len(pts))
    assert not np.isin(np.arange(len(scene.points), len(pts)), keep).any()


def _random_views(rng, n=300, views=3, side=0.05):
    """A small cloud in a cube of ``side`` m, its points spread over ``views`` views at random."""
    return rng.uniform(0, side, (n, 3)).astype(np.float32), rng.integers(0, views, n).astype(np.int16)


def test_cross_view_pairs_are_every_cross_view_pair_within_the_radius():
    pts, views = _random_views(np.random.default_rng(0))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    ii, jj = np.nonzero((d < 0.01) & (views[:, None] < views[None, :]))  # brute force, i in the lower view
    pairs = cross_view_pairs(pts, views, 0.01)
    assert len(pairs) > 100 and pairs.dtype == np.int64
    assert sorted(map(tuple, pairs)) == sorted(zip(ii.tolist(), jj.tolist()))
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    assert np.all(views[pairs[:, 0]] < views[pairs[:, 1]])  # never two points of one view
    assert np.all(np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1) < 0.01)
    # Far more than the one nearest partner per point and view pair the refinement used to get.
    assert len(pairs) > 1.5 * len(np.unique(pairs[:, 0]))
    assert cross_view_pairs(pts, np.zeros(len(pts), np.int16), 0.01).shape == (0, 2)


def test_cross_view_agreement_by_hand():
    # view 0: a (0,0,0), b (0.1,0,0); view 1: c (0.005,0,0) next to a, d (0.105,0,0) next to b.
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.005, 0, 0], [0.105, 0, 0]], dtype=np.float32)
    views = np.array([0, 0, 1, 1])
    good = np.array([[1, 0], [0, 1], [1, 0], [0, 1]], dtype=np.float32)  # a~c, b~d
    swapped = np.array([[1, 0], [0, 1], [0, 1], [1, 0]], dtype=np.float32)  # a~d, b~c
    half = np.array([[1, 0], [0, 1], [1, 0], [1, -0.1]], dtype=np.float32)  # a->c, c->a right; b->c, d->a wrong
    assert cross_view_agreement(pts, good, views, 0.01) == 1.0
    assert cross_view_agreement(pts, swapped, views, 0.01) == 0.0
    assert cross_view_agreement(pts, half, views, 0.01) == 0.5


def test_learning_rate_follows_the_exponential_schedule_and_the_log_records_it():
    rng = np.random.default_rng(0)
    s = toy_scene(rng, points_per_part=60).features
    cfg = SparseDFFConfig(iterations=25, learning_rate=1e-3, decay_every=10, decay_gamma=0.5, pairs_per_step=64)
    _, log = train_refiner([(s.points, s.view_features, s.view_ids)], cfg, torch.Generator().manual_seed(0))
    np.testing.assert_allclose(log["learning_rates"], [1e-3] * 10 + [5e-4] * 10 + [2.5e-4] * 5)
    assert [learning_rate_at(k, cfg) for k in (0, 9, 10, 19, 20)] == pytest.approx([1e-3, 1e-3, 5e-4, 5e-4, 2.5e-4])
    assert log["schedule"]["final_learning_rate"] == pytest.approx(2.5e-4)
    assert log["iterations"] == 25 and len(log["losses"]) == 25
    assert log["pairs"] == [len(cross_view_pairs(s.points, s.view_ids, cfg.positive_radius_m))]
    assert set(log["held_in_agreement"]) == {"raw", "refined"}
    with pytest.raises(ValueError, match="decay_every"):
        train_refiner([(s.points, s.view_features, s.view_ids)], dataclasses.replace(cfg, decay_every=0),
                      torch.Generator().manual_seed(0))


def test_refinement_training_is_deterministic_under_the_same_generator():
    rng = np.random.default_rng(0)
    data = [(s.points, s.view_features, s.view_ids) for s in (toy_scene(rng, points_per_part=60).features for _ in range(2))]
    cfg = SparseDFFConfig(iterations=15, pairs_per_step=64)
    (a, log_a), (b, log_b) = (train_refiner(data, cfg, torch.Generator().manual_seed(3)) for _ in range(2))
    assert log_a["losses"] == log_b["losses"]
    for (k, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(x, y), k
    _, log_c = train_refiner(data, cfg, torch.Generator().manual_seed(4))
    assert log_c["losses"] != log_a["losses"]


def test_sparsedff_refinement_raises_cross_view_agreement_on_held_out_scenes():
    rng = np.random.default_rng(0)
    cfg = SparseDFFConfig(iterations=300, learning_rate=1e-3, decay_every=20)  # short, to keep the test fast
    train = [toy_scene(rng).features for _ in range(3)]
    held_out = [toy_scene(rng).features for _ in range(2)]
    refiner, log = train_refiner([(s.points, s.view_features, s.view_ids) for s in train], cfg, torch.Generator().manual_seed(0))
    assert np.mean(log["losses"][-20:]) < np.mean(log["losses"][:20]) - 0.5
    assert log["held_in_agreement"]["refined"] > log["held_in_agreement"]["raw"]
    r = cfg.positive_radius_m
    before = np.mean([cross_view_agreement(s.points, s.view_features, s.view_ids, r) for s in held_out])
    after = np.mean([cross_view_agreement(s.points, refine(refiner, s.view_features), s.view_ids, r) for s in held_out])
    print(f"held-out cross-view agreement (nearest feature within 1 cm): raw {before:.3f}, refined {after:.3f}")
    assert after > before + 0.03
