"""The Neural Attention Field: decoder symmetries, cyclic MNN keypoints, and self-supervised training."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from naf_bench.features.pointscenes import toy_scene
from naf_bench.fields.base import Pretrained
from naf_bench.fields.config import FieldsConfig, IDWConfig, NAFConfig
from naf_bench.fields.idw import idw_interpolate
from naf_bench.fields.naf import NAFDecoder, cyclic_mnn, info_nce_pairs, key_subset, keypoint_retrieval_accuracy, pretrain
from naf_bench.fields.registry import FIELDS

SMALL = NAFConfig(key_points=300, anchor_points=48)


def _decoder(cfg: NAFConfig = SMALL, dim: int = 32, seed: int = 0, trained_look: bool = True) -> NAFDecoder:
    dec = NAFDecoder(dim, cfg, IDWConfig().eps_m2, torch.Generator().manual_seed(seed))
    if trained_look:  # the final projection starts at zero; give it weights so every path is exercised
        torch.nn.init.normal_(dec.final_q.weight, std=0.5, generator=torch.Generator().manual_seed(seed + 1))
    return dec.eval()


@pytest.fixture(scope="module")
def scene():
    return toy_scene(np.random.default_rng(3), points_per_part=80, distractor=True).features


def _keys(scene, cfg=SMALL):
    keep = key_subset(scene.points, cfg.key_points)
    return torch.tensor(scene.points[keep]), torch.tensor(scene.fused_features[keep])


def test_decoder_is_permutation_equivariant_over_queries(scene):
    dec = _decoder()
    x, f = _keys(scene)
    q = x[:50] + 0.02 * torch.randn(50, 3, generator=torch.Generator().manual_seed(0))
    perm = torch.randperm(50, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        np.testing.assert_allclose(dec(q[perm], x, f).numpy(), dec(q, x, f)[perm].numpy(), atol=1e-6)


def test_decoder_is_invariant_to_the_order_of_scene_points(scene):
    dec = _decoder()
    pretrained = Pretrained("naf", dec)
    cfg = FieldsConfig(naf=SMALL, cache_dir="")
    perm = np.random.default_rng(0).permutation(len(scene))
    q = torch.tensor(scene.points[None, :40] + 0.01)
    a = FIELDS.get("naf").build(scene, cfg, pretrained)(q)
    b = FIELDS.get("naf").build(scene.select(perm), cfg, pretrained)(q)
    np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
    # and on the decoder itself, keys given in another order
    x, f = _keys(scene)
    kperm = torch.randperm(len(x), generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        np.testing.assert_allclose(dec(q[0], x[kperm], f[kperm]).numpy(), dec(q[0], x, f).numpy(), atol=1e-5)


def test_decoder_is_unchanged_by_moving_the_whole_scene(scene):
    dec = _decoder()
    x, f = _keys(scene)
    q = x[:30] + 0.015
    c, s = np.cos(0.7), np.sin(0.7)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float32)
    move = lambda p: p @ rot.T + torch.tensor([0.1, -0.05, 0.02])  # noqa: E731
    with torch.no_grad():
        np.testing.assert_allclose(dec(move(q), move(x), f).numpy(), dec(q, x, f).numpy(), atol=1e-4)


def test_untrained_decoder_is_inverse_distance_weighting_over_its_keys(scene):
    dec = _decoder(trained_look=False)
    x, f = _keys(scene)
    q = x[:40] + 0.02 * torch.randn(40, 3, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        np.testing.assert_allclose(dec(q, x, f).numpy(), idw_interpolate(q, x, f, IDWConfig().eps_m2).numpy(), atol=1e-4)


def test_decoder_output_is_a_differentiable_convex_combination_of_key_features(scene):
    dec = _decoder()
    x, f = _keys(scene)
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
    kp = cyclic_mnn(scenes, [0, 1, 2], k=1)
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
        kp = cyclic_mnn([scenes[0], scenes[1], corrupted], order, k=1)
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


# ---------------------------------------------------------------- training


@pytest.fixture(scope="module")
def trained_run():
    rng = np.random.default_rng(11)
    train = [toy_scene(rng, distractor=True).features for _ in range(4)]
    held = [toy_scene(rng, distractor=True).features for _ in range(2)]
    cfg = NAFConfig(key_points=512, anchor_points=64, iterations=60)
    decoder, log = pretrain([(s.points, s.fused_features) for s in train], cfg, IDWConfig(), torch.Generator().manual_seed(0))
    untrained = NAFDecoder(train[0].dim, cfg, IDWConfig().eps_m2, torch.Generator().manual_seed(0))
    return cfg, decoder, untrained, log, train, held


def _keypoint_queries(scenes, cfg, jitter_m, seed=123):
    """Each scene's keys, and its cyclic-MNN keypoints (from raw features) as jittered queries."""
    keys = [(torch.tensor(s.points[k]), torch.tensor(s.fused_features[k]))
            for s in scenes for k in [key_subset(s.points, cfg.key_points)]]
    kp = cyclic_mnn([f for _, f in keys], list(range(len(keys))), cfg.mnn_k)
    g = torch.Generator().manual_seed(seed)
    return keys, [x[kp[:, i]] + jitter_m * torch.randn(len(kp), 3, generator=g) for i, (x, _) in enumerate(keys)]


def test_training_lowers_the_self_consistency_loss(trained_run):
    cfg, decoder, untrained, log, train, _ = trained_run
    assert len(log["losses"]) == 60 and log["keypoints"] >= 50
    keys, queries = _keypoint_queries(train, cfg, cfg.query_jitter_m)  # one fixed batch: every keypoint
    with torch.no_grad():
        before = float(info_nce_pairs([untrained(q, *k) for q, k in zip(queries, keys)], cfg.temperature))
        after = float(info_nce_pairs([decoder(q, *k) for q, k in zip(queries, keys)], cfg.temperature))
    print(f"NAF loss over all {len(queries[0])} training keypoints: untrained {before:.3f}, trained {after:.3f}")
    assert after < before - 0.08


def test_trained_outputs_keep_keypoint_correspondences_between_held_out_scenes(trained_run):
    cfg, decoder, _, _, _, held = trained_run
    keys, (qa, qb) = _keypoint_queries(held, cfg, 0.005)  # half a centimetre off the keypoints
    accuracy = keypoint_retrieval_accuracy(lambda q: decoder(q, *keys[0]), lambda q: decoder(q, *keys[1]), qa, qb)
    chance = 1.0 / len(qa)
    print(f"held-out keypoint retrieval: {accuracy:.3f} over {len(qa)} keypoints (chance {chance:.4f})")
    assert accuracy > 20 * chance


def test_training_is_deterministic_and_rejects_unusable_scenes():
    rng = np.random.default_rng(4)
    scenes = [(s.features.points, s.features.fused_features) for s in (toy_scene(rng, points_per_part=60) for _ in range(2))]
    cfg = NAFConfig(key_points=200, anchor_points=32, iterations=5)
    d1, l1 = pretrain(scenes, cfg, IDWConfig(), torch.Generator().manual_seed(0))
    d2, l2 = pretrain(scenes, cfg, IDWConfig(), torch.Generator().manual_seed(0))
    assert l1["losses"] == l2["losses"]
    for p1, p2 in zip(d1.state_dict().values(), d2.state_dict().values()):
        assert torch.equal(p1, p2)
    single, log = pretrain(scenes[:1], cfg, IDWConfig(), torch.Generator().manual_seed(0))  # one scene: split in two
    assert log["scenes"] == 2
    from naf_bench.errors import NafBenchError

    with pytest.raises(NafBenchError, match="keypoints"):  # a scene too small to share 4 keypoints with the other
        pretrain([scenes[0], (scenes[1][0][:3], scenes[1][1][:3])], dataclasses.replace(cfg, mnn_k=1), IDWConfig(),
                 torch.Generator().manual_seed(0))
    with pytest.raises(NafBenchError, match="feature size"):
        pretrain([scenes[0], (scenes[1][0], scenes[1][1][:, :8])], cfg, IDWConfig(), torch.Generator().manual_seed(0))
