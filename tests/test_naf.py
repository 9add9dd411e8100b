"""The Neural Attention Field: the decoder's symmetries and its bias, the fused autograd passes, cyclic MNN
keypoints, self-supervised training; the ``naf_idw_residual`` and ``dff_sharp`` controls."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from naf_bench.errors import NafBenchError
from naf_bench.features.config import SyntheticBackboneConfig
from naf_bench.features.pointscenes import toy_scene
from naf_bench.fields.base import Pretrained
from naf_bench.fields.config import DFFSharpConfig, FieldsConfig, IDWConfig, NAFConfig, NAFIDWResidualConfig
from naf_bench.fields.idw import farthest_point_sampling, idw_interpolate, thinned
from naf_bench.fields.naf import (
    BiasedAttention,
    DistanceIDW,
    NAFDecoder,
    augmented_points,
    cyclic_mnn,
    info_nce_pairs,
    keypoint_retrieval_accuracy,
    pretrain,
    training_set,
)
from naf_bench.fields.naf_idw_residual import IDWResidualDecoder, key_subset
from naf_bench.fields.naf_idw_residual import pretrain as residual_pretrain
from naf_bench.fields.registry import FIELDS

EPS = IDWConfig().eps_m2
SMALL = NAFConfig(anchor_points=48, layers=1)
"""Small, with one hidden block over anchors so that path is exercised too (the default has none)."""


def _decoder(cfg: NAFConfig = SMALL, dim: int = 32, seed: int = 0, trained_look: bool = True) -> NAFDecoder:
    dec = NAFDecoder(dim, cfg, EPS, torch.Generator().manual_seed(seed))
    if trained_look:  # the query projections start at zero; give them weights so every path is exercised
        g = torch.Generator().manual_seed(seed + 1)
        torch.nn.init.normal_(dec.final_q.weight, std=0.5, generator=g)
        if dec.final_pos is not None:
            torch.nn.init.normal_(dec.final_pos.weight, std=0.5, generator=g)
        with torch.no_grad():
            dec.raw_power.fill_(math.log(math.expm1(1.4)))
    return dec.eval()


@pytest.fixture(scope="module")
def scene():
    return toy_scene(np.random.default_rng(3), points_per_part=80, distractor=True).features


def _support(scene):
    keep = thinned(scene.points, IDWConfig())
    return torch.tensor(scene.points[keep]), torch.tensor(scene.fused_features[keep])


def _queries(x, n=40, off=0.02, seed=0):
    return x[:n] + off * torch.randn(n, 3, generator=torch.Generator().manual_seed(seed))


# ---------------------------------------------------------------- the decoder


def test_naf_is_unchanged_when_scene_and_queries_are_translated_together(scene):
    x, f = _support(scene)
    q = _queries(x)
    for cfg in (SMALL, dataclasses.replace(SMALL, position_axes="all", heads=2)):
        dec = _decoder(cfg)
        t = torch.tensor([0.31, -0.22, 0.07])
        with torch.no_grad():
            np.testing.assert_allclose(dec(q + t, x + t, f).numpy(), dec(q, x, f).numpy(), atol=1e-4)


def test_naf_change_under_rotation_is_measured(scene):
    """Relative positions along z only (the default): turning about the vertical changes nothing; a tilt does."""
    x, f = _support(scene)
    q = _queries(x)
    c, s = math.cos(0.7), math.sin(0.7)
    about_z = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    about_x = torch.tensor([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    for axes in ("vertical", "all", "none"):
        dec = _decoder(dataclasses.replace(SMALL, position_axes=axes))
        with torch.no_grad():
            base = dec(q, x, f)
            scale = float(base.norm(dim=1).mean())
            change = {name: float((dec(q @ r.T, x @ r.T, f) - base).norm(dim=1).mean()) / scale
                      for name, r in (("yaw", about_z), ("tilt", about_x))}
        print(f"position_axes={axes}: relative change under a 0.7 rad yaw {change['yaw']:.2e}, tilt {change['tilt']:.2e}")
        if axes in ("vertical", "none"):
            assert change["yaw"] < 1e-4
        if axes == "none":
            assert change["tilt"] < 1e-4  # distances only: fully rotation invariant


def test_zeroed_similarities_with_the_log_distance_bias_are_eq2(scene):
    """A check of the bias: no learned similarity and g = 1 (bias -log(d^2 + eps)) is inverse-distance weighting."""
    x, f = _support(scene)
    q = _queries(x)
    dec = _decoder(dataclasses.replace(SMALL, heads=2))
    dec.zero_similarities()
    with torch.no_grad():
        dec.raw_power.fill_(math.log(math.expm1(1.0)))
        np.testing.assert_allclose(dec(q, x, f).numpy(), idw_interpolate(q, x, f, EPS).numpy(), atol=1e-4)
        # and the neutral start (the default) is that too
        np.testing.assert_allclose(_decoder(trained_look=False)(q, x, f).numpy(), idw_interpolate(q, x, f, EPS).numpy(), atol=1e-4)


def test_attention_weights_sum_to_one_and_make_the_field(scene):
    x, f = _support(scene)
    q = _queries(x, 60)
    for heads in (1, 3):
        dec = _decoder(dataclasses.replace(SMALL, heads=heads, model_dim=24))
        with torch.no_grad():
            keys = dec.prepare(x, f)
            w = dec.attention_weights(q, keys)
            assert w.shape == (60, len(x)) and (w >= 0).all()
            np.testing.assert_allclose(w.sum(1).numpy(), 1.0, atol=1e-5)
            assert dec.attention_weights(q, keys, per_head=True).shape == (heads, 60, len(x))
            np.testing.assert_allclose((w @ f).numpy(), dec.query(q, keys).numpy(), atol=1e-5)
            np.testing.assert_allclose(dec.query(q, keys, chunk_pairs=7 * len(x)).numpy(), dec.query(q, keys).numpy(), atol=1e-5)


def test_fused_passes_have_the_gradients_of_their_formulas():
    g = torch.Generator().manual_seed(0)
    r = lambda *s: torch.randn(*s, dtype=torch.float64, generator=g)  # noqa: E731
    qc, xc = r(7, 3).requires_grad_(True), r(11, 3)
    p_aug = torch.cat([r(11, 4), torch.ones(11, 1, dtype=torch.float64)], dim=1).requires_grad_(True)
    aug = augmented_points(xc, 1e-3)
    assert torch.autograd.gradcheck(lambda a, b: DistanceIDW.apply(a, aug, xc, b, 1e-3), (qc, p_aug))
    values = r(11, 6)
    for heads in (1, 3):
        ld, qv, keys = r(7, 11).requires_grad_(True), r(heads, 7, 5).requires_grad_(True), r(heads, 11, 5).requires_grad_(True)
        power = (torch.rand(heads, dtype=torch.float64, generator=g) + 0.5).requires_grad_(True)
        mix = torch.softmax(r(heads, 7), 0).requires_grad_(True) if heads > 1 else None
        args = (ld, qv, keys, power) + ((mix,) if mix is not None else ())
        assert torch.autograd.gradcheck(lambda a, b, c, d, e=None: BiasedAttention.apply(a, b, c, d, e, values), args)
        assert torch.autograd.gradcheck(lambda a, d, *e: BiasedAttention.apply(a, None, None, d, e[0] if e else None, values),
                                        (ld, power) + ((mix,) if mix is not None else ()))


def test_decoder_gradients_match_the_plain_torch_reference(scene):
    x, f = _support(scene)
    dec = _decoder(dataclasses.replace(SMALL, heads=2))
    q = _queries(x, 30)
    weights = torch.arange(f.shape[1], dtype=torch.float32)
    grads = []
    for fused in (True, False):
        qq = q.clone().requires_grad_(True)
        dec.zero_grad()
        keys = dec.prepare(x, f)
        out = dec.query(qq, keys) if fused else dec.attention_weights(qq, keys) @ f
        (out * weights).sum().backward()
        grads.append([qq.grad] + [p.grad.clone() for p in dec.parameters() if p.grad is not None])
    assert len(grads[0]) == len(grads[1]) > 10
    for a, b in zip(*grads):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-3, atol=1e-4 * float(b.abs().max()) + 1e-6)


def test_decoder_is_permutation_equivariant_and_ignores_the_order_of_scene_points(scene):
    dec = _decoder()
    x, f = _support(scene)
    q = _queries(x, 50)
    perm = torch.randperm(50, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        np.testing.assert_allclose(dec(q[perm], x, f).numpy(), dec(q, x, f)[perm].numpy(), atol=1e-6)
    cfg = FieldsConfig(naf=SMALL, cache_dir="")
    pretrained = Pretrained("naf", dec)
    order = np.random.default_rng(0).permutation(len(scene))
    qb = torch.tensor(scene.points[None, :40] + 0.01)
    a = FIELDS.get("naf").build(scene, cfg, pretrained)(qb)
    b = FIELDS.get("naf").build(scene.select(order), cfg, pretrained)(qb)
    np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)


def test_naf_reads_the_same_support_as_dff(scene):
    big = toy_scene(np.random.default_rng(5), points_per_part=400, distractor=True).features
    cfg = FieldsConfig(idw=IDWConfig(max_support_points=700), cache_dir="")
    naf = FIELDS.get("naf").build(big, cfg, Pretrained("naf", _decoder()))
    dff = FIELDS.get("dff").build(big, cfg)
    assert len(naf.support_points) == 700
    np.testing.assert_array_equal(naf.support_points, dff.support_points)
    w = naf.attention_weights(torch.tensor(big.points[:5]))
    np.testing.assert_allclose(w.sum(1).numpy(), 1.0, atol=1e-5)


def test_decoder_output_is_a_differentiable_convex_combination_of_support_features(scene):
    dec = _decoder()
    x, f = _support(scene)
    q = (x[:20] + 0.03).requires_grad_(True)
    out = dec(q, x, f)
    out.sum().backward()
    assert torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0
    lo, hi = f.min(0).values, f.max(0).values  # a convex combination stays inside the features' box
    assert ((out >= lo - 1e-5) & (out <= hi + 1e-5)).all()


# ---------------------------------------------------------------- cyclic MNN


def test_cyclic_mnn_recovers_a_known_permutation_and_rejects_broken_cycles():
    rng = np.random.default_rng(0)
    base = torch.zeros(200, 24)
    base[:, :16] = torch.tensor(rng.normal(size=(200, 16)), dtype=torch.float32)
    perm1 = torch.tensor(rng.permutation(200))
    perm2 = torch.tensor(rng.permutation(200))
    scenes = [base, base[perm1], base[perm2]]  # row i of scene s is base[perm_s[i]]
    for chunk in (1 << 22, 300):  # whole products, or a few rows at a time: the same keypoints
        kp = cyclic_mnn(scenes, [0, 1, 2], k=1, chunk_pairs=chunk)
        assert len(kp) == 200
        inv1, inv2 = torch.argsort(perm1), torch.argsort(perm2)
        np.testing.assert_array_equal(kp[:, 1].numpy(), inv1[kp[:, 0]].numpy())
        np.testing.assert_array_equal(kp[:, 2].numpy(), inv2[kp[:, 0]].numpy())
    # Break 30 points' cycles: in scene 2 their features become orthogonal to every feature of the other scenes
    broken = np.sort(rng.choice(200, 30, replace=False))
    corrupted = scenes[2].clone()
    corrupted[inv2[broken]] = 0.0
    corrupted[inv2[broken], 16:] = torch.tensor(rng.normal(size=(30, 8)), dtype=torch.float32)
    for order in ([0, 1, 2], [2, 0, 1], [1, 2, 0]):  # the visiting order does not matter
        kp = cyclic_mnn([scenes[0], scenes[1], corrupted], order, k=1, chunk_pairs=500)
        assert set(kp[:, 0].tolist()) == set(range(200)) - set(broken.tolist())
        np.testing.assert_array_equal(kp[:, 2].numpy(), inv2[kp[:, 0]].numpy())


def test_cyclic_mnn_k_loosens_the_check():
    rng = np.random.default_rng(1)
    a = torch.tensor(rng.normal(size=(300, 8)), dtype=torch.float32)
    b = a + 0.6 * torch.tensor(rng.normal(size=(300, 8)), dtype=torch.float32)
    c = a + 0.6 * torch.tensor(rng.normal(size=(300, 8)), dtype=torch.float32)
    counts = [len(cyclic_mnn([a, b, c], [0, 1, 2], k)) for k in (1, 3, 10)]
    assert counts[0] < counts[1] < counts[2]
    with pytest.raises(ValueError, match="permutation"):
        cyclic_mnn([a, b], [0, 0])


def test_info_nce_is_low_for_matching_rows_and_high_for_shuffled_ones():
    x = torch.nn.functional.normalize(torch.randn(64, 16, generator=torch.Generator().manual_seed(0)), dim=1)
    matched = info_nce_pairs([x, x + 0.01], 0.05)
    shuffled = info_nce_pairs([x, x[torch.randperm(64, generator=torch.Generator().manual_seed(1))]], 0.05)
    assert matched < 0.1 < np.log(64) - 1 < shuffled


def test_pretraining_finds_more_keypoints_on_the_full_support_than_on_512_points():
    rng = np.random.default_rng(11)
    scenes = [(s.points, s.fused_features) for s in (toy_scene(rng, distractor=True).features for _ in range(4))]
    assert min(len(p) for p, _ in scenes) > 1000
    counts = {n: training_set(scenes, NAFConfig(), IDWConfig(max_support_points=n), torch.Generator().manual_seed(0)).keypoints
              for n in (512, 2048)}
    print(f"cyclic-MNN keypoints over 4 toy scenes: 512-point supports {counts[512]}, full supports {counts[2048]}")
    assert counts[2048] > 1.25 * counts[512]


# ---------------------------------------------------------------- training


@pytest.fixture(scope="module")
def trained_run():
    rng = np.random.default_rng(11)
    train = [toy_scene(rng, distractor=True).features for _ in range(4)]
    cfg = NAFConfig(iterations=40)
    decoder, log = pretrain([(s.points, s.fused_features) for s in train], cfg, IDWConfig(), torch.Generator().manual_seed(0))
    return cfg, decoder, log


def test_training_lowers_the_self_consistency_loss_and_logs_the_keypoints(trained_run):
    cfg, decoder, log = trained_run
    assert len(log["losses"]) == 40 and log["keypoints"] == log["train_keypoints"] + log["heldout_keypoints"]
    assert log["heldout_keypoints"] == int(0.2 * log["keypoints"]) and log["support_points"] == [1500] * 4
    first, last = np.mean(log["losses"][:5]), np.mean(log["losses"][-5:])
    print(f"NAF training loss: first 5 steps {first:.3f}, last 5 {last:.3f}; power g {decoder.power.tolist()}")
    assert last < first - 0.1


def test_training_log_reports_heldout_retrieval_for_the_decoder_and_for_idw(trained_run):
    """Measured, not assumed: on these toy scenes (and on the monkey scenes, docs/naf.md) the trained decoder
    retrieves held-out keypoints about as well as IDW on the same support, not clearly better."""
    _, _, log = trained_run
    r = log["heldout_retrieval"]
    print(f"held-out keypoint retrieval ({log['heldout_keypoints']} keypoints, {r['jitter_m'] * 1000:.0f} mm off): "
          f"decoder {r['decoder']:.3f}, untrained {r['untrained']:.3f}, IDW {r['idw']:.3f}, chance {r['chance']:.4f}")
    assert r["untrained"] == pytest.approx(r["idw"], abs=0.02)  # the neutral start is Eq. 2
    assert r["decoder"] > 10 * r["chance"] and r["idw"] > 10 * r["chance"]
    assert r["decoder"] > r["idw"] - 0.05


def test_training_is_deterministic_and_rejects_unusable_scenes():
    rng = np.random.default_rng(4)
    scenes = [(s.features.points, s.features.fused_features) for s in (toy_scene(rng, points_per_part=60) for _ in range(2))]
    cfg = NAFConfig(anchor_points=32, iterations=5)
    d1, l1 = pretrain(scenes, cfg, IDWConfig(), torch.Generator().manual_seed(0))
    d2, l2 = pretrain(scenes, cfg, IDWConfig(), torch.Generator().manual_seed(0))
    assert l1["losses"] == l2["losses"]
    for p1, p2 in zip(d1.state_dict().values(), d2.state_dict().values()):
        assert torch.equal(p1, p2)
    _, log = pretrain(scenes[:1], cfg, IDWConfig(), torch.Generator().manual_seed(0))  # one scene: split in two
    assert log["scenes"] == 2
    tiny = farthest_point_sampling(scenes[1][0], 3)  # three distinct points (the toy clouds repeat points seen twice)
    with pytest.raises(NafBenchError, match="keypoints"):  # a scene too small to share 4 keypoints with the other
        pretrain([scenes[0], (scenes[1][0][tiny], scenes[1][1][tiny])], dataclasses.replace(cfg, mnn_fraction=0.0), IDWConfig(),
                 torch.Generator().manual_seed(0))
    with pytest.raises(NafBenchError, match="feature size"):
        pretrain([scenes[0], (scenes[1][0], scenes[1][1][:, :8])], cfg, IDWConfig(), torch.Generator().manual_seed(0))
    with pytest.raises(NafBenchError, match="position_axes"):
        NAFDecoder(8, dataclasses.replace(cfg, position_axes="diagonal"), EPS, torch.Generator())


# ---------------------------------------------------------------- control: naf_idw_residual (the first decoder)


RSMALL = NAFIDWResidualConfig(key_points=300, anchor_points=48)


def _residual(cfg: NAFIDWResidualConfig = RSMALL, dim: int = 32, seed: int = 0, trained_look: bool = True) -> IDWResidualDecoder:
    dec = IDWResidualDecoder(dim, cfg, EPS, torch.Generator().manual_seed(seed))
    if trained_look:
        torch.nn.init.normal_(dec.final_q.weight, std=0.5, generator=torch.Generator().manual_seed(seed + 1))
    return dec.eval()


def _keys(scene, cfg=RSMALL):
    keep = key_subset(scene.points, cfg.key_points)
    return torch.tensor(scene.points[keep]), torch.tensor(scene.fused_features[keep])


def test_residual_decoder_keeps_its_symmetries(scene):
    dec = _residual()
    x, f = _keys(scene)
    q = x[:30] + 0.015
    c, s = np.cos(0.7), np.sin(0.7)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float32)
    move = lambda p: p @ rot.T + torch.tensor([0.1, -0.05, 0.02])  # noqa: E731
    with torch.no_grad():
        np.testing.assert_allclose(dec(move(q), move(x), f).numpy(), dec(q, x, f).numpy(), atol=1e-4)
        perm = torch.randperm(30, generator=torch.Generator().manual_seed(1))
        np.testing.assert_allclose(dec(q[perm], x, f).numpy(), dec(q, x, f)[perm].numpy(), atol=1e-6)
    pretrained = Pretrained("naf_idw_residual", dec)
    cfg = FieldsConfig(naf_idw_residual=RSMALL, cache_dir="")
    order = np.random.default_rng(0).permutation(len(scene))
    qb = torch.tensor(scene.points[None, :40] + 0.01)
    a = FIELDS.get("naf_idw_residual").build(scene, cfg, pretrained)(qb)
    b = FIELDS.get("naf_idw_residual").build(scene.select(order), cfg, pretrained)(qb)
    np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
    assert len(FIELDS.get("naf_idw_residual").build(scene, cfg, pretrained).support_points) == 300


def test_untrained_residual_decoder_is_inverse_distance_weighting_over_its_keys(scene):
    dec = _residual(trained_look=False)
    x, f = _keys(scene)
    q = x[:40] + 0.02 * torch.randn(40, 3, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        np.testing.assert_allclose(dec(q, x, f).numpy(), idw_interpolate(q, x, f, EPS).numpy(), atol=1e-4)


def test_residual_training_lowers_its_loss_and_keeps_correspondences():
    rng = np.random.default_rng(11)
    train = [toy_scene(rng, distractor=True).features for _ in range(4)]
    held = [toy_scene(rng, distractor=True).features for _ in range(2)]
    cfg = NAFIDWResidualConfig(key_points=512, anchor_points=64, iterations=40)
    decoder, log = residual_pretrain([(s.points, s.fused_features) for s in train], cfg, IDWConfig(), torch.Generator().manual_seed(0))
    assert len(log["losses"]) == 40 and log["keypoints"] >= 50
    assert np.mean(log["losses"][-5:]) < np.mean(log["losses"][:5]) - 0.05
    keys = [(torch.tensor(s.points[k]), torch.tensor(s.fused_features[k])) for s in held for k in [key_subset(s.points, 512)]]
    kp = cyclic_mnn([f for _, f in keys], [0, 1], cfg.mnn_k, unique=False)
    g = torch.Generator().manual_seed(123)
    qa, qb = (x[kp[:, i]] + 0.005 * torch.randn(len(kp), 3, generator=g) for i, (x, _) in enumerate(keys))
    accuracy = keypoint_retrieval_accuracy(lambda q: decoder(q, *keys[0]), lambda q: decoder(q, *keys[1]), qa, qb)
    assert accuracy > 20 / len(qa)


# ---------------------------------------------------------------- control: dff_sharp


def test_dff_sharp_learns_a_power_and_is_cached(tmp_path):
    rng = np.random.default_rng(11)
    # toys whose codes have no angle term: on them the best power is clearly not Eq. 2's 1 (with the angle code
    # these toys' features already tell their points apart and the learned power stays near 1)
    codes = SyntheticBackboneConfig(dim=32, quality=0.7, angle_weight=0.0)
    scenes = [toy_scene(rng, distractor=True, cfg=codes).features for _ in range(3)]
    cfg = FieldsConfig(dff_sharp=DFFSharpConfig(iterations=30), cache_dir=str(tmp_path))
    kind = FIELDS.get("dff_sharp")
    first = kind.load_or_pretrain(scenes[:2], cfg, seed=0)
    p = first.log["power"]
    print(f"dff_sharp learned p = {p:.3f} (1 is Eq. 2); held-out retrieval {first.log['heldout_retrieval']}")
    assert abs(p - 1.0) > 0.05 and len(first.log["powers"]) == 31 and first.log["powers"][0] == pytest.approx(1.0)
    second = kind.load_or_pretrain(scenes[:2], cfg, seed=0)
    assert second.from_cache and second.model.power.item() == pytest.approx(p)
    field = kind.build(scenes[2], cfg, second)
    q = torch.tensor(scenes[2].points[None, :30] + 0.01)
    # the learned power, exactly: IDW with weights (d^2 + eps)^-p
    x, f = torch.tensor(field.support_points), torch.tensor(scenes[2].fused_features)
    d2 = ((q[0][:, None] - x[None]) ** 2).sum(-1) + EPS
    w = d2 ** -p
    np.testing.assert_allclose(field(q)[0].numpy(), ((w @ f) / w.sum(1, keepdim=True)).numpy(), atol=1e-4)
    with pytest.raises(NafBenchError, match="power"):
        kind.build(scenes[2], cfg, None)
