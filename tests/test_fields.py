"""Inverse-distance weighting (Eq. 2), farthest-point sampling, the field interface of every kind, the pre-training cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from naf_bench.errors import NafBenchError
from naf_bench.features.config import SparseDFFConfig
from naf_bench.features.pointscenes import toy_scene
from naf_bench.fields.base import cache_key
from naf_bench.fields.config import DFFSharpConfig, FieldsConfig, IDWConfig, NAFConfig, NAFIDWResidualConfig
from naf_bench.fields.idw import IDWField, farthest_point_sampling, idw_interpolate
from naf_bench.fields.pictures import FeaturePCA, field_at_points, pca_figure
from naf_bench.fields.registry import FIELDS

FAST = FieldsConfig(
    sparsedff=SparseDFFConfig(iterations=20),
    naf=NAFConfig(iterations=10, anchor_points=32),
    naf_idw_residual=NAFIDWResidualConfig(iterations=10, key_points=256, anchor_points=32),
    dff_sharp=DFFSharpConfig(iterations=10),
    cache_dir="",
)
"""Small settings so the interface tests run in seconds."""


@pytest.fixture(scope="module")
def scenes():
    rng = np.random.default_rng(7)
    return [toy_scene(rng, points_per_part=80).features for _ in range(3)]


# ---------------------------------------------------------------- Eq. 2


def test_idw_equals_eq2_by_hand():
    x = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]], dtype=torch.float64)
    f = torch.tensor([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]], dtype=torch.float64)
    q = torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    eps = 1e-12
    # query 1: squared distances 0.25, 0.25, 4.25 -> weights 4, 4, 1/4.25
    w1 = np.array([4.0, 4.0, 1 / 4.25])
    # query 2: squared distances 1, 2, 5 -> weights 1, 1/2, 1/5
    w2 = np.array([1.0, 0.5, 0.2])
    expected = np.stack([w1 @ f.numpy() / w1.sum(), w2 @ f.numpy() / w2.sum()])
    np.testing.assert_allclose(idw_interpolate(q, x, f, eps).numpy(), expected, rtol=1e-9)


def test_idw_returns_a_points_own_feature_at_that_point():
    rng = np.random.default_rng(0)
    x = torch.tensor(rng.uniform(-0.1, 0.1, (500, 3)), dtype=torch.float32)
    f = torch.tensor(rng.normal(size=(500, 8)), dtype=torch.float32)
    # the default eps leaves the point's own weight at ~99.8% of the total here; a smaller one makes it exact
    np.testing.assert_allclose(idw_interpolate(x[:50], x, f, IDWConfig().eps_m2).numpy(), f[:50].numpy(), atol=1e-2)
    np.testing.assert_allclose(idw_interpolate(x[:50], x, f, 1e-12).numpy(), f[:50].numpy(), atol=1e-3)  # float32 floor


def test_idw_gradients_match_autograd_and_chunking_changes_nothing():
    rng = np.random.default_rng(1)
    q = torch.tensor(rng.normal(size=(9, 3)), dtype=torch.float64, requires_grad=True)
    x = torch.tensor(rng.normal(size=(13, 3)), dtype=torch.float64, requires_grad=True)
    f = torch.tensor(rng.normal(size=(13, 4)), dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b, c: idw_interpolate(a, b, c, 1e-3, chunk_pairs=26), (q, x, f))
    whole = idw_interpolate(q, x, f, 1e-3, chunk_pairs=10 ** 6)
    chunked = idw_interpolate(q, x, f, 1e-3, chunk_pairs=13)  # one query a chunk
    np.testing.assert_allclose(whole.detach().numpy(), chunked.detach().numpy(), rtol=1e-12)


def test_idw_rejects_bad_shapes():
    with pytest.raises(ValueError, match="queries"):
        idw_interpolate(torch.zeros(4, 2), torch.zeros(3, 3), torch.zeros(3, 1), 1e-8)
    with pytest.raises(ValueError, match="feature rows"):
        idw_interpolate(torch.zeros(4, 3), torch.zeros(3, 3), torch.zeros(2, 1), 1e-8)


def test_farthest_point_sampling_spreads_points_and_ignores_their_order():
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 1, (2000, 3))
    idx = farthest_point_sampling(pts, 100)
    assert len(np.unique(idx)) == 100
    perm = rng.permutation(len(pts))
    again = farthest_point_sampling(pts[perm], 100)
    np.testing.assert_array_equal(np.sort(perm[again]), idx)
    spread = lambda p: np.sort(np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 9, axis=1)[:, 0].min()  # noqa: E731
    assert spread(pts[idx]) > 3 * spread(pts[rng.choice(len(pts), 100, replace=False)])
    np.testing.assert_array_equal(farthest_point_sampling(pts[:10], 50), np.arange(10))


# ---------------------------------------------------------------- one interface for every kind


@pytest.fixture(scope="module")
def trained(scenes):
    return {name: FIELDS.get(name).load_or_pretrain(scenes[:2], FAST, seed=0) for name in FIELDS.names()}


@pytest.mark.parametrize("kind", ["dff", "sparsedff", "naf", "naf_idw_residual", "dff_sharp"], ids=lambda k: k)
def test_every_field_maps_batched_queries_to_features_differentiably(kind, scenes, trained):
    scene = scenes[2]
    field = FIELDS.get(kind).build(scene, FAST, trained[kind])
    assert field.dim == scene.dim
    q = torch.tensor(scene.points[:60].reshape(3, 20, 3) + 0.01, requires_grad=True)
    out = field(q)
    assert out.shape == (3, 20, scene.dim) and out.dtype == torch.float32
    out.abs().sum().backward()
    assert torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0
    np.testing.assert_array_equal(field(q).detach().numpy(), out.detach().numpy())  # deterministic
    np.testing.assert_allclose(field(q[1:2]).detach().numpy(), out[1:2].detach().numpy(), atol=1e-5)  # batch rows independent
    with pytest.raises(NafBenchError, match=r"\(B, N, 3\)"):
        field(torch.zeros(20, 3))


def test_field_kinds_are_registered_with_descriptions():
    assert FIELDS.names() == ["dff", "dff_sharp", "naf", "naf_idw_residual", "sparsedff"]
    assert all(FIELDS.get(n).description for n in FIELDS.names())
    assert [n for n in FIELDS.names() if FIELDS.get(n).needs_pretraining] == ["dff_sharp", "naf", "naf_idw_residual", "sparsedff"]
    assert all(FIELDS.get(n).description.startswith("Control") for n in ("dff_sharp", "naf_idw_residual"))


def test_the_control_methods_are_registered_and_build_their_fields(scenes, trained):
    from naf_bench.config import BenchConfig
    from naf_bench.methods import METHODS

    cfg = dataclasses.replace(BenchConfig(), fields=FAST)
    for name in ("naf_idw_residual", "dff_sharp"):
        method = METHODS.get(name)
        assert method.field == name and "Control" in method.description and not method.uses_ground_truth
        field = method.build_field(scenes[2], cfg, trained[name])
        q = torch.tensor(scenes[2].points[:10] + 0.01)
        assert field(q[None]).shape == (1, 10, scenes[2].dim)
    for name in ("dff", "naf", "naf_idw_residual", "dff_sharp"):  # each exposes the weights that make its output
        field = FIELDS.get(name).build(scenes[2], FAST, trained[name])
        w = field.weights(q)
        assert w.shape == (10, len(field.support_points))
        np.testing.assert_allclose(w.sum(1).numpy(), 1.0, atol=1e-5)
        np.testing.assert_allclose((w.double() @ torch.tensor(_support_features(scenes[2], field), dtype=torch.float64)).numpy(),
                                   field(q[None])[0].detach().numpy(), atol=1e-4)


def _support_features(scene, field):
    """The fused features of the field's support points (every kind here reads a subset of the scene's points)."""
    index = {tuple(p): i for i, p in enumerate(scene.points.tolist())}
    return scene.fused_features[[index[tuple(p)] for p in field.support_points.tolist()]]


def test_dff_sparsedff_naf_and_dff_sharp_read_the_same_support():
    """The stated, equal support: every kind but the naf_idw_residual control interpolates from thinned(points, idw)."""
    big = toy_scene(np.random.default_rng(9), points_per_part=300).features
    cfg = dataclasses.replace(FAST, idw=IDWConfig(max_support_points=600))
    pre = {n: FIELDS.get(n).load_or_pretrain([big, big], cfg, seed=0) for n in ("naf", "dff_sharp")}
    supports = {n: FIELDS.get(n).build(big, cfg, pre.get(n)).support_points for n in ("dff", "naf", "dff_sharp")}
    assert len(supports["dff"]) == 600
    np.testing.assert_array_equal(supports["naf"], supports["dff"])
    np.testing.assert_array_equal(supports["dff_sharp"], supports["dff"])


def test_dff_interpolates_the_multiview_features(scenes):
    scene = scenes[0]
    field = FIELDS.get("dff").build(scene, FAST)
    np.testing.assert_allclose(field(torch.tensor(scene.points[None, :30]))[0].numpy(), scene.fused_features[:30], atol=5e-3)


def test_dff_thins_large_clouds_to_the_support_size(scenes):
    cfg = dataclasses.replace(FAST, idw=IDWConfig(max_support_points=100))
    assert len(FIELDS.get("dff").build(scenes[0], cfg).support_points) == 100


def test_sparsedff_prunes_refines_and_needs_its_refiner(scenes, trained):
    field = FIELDS.get("sparsedff").build(scenes[2], FAST, trained["sparsedff"])
    assert len(field.support_points) == round(0.8 * len(scenes[2]))
    with pytest.raises(NafBenchError, match="refiner"):
        FIELDS.get("sparsedff").build(scenes[2], FAST, None)
    with pytest.raises(NafBenchError, match="decoder"):
        FIELDS.get("naf").build(scenes[2], FAST, trained["sparsedff"])


# ---------------------------------------------------------------- the pre-training cache


@pytest.mark.parametrize("kind", ["sparsedff", "naf", "naf_idw_residual", "dff_sharp"], ids=lambda k: k)
def test_pretraining_is_cached_by_scenes_and_settings(kind, scenes, tmp_path):
    cfg = dataclasses.replace(FAST, cache_dir=str(tmp_path))
    first = FIELDS.get(kind).load_or_pretrain(scenes[:2], cfg, seed=0)
    assert not first.from_cache and first.cache_path.is_file()
    second = FIELDS.get(kind).load_or_pretrain(scenes[:2], cfg, seed=0)
    assert second.from_cache and second.cache_path == first.cache_path
    q = torch.tensor(scenes[2].points[None, :40] + 0.005)
    a = FIELDS.get(kind).build(scenes[2], cfg, first)(q)
    b = FIELDS.get(kind).build(scenes[2], cfg, second)(q)
    np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())
    assert second.log["losses"] == first.log["losses"]
    # Other scenes, another seed or other settings train anew
    assert not FIELDS.get(kind).load_or_pretrain(scenes[1:3], cfg, seed=0).from_cache
    assert not FIELDS.get(kind).load_or_pretrain(scenes[:2], cfg, seed=1).from_cache
    other = dataclasses.replace(cfg, sparsedff=SparseDFFConfig(iterations=21), naf=NAFConfig(iterations=11, anchor_points=32),
                                naf_idw_residual=NAFIDWResidualConfig(iterations=11, key_points=256, anchor_points=32),
                                dff_sharp=DFFSharpConfig(iterations=11))
    assert not FIELDS.get(kind).load_or_pretrain(scenes[:2], other, seed=0).from_cache
    # A damaged cache file is retrained and rewritten, never trusted
    first.cache_path.write_bytes(b"not a checkpoint")
    redone = FIELDS.get(kind).load_or_pretrain(scenes[:2], cfg, seed=0)
    assert not redone.from_cache and redone.log["losses"] == first.log["losses"]


def test_cache_key_depends_on_every_input():
    a = [np.zeros((3, 3), np.float32)]
    base = cache_key("naf", {"x": 1}, 0, [a])
    assert base != cache_key("naf", {"x": 2}, 0, [a])
    assert base != cache_key("naf", {"x": 1}, 1, [a])
    assert base != cache_key("dff", {"x": 1}, 0, [a])
    assert base != cache_key("naf", {"x": 1}, 0, [[np.ones((3, 3), np.float32)]])
    assert base == cache_key("naf", {"x": 1}, 0, [[np.zeros((3, 3), np.float32)]])


# ---------------------------------------------------------------- pictures


def test_pca_colours_span_the_range_and_the_figure_renders(scenes):
    scene = scenes[0]
    colours = FeaturePCA(scene.fused_features).colours(scene.fused_features)
    assert colours.shape == (len(scene), 3) and colours.dtype == np.uint8
    assert (colours.max(0) == 255).all() and (colours.min(0) == 0).all()
    field = IDWField(scene.points, scene.fused_features, IDWConfig())
    png = pca_figure(scene.points, scene.fused_features, field_at_points(field, scene.points), "toy")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- the `naf-bench field` command


def test_field_command_draws_the_pca_picture(tmp_path):
    import json

    from naf_bench.cli import main

    out = tmp_path / "field"
    rc = main(["field", "--task", "primitives", "--method", "dff", "--demo", "none", "--out", str(out),
               "--set", "fields.idw.max_support_points=512"])
    assert rc == 0
    assert (out / "field_pca.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "field.json").read_text())
    assert summary["method"] == "dff" and summary["backbone"] == "synthetic" and summary["support_points"] == 512
    assert not (out / "energy_slices.png").exists()


def test_field_command_rejects_bad_input_with_status_2(tmp_path, capsys):
    from naf_bench.cli import main

    assert main(["field", "--task", "primitives", "--method", "idw", "--out", str(tmp_path / "a")]) == 2
    assert "valid fields: dff, dff_sharp, naf, naf_idw_residual, sparsedff" in capsys.readouterr().err
    assert main(["field", "--task", "primitives", "--method", "naf", "--pretrain-seeds", "1,x", "--out", str(tmp_path / "b")]) == 2
    assert main(["field", "--task", "nosuchtask", "--method", "dff", "--out", str(tmp_path / "c")]) == 2
    assert main(["field", "--task", "primitives", "--method", "dff", "--backbone", "vit", "--out", str(tmp_path / "d")]) == 2
    assert not any((tmp_path / n).exists() for n in "abcd")


@pytest.mark.slow
def test_field_command_slices_the_demo_hands_energy(tmp_path):
    """With the committed primitives demo, in its own scene: the energy is lowest near the demo's palm."""
    import json

    from naf_bench.cli import main

    out = tmp_path / "field"
    assert main(["field", "--task", "primitives", "--method", "dff", "--out", str(out)]) == 0
    summary = json.loads((out / "field.json").read_text())
    assert summary["energy_slices"]["demo"] == "primitives_cylinder"
    assert (out / "energy_slices.png").is_file()
    assert summary["energy_slices"]["min"]["horizontal"] < 0.5 * summary["energy_slices"]["max"]["horizontal"]
