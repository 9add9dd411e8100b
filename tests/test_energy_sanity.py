"""The energy sanity benchmark's pieces (benchmarks/bench_energy_sanity.py): flawless features, and the oracle
evaluated with the optimiser's own energy."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
import torch

from naf_bench.config import BenchConfig
from naf_bench.fields.config import IDWConfig
from naf_bench.fields.idw import IDWField
from naf_bench.hand.model import HandModel
from naf_bench.optim.config import OptimConfig
from naf_bench.optim.transfer import initial_params, transfer_grasp
from naf_bench.paths import PROJECT_ROOT

sys.path.insert(0, str(PROJECT_ROOT / "benchmarks"))
import bench_energy_sanity as sanity  # noqa: E402

CENTRE = np.array([0.05, -0.02, 0.06])


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


@pytest.fixture(scope="module")
def toy():
    """A random 16-d IDW field over a 10 cm cube of points around CENTRE."""
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.05, 0.05, (600, 3)) + CENTRE
    feats = rng.normal(size=(600, 16))
    return IDWField(pts, feats / np.linalg.norm(feats, axis=1, keepdims=True), IDWConfig()), pts


def test_flawless_switches_every_flaw_of_the_synthetic_backbone_off():
    syn = sanity.flawless(BenchConfig()).features.synthetic
    assert syn.quality == 1.0
    if hasattr(syn, "without_flaws"):
        assert syn == BenchConfig().features.synthetic.without_flaws()
    else:
        assert syn.viewpoint_weight == 0.0
    assert BenchConfig().features.synthetic.quality < 1.0  # the default keeps its flaws


def test_energy_at_gives_the_energy_the_optimiser_reports_for_its_own_restarts(hand, toy):
    field, pts = toy
    cfg = OptimConfig(restarts=3, steps=4)
    init = initial_params(hand, CENTRE, cfg, torch.Generator().manual_seed(1), n=1)
    target = field(hand.query_points(hand.forward(init))).detach()
    res = transfer_grasp(hand, field, target, pts, cfg, torch.Generator().manual_seed(0))
    total, terms, scale = sanity.energy_at(hand, field, target, pts, cfg, res.restart_params)
    np.testing.assert_allclose(total, res.restart_energies, rtol=1e-5)
    np.testing.assert_allclose(terms["feature"], res.restart_terms["feature"], rtol=1e-5)
    assert scale == pytest.approx(res.feature_scale)


def test_the_hand_whose_features_are_the_target_has_no_feature_energy_but_a_moved_one_has(hand):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.2, 0.2, (3000, 3)) + CENTRE  # a 40 cm cube: the whole hand among the points
    feats = rng.normal(size=(3000, 16))
    field = IDWField(pts, feats / np.linalg.norm(feats, axis=1, keepdims=True), IDWConfig())
    cfg = OptimConfig()
    _, rot, joints = hand.unpack(initial_params(hand, CENTRE, cfg, torch.Generator().manual_seed(2), n=1))
    palms = np.stack([CENTRE, CENTRE + [0.05, 0.0, 0.0]])
    params = hand.pack(palms, rot.expand(2, -1, -1), joints.expand(2, -1))
    target = field(hand.query_points(hand.forward(params[:1]))).detach()
    _, terms, _ = sanity.energy_at(hand, field, target, pts, cfg, params)
    assert terms["feature"][0] < 1e-6
    assert terms["feature"][1] > 0.02  # 5 cm away the query points read a blend of other points


@pytest.mark.parametrize("text, seeds", [("0-9", list(range(10))), ("3", [3]), ("0-2,7", [0, 1, 2, 7])])
def test_seed_lists_are_read_as_ranges_and_commas(text, seeds):
    assert sanity.parse_seeds(text) == seeds


def test_flawless_keeps_every_other_setting(hand):
    cfg = BenchConfig()
    out = sanity.flawless(cfg)
    assert dataclasses.replace(out, features=cfg.features) == cfg


def _featured(points, features, pos, quat):
    """A stand-in for a FeaturedScene: one target object (id 1) at pose (pos, quat) with these points and features."""
    from types import SimpleNamespace

    from naf_bench.scene.world import PlacedObject, Scene

    model = SimpleNamespace(name="toy")
    scene = Scene("toy", (PlacedObject(model, tuple(pos), tuple(quat), role="target"),), target="toy")
    feats = SimpleNamespace(points=points, fused_features=features, object_ids=np.ones(len(points), dtype=np.int32))
    return SimpleNamespace(sensed=SimpleNamespace(scene=scene), features=feats)


def test_same_point_change_is_zero_for_features_that_move_with_the_object_and_large_for_shuffled_ones():
    from naf_bench.geometry import quat_to_mat

    rng = np.random.default_rng(0)
    local = rng.uniform(-0.05, 0.05, (500, 3))
    feats = rng.normal(size=(500, 8))
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    quat = np.array([np.cos(0.6), 0.0, 0.0, np.sin(0.6)])  # 69 degrees about z
    demo = _featured(local, feats, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    moved = local @ quat_to_mat(quat).T + [0.1, -0.2, 0.0]
    same, unrelated = sanity.same_point_change(demo, _featured(moved, feats, (0.1, -0.2, 0.0), quat))
    assert same < 1e-6 and unrelated > 1.0
    shuffled, _ = sanity.same_point_change(demo, _featured(moved, feats[rng.permutation(500)], (0.1, -0.2, 0.0), quat))
    assert shuffled > 1.0
