"""Grasp transfer's initialisation and the scale of its feature term (naf_bench.optim.transfer)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from naf_bench.errors import NafBenchError
from naf_bench.fields.config import IDWConfig
from naf_bench.fields.idw import IDWField
from naf_bench.hand.model import HandModel
from naf_bench.optim.config import OptimConfig
from naf_bench.optim.transfer import feature_scale, initial_params, transfer_grasp

CENTRE = np.array([0.05, -0.02, 0.06])


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def _palms(hand, cfg, n=200, seed=0):
    params = initial_params(hand, CENTRE, cfg, torch.Generator().manual_seed(seed), n=n)
    pos, rot, _ = hand.unpack(params)
    return pos.double().numpy(), rot.double().numpy()


def test_around_scene_start_puts_palms_20_to_30_cm_away_over_the_arms_half_facing_the_cloud(hand):
    cfg = OptimConfig()
    assert cfg.init == "around_scene"
    pos, rot = _palms(hand, cfg)
    offset = pos - CENTRE
    distance = np.linalg.norm(offset, axis=1)
    assert distance.min() >= cfg.init_distance_min_m - 1e-5 and distance.max() <= cfg.init_distance_max_m + 1e-5
    assert distance.max() - distance.min() > 0.08  # the whole band is used, not one radius
    elevation = np.degrees(np.arcsin(offset[:, 2] / distance))
    assert elevation.min() >= cfg.init_min_elevation_deg - 1e-3
    assert np.all(offset[:, 0] <= 1e-6)  # the arm's (-x) half of the table
    assert offset[:, 1].min() < -0.1 and offset[:, 1].max() > 0.1  # both sides of the arm's axis
    normal = -rot[:, :, 1]  # the palm normal is palm -y
    to_centre = -offset / distance[:, None]
    aim = np.degrees(np.arccos(np.clip((normal * to_centre).sum(1), -1, 1)))
    assert aim.max() <= cfg.init_aim_cone_deg + 0.5
    assert aim.mean() > 5.0  # aimed within a cone, not exactly


def test_the_above_start_is_the_released_optimisers_palm_down_start_above_the_cloud(hand):
    cfg = OptimConfig(init="above")
    top = 0.11
    params = initial_params(hand, CENTRE, cfg, torch.Generator().manual_seed(0), n=400, top_z=top)
    pos, rot, _ = (t.double().numpy() for t in hand.unpack(params))
    height = pos[:, 2] - top
    assert height.min() >= cfg.init_height_min_m - 1e-5 and height.max() <= cfg.init_height_max_m + 1e-5
    assert np.abs(pos[:, :2] - CENTRE[:2]).max() <= cfg.init_square_m / 2 + 1e-5
    assert np.abs(pos[:, :2] - CENTRE[:2]).max() > 0.4 * cfg.init_square_m  # the whole square is used
    np.testing.assert_allclose(-rot[:, :, 1], np.tile([0.0, 0.0, -1.0], (400, 1)), atol=1e-5)  # palm straight down
    heading = np.degrees(np.arctan2(rot[:, 1, 2], rot[:, 0, 2]))  # where the fingers point, about the vertical
    assert np.histogram(heading, bins=8, range=(-180, 180))[0].min() > 20  # free heading: every octant


def test_the_reference_search_settings_are_the_released_optimisers():
    # SparseDFF's released optimiser (optimize/alignment.py and its config.yaml): 10 hands, 300 iterations, Adam
    # 1e-2 on a cosine schedule, palms 20-30 cm above the cloud over a 20 cm square, a tilt prior of 0.1 per radian
    # beyond 24 deg of roll and 30 deg of pitch, query points jittered by 1 mm halved every step (the start itself
    # is not the default: docs/transfer.md)
    cfg = OptimConfig()
    assert cfg.init == "around_scene"
    assert (cfg.restarts, cfg.steps, cfg.lr, cfg.search) == (10, 300, 0.01, "standard")
    assert (cfg.init_height_min_m, cfg.init_height_max_m, cfg.init_square_m) == (0.20, 0.30, 0.20)
    assert (cfg.w_tilt, cfg.tilt_free_roll_deg, cfg.tilt_free_pitch_deg, cfg.query_jitter_m) == (0.1, 24.0, 30.0, 0.001)


def _rotation(axis, deg):
    """A palm-down hand (palm -y along world -z, fingers +z along world +x) turned by ``deg`` about world ``axis``."""
    from scipy.spatial.transform import Rotation

    palm_down = np.stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], axis=1)  # columns: hand x, y, z
    return torch.as_tensor(Rotation.from_rotvec(np.radians(deg) * np.asarray(axis, float)).as_matrix() @ palm_down)[None]


@pytest.mark.parametrize("axis, deg, want_roll, want_pitch", [
    ([0, 0, 1], 70.0, 0.0, 0.0), ([1, 0, 0], 40.0, 40.0, 0.0), ([0, 1, 0], -35.0, 0.0, 35.0)],
    ids=["heading-only", "roll-about-fingers", "pitch-fingers-up"])
def test_palm_roll_and_pitch_are_measured_from_palm_down(axis, deg, want_roll, want_pitch):
    from naf_bench.optim.transfer import palm_roll_pitch, tilt_prior

    rot = _rotation(axis, deg)
    roll, pitch = palm_roll_pitch(rot)
    assert abs(abs(math.degrees(float(roll))) - want_roll) < 1e-6 and abs(abs(math.degrees(float(pitch))) - want_pitch) < 1e-6
    cfg = OptimConfig()
    want = max(want_roll - cfg.tilt_free_roll_deg, 0.0) + max(want_pitch - cfg.tilt_free_pitch_deg, 0.0)
    assert float(tilt_prior(rot, cfg)) == pytest.approx(math.radians(want), abs=1e-9)


def test_the_thorough_search_runs_its_own_restarts_and_steps():
    cfg = OptimConfig(search="thorough")
    assert (cfg.search_restarts, cfg.search_steps) == (cfg.thorough_restarts, cfg.thorough_steps)
    assert (OptimConfig().search_restarts, OptimConfig().search_steps) == (10, 300)
    with pytest.raises(NafBenchError, match="optim.search must be one of standard, thorough"):
        OptimConfig(search="exhaustive")


def test_cone_start_keeps_the_narrow_start_of_demo_synthesis(hand):
    cfg = OptimConfig(init="cone")
    pos, rot = _palms(hand, cfg)
    np.testing.assert_allclose(np.linalg.norm(pos - CENTRE, axis=1), cfg.init_distance_m, atol=1e-5)
    approach = np.array([-math.cos(math.radians(cfg.init_elevation_deg)), 0.0, math.sin(math.radians(cfg.init_elevation_deg))])
    off_axis = np.degrees(np.arccos(np.clip((pos - CENTRE) @ approach / cfg.init_distance_m, -1, 1)))
    assert off_axis.max() <= cfg.init_cone_deg + 0.5


def test_initialisation_is_deterministic_under_the_same_generator(hand):
    a = _palms(hand, OptimConfig(), n=10, seed=3)
    b = _palms(hand, OptimConfig(), n=10, seed=3)
    c = _palms(hand, OptimConfig(), n=10, seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.allclose(a[0], c[0])


@pytest.mark.parametrize("bad", [{"init": "random"}, {"init_distance_min_m": 0.3, "init_distance_max_m": 0.2},
                                 {"init_half_azimuth_deg": 0.0}], ids=["unknown-mode", "min-above-max", "no-azimuth"])
def test_bad_initialisation_settings_are_refused_with_what_is_allowed(bad):
    with pytest.raises(NafBenchError, match="optim.init"):
        OptimConfig(**bad)


def _field(scale=1.0, n=600, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.05, 0.05, (n, 3)) + CENTRE
    feats = rng.normal(size=(n, 16))
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    return IDWField(pts, scale * feats, IDWConfig()), pts


def test_feature_scale_is_what_unrelated_points_differ_by_and_scales_with_the_features():
    field, pts = _field()
    s = feature_scale(field, pts)
    # two independent random unit 16-d vectors: E|a_c - b_c| = sqrt(2/16) * sqrt(2/pi) per channel, about 0.28
    assert abs(s - math.sqrt(2 / 16) * math.sqrt(2 / math.pi)) < 0.03
    assert feature_scale(_field(scale=10.0)[0], pts) == pytest.approx(10 * s, rel=1e-4)


def test_normalised_feature_term_makes_the_optimisation_blind_to_the_backbones_feature_scale(hand):
    cfg = OptimConfig(restarts=2, steps=3)
    results = []
    for scale in (1.0, 10.0):
        field, pts = _field(scale)
        target = field(torch.as_tensor(pts[:hand.query_points(hand.forward(initial_params(
            hand, CENTRE, cfg, torch.Generator().manual_seed(0), n=1))).shape[1]], dtype=torch.float32)[None]).detach()
        results.append(transfer_grasp(hand, field, target, pts, cfg, torch.Generator().manual_seed(0)))
    small, large = results
    assert large.feature_scale == pytest.approx(10 * small.feature_scale, rel=1e-4)
    assert large.terms["feature"] == pytest.approx(small.terms["feature"], rel=1e-3)
    np.testing.assert_allclose(large.position, small.position, atol=1e-5)
    raw = transfer_grasp(hand, field, target, pts, dataclasses.replace(cfg, normalise_feature_term=False),
                         torch.Generator().manual_seed(0))
    assert raw.feature_scale == 1.0


def test_the_tilt_prior_centred_on_the_demo_costs_nothing_at_the_demos_tilt_whatever_the_heading():
    from naf_bench.optim.transfer import palm_roll_pitch, tilt_prior

    cfg = OptimConfig()
    demo = _rotation([1, 0, 0], 60.0)  # a palm rolled 60 deg onto its side
    centre = tuple(float(a[0]) for a in palm_roll_pitch(demo))
    from scipy.spatial.transform import Rotation

    turned = torch.as_tensor(Rotation.from_rotvec([0.0, 0.0, np.radians(110.0)]).as_matrix() @ demo[0].numpy())[None]
    assert float(tilt_prior(turned, cfg, centre)) == pytest.approx(0.0, abs=1e-9)
    assert float(tilt_prior(turned, cfg)) == pytest.approx(math.radians(60.0 - cfg.tilt_free_roll_deg), abs=1e-6)
    with pytest.raises(NafBenchError, match="optim.tilt_centre must be one of demo, palm_down"):
        OptimConfig(tilt_centre="sideways")


def test_cloud_distance_is_the_nearest_points_distance_with_its_gradient():
    from naf_bench.optim.transfer import CloudDistance

    cloud = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    q = torch.tensor([[[0.0, 0.3, 0.4], [0.9, 0.0, 0.0]]], dtype=torch.float64, requires_grad=True)
    d = CloudDistance(cloud)(q)
    np.testing.assert_allclose(d.detach().numpy(), [[0.5, 0.1]], atol=1e-12)
    d.sum().backward()
    np.testing.assert_allclose(q.grad.numpy(), [[[0.0, 0.6, 0.8], [-1.0, 0.0, 0.0]]], atol=1e-12)


def test_the_free_space_term_charges_only_what_lies_farther_than_the_demos_points_beyond_the_slack():
    from naf_bench.optim.transfer import free_space_term

    demo = torch.tensor([[0.01, 0.05, 0.02]])
    hands = torch.tensor([[0.0, 0.0, 0.0],       # closer than the demo everywhere: free (E_pen's business)
                          [0.03, 0.07, 0.04],    # 2 cm farther at every point: within the slack
                          [0.33, 0.05, 0.02]])   # one point 32 cm farther: 30 cm beyond the slack, a third of the mean
    np.testing.assert_allclose(free_space_term(hands, demo, 0.02).numpy(), [0.0, 0.0, 0.1], atol=1e-6)


def test_the_free_space_term_pulls_a_hand_in_a_featureless_field_back_towards_the_cloud(hand):
    """Far from every point a field is flat, so only the free-space term can bring a hand that wandered off back."""
    from naf_bench.optim.transfer import CloudDistance

    pts = np.random.default_rng(0).normal(scale=0.03, size=(400, 3)) + CENTRE
    flat = lambda q: torch.zeros(*q.shape[:-1], 4, dtype=q.dtype)  # noqa: E731  a field with no signal anywhere
    start = initial_params(hand, CENTRE + np.array([0.0, 0.0, 0.6]), OptimConfig(), torch.Generator().manual_seed(0), n=2)
    far = CloudDistance(pts)(hand.query_points(hand.forward(start))).mean()
    demo = torch.full((1, hand.query_points(hand.forward(start[:1])).shape[1]), 0.02)
    cfg = OptimConfig(steps=60, w_tilt=0.0, query_jitter_m=0.0, normalise_feature_term=False, early_stop_tolerance=0.0)
    target = torch.zeros(1, demo.shape[1], 4)
    kept = transfer_grasp(hand, flat, target, pts, cfg, torch.Generator().manual_seed(0), start=start, demo_distances=demo)
    off = transfer_grasp(hand, flat, target, pts, dataclasses.replace(cfg, w_free_space=0.0),
                         torch.Generator().manual_seed(0), start=start, demo_distances=demo)
    pull = lambda r: float(CloudDistance(pts)(hand.query_points(hand.forward(r.restart_params))).mean())  # noqa: E731
    assert pull(kept) < float(far) - 0.2  # 60 steps at lr 0.01 move a palm about 0.3-0.6 m
    assert pull(off) == pytest.approx(float(far), abs=0.02)
    assert "free_space" in kept.terms and "free_space" not in off.terms


@pytest.mark.parametrize("posture", ["flat", "mid_range"])
def test_the_start_posture_puts_the_fingers_where_its_name_says(hand, posture):
    cfg = OptimConfig(init_joints=posture, init_joint_noise=0.0)
    _, _, joints = hand.unpack(initial_params(hand, CENTRE, cfg, torch.Generator().manual_seed(0), n=3))
    fraction = (joints.double() - hand.lower.double()) / (hand.upper.double() - hand.lower.double())
    if posture == "mid_range":  # the released optimiser's raw joints of 0 under the sigmoid: half-way everywhere
        np.testing.assert_allclose(fraction.numpy(), 0.5, atol=1e-5)
    else:  # flat where flat is inside the limits' margins, else as near as the margins allow
        flat = ((0.0 - hand.lower.double()) / (hand.upper.double() - hand.lower.double())).clamp(cfg.init_joint_margin, 1 - cfg.init_joint_margin)
        np.testing.assert_allclose(fraction.numpy(), flat.expand_as(fraction).numpy(), atol=1e-5)
    with pytest.raises(NafBenchError, match="optim.init_joints must be one of flat, mid_range"):
        OptimConfig(init_joints="curled")


def _documented_settings():
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "transfer.md").read_text()
    for line in doc.splitlines():
        if line.startswith("| `optim."):
            names_cell, value_cell = line.split("|")[1:3]
            yield (re.findall(r"`(?:optim\.)?(\w+)`", names_cell), re.findall(r"-?\d+(?:\.\d+)?", value_cell),
                   re.findall(r"`(\w+)`", value_cell))


@pytest.mark.parametrize("names, numbers, words", list(_documented_settings()),
                         ids=[",".join(n) for n, _, _ in _documented_settings()])
def test_the_search_settings_table_in_docs_states_the_defaults(names, numbers, words):
    cfg = OptimConfig()
    for name in names:
        default = getattr(cfg, name)
        if isinstance(default, str):
            assert default in words, f"docs/transfer.md gives {words} for {name}, the default is {default!r}"
        else:
            assert any(math.isclose(float(n), default) for n in numbers), \
                f"docs/transfer.md gives {numbers} for {name}, the default is {default}"
