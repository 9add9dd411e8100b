"""Baked fields (naf_bench.fields.baked): the same field as the exact one within the stated bounds, its gradient,
lazy baking, the exact field beyond the grids, the setting that switches paths; the early stop; the faster
farthest-point sampling picks the same points."""

import dataclasses

import numpy as np
import pytest
import torch

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.fields.baked import LEVEL_NAMES, BakedField, baked
from naf_bench.fields.config import BakeConfig, IDWConfig
from naf_bench.fields.idw import IDWField, farthest_point_sampling
from naf_bench.fields.registry import FIELDS


@pytest.fixture(scope="module")
def small_scene():
    """The primitives scene (seed 0) with synthetic features: a small real cloud."""
    from naf_bench.features.backbones import make_backbone
    from naf_bench.features.backproject import feature_rng, observation_features
    from naf_bench.scene.tasks import TASKS
    from naf_bench.sensing.observe import observe

    cfg = BenchConfig()
    observation = observe(TASKS.get("primitives"), 0, cfg)
    return observation_features(observation, make_backbone(cfg.features), cfg.features, feature_rng(0))


def _near_cloud_queries(points: np.ndarray, n: int, near_m: float, far_m: float, seed: int = 0) -> torch.Tensor:
    """``n`` points of the cloud moved ``near_m`` to ``far_m`` (uniform) in random directions."""
    rng = np.random.default_rng(seed)
    base = points[rng.integers(0, len(points), n)]
    offset = rng.normal(size=(n, 3))
    offset *= (near_m + rng.random((n, 1)) * (far_m - near_m)) / np.linalg.norm(offset, axis=1, keepdims=True)
    return torch.as_tensor(base + offset, dtype=torch.float32)


def _scale(field, points: np.ndarray) -> float:
    from naf_bench.optim.transfer import feature_scale

    return feature_scale(field, points)


@pytest.fixture(scope="module", params=["dff", "sparsedff"])
def exact_and_baked(request, small_scene):
    kind = request.param
    cfg = BenchConfig().fields
    cfg = dataclasses.replace(cfg, cache_dir="", sparsedff=dataclasses.replace(cfg.sparsedff, iterations=3))
    exact = FIELDS.get(kind).build(small_scene, cfg, FIELDS.get(kind).load_or_pretrain([small_scene], cfg))
    return exact, BakedField(exact, cfg.bake)


def _relative_errors(exact, field, queries) -> torch.Tensor:
    """Per query point: mean L1 difference over channels / the field's feature scale (what the energy divides by)."""
    with torch.no_grad():
        return (field.query(queries) - exact.query(queries)).abs().mean(1) / _scale(exact, exact.support_points)


def test_a_baked_field_agrees_with_its_exact_field_within_the_stated_bounds_off_the_surface(exact_and_baked):
    exact, field = exact_and_baked
    error = _relative_errors(exact, field, _near_cloud_queries(exact.support_points, 4000, 0.01, 0.3))
    # the acceptance bounds of the baked path: median at most 0.01, 99th percentile at most 0.05 of the field's scale
    assert float(error.median()) <= 0.01 and float(error.quantile(0.99)) <= 0.05, (float(error.median()), float(error.quantile(0.99)))


def _toy_field() -> IDWField:
    gen = torch.Generator().manual_seed(0)
    points = (torch.rand(300, 3, generator=gen) * 0.1).numpy()
    features = torch.randn(300, 5, generator=gen).numpy()
    return IDWField(points, features, IDWConfig())


def test_the_baked_gradient_is_the_gradient_of_the_trilinear_field():
    field = BakedField(_toy_field(), BakeConfig())
    queries = (torch.rand(200, 3, generator=torch.Generator().manual_seed(1)) * 0.5 - 0.2).requires_grad_(True)
    weights = torch.arange(1.0, 6.0)
    (field.query(queries) * weights).sum().backward()
    step = 1e-4
    numeric = torch.zeros_like(queries)
    with torch.no_grad():
        for axis in range(3):
            d = torch.zeros_like(queries)
            d[:, axis] = step
            numeric[:, axis] = ((field.query(queries + d) - field.query(queries - d)) * weights).sum(1) / (2 * step)
    error = (numeric - queries.grad).abs().max(1).values
    # central differences agree except where the step crosses a cell face (the field is piecewise trilinear)
    assert float((error < 1e-2 * queries.grad.abs().mean()).float().mean()) > 0.95


def test_nodes_are_baked_only_where_queries_go():
    field = BakedField(_toy_field(), BakeConfig())
    assert sum(field.stats()["nodes"].values()) == 0
    fine = field.levels["finest"]
    centre = fine.origin + fine.spacing * (torch.floor((torch.tensor([0.05, 0.05, 0.05]) - fine.origin) / fine.spacing) + 0.5)
    with torch.no_grad():
        field.query(centre[None])
    stats = field.stats()
    assert stats["nodes"] == {"finest": 8, "fine": 0, "mid": 0, "coarse": 0} and stats["queries"]["finest"] == 1
    with torch.no_grad():  # elsewhere in the same cell: nothing new to bake
        field.query((centre + 0.3 * fine.spacing)[None])
    assert field.stats()["nodes"]["finest"] == 8


def test_each_query_is_answered_by_the_finest_level_that_holds_it_and_the_exact_field_beyond():
    exact = _toy_field()
    cfg = BakeConfig()
    field = BakedField(exact, cfg)
    inside_finest = [0.05, 0.05, 0.05]
    fine_only = [0.05, 0.05, 0.1 + cfg.finest_band_m + 2 * cfg.fine_spacing_m]
    mid_only = [0.05, 0.05, 0.1 + cfg.fine_band_m + 2 * cfg.mid_spacing_m]
    coarse_only = [0.05, 0.05, 0.1 + cfg.mid_band_m + 2 * cfg.coarse_spacing_m]
    beyond = [0.05, 0.05, 0.1 + cfg.margin_m + 0.1]
    queries = torch.tensor([inside_finest, fine_only, mid_only, coarse_only, beyond], requires_grad=True)
    out = field.query(queries)
    assert field.stats()["queries"] == {"finest": 1, "fine": 1, "mid": 1, "coarse": 1, "exact": 1}
    # beyond the coarse box the answer is the exact field's, value and gradient
    far = queries[4:].detach().clone().requires_grad_(True)
    want = exact.query(far)
    torch.testing.assert_close(out[4:], want)
    out[4].sum().backward()
    want.sum().backward()
    torch.testing.assert_close(queries.grad[4:], far.grad)


def test_a_finest_band_of_zero_leaves_that_level_out():
    field = BakedField(_toy_field(), BakeConfig(finest_band_m=0.0))
    assert "finest" not in field.levels
    with torch.no_grad():
        field.query(torch.tensor([[0.05, 0.05, 0.05]]))
    stats = field.stats()
    assert stats["queries"]["finest"] == 0 and stats["queries"]["fine"] == 1 and stats["nodes"]["finest"] == 0


def test_the_gradient_is_the_same_when_another_query_comes_between_forward_and_backward():
    # backward reuses the forward's gathered corners only while no other gather has replaced them
    queries = (torch.rand(300, 3, generator=torch.Generator().manual_seed(2)) * 0.12 - 0.01)
    grads = []
    for interleave in (False, True):
        field = BakedField(_toy_field(), BakeConfig())
        q = queries.clone().requires_grad_(True)
        out = field.query(q)
        if interleave:
            with torch.no_grad():
                field.query(queries.flip(0) + 0.003)
        (out * torch.arange(1.0, 6.0)).sum().backward()
        grads.append(q.grad)
    torch.testing.assert_close(grads[0], grads[1])


def test_queries_that_all_lie_beyond_the_grids_get_the_exact_field_before_anything_is_baked():
    exact = _toy_field()
    field = BakedField(exact, BakeConfig())
    far = torch.tensor([[5.0, 5.0, 5.0], [-4.0, 2.0, 3.0]], requires_grad=True)
    out = field.query(far)
    assert sum(field.stats()["nodes"].values()) == 0 and field.stats()["queries"]["exact"] == 2
    torch.testing.assert_close(out, exact.query(far.detach()))
    out.sum().backward()
    assert torch.isfinite(far.grad).all()


def test_a_query_at_a_grid_node_reads_the_exact_feature_there():
    exact = _toy_field()
    field = BakedField(exact, BakeConfig())
    finest = field.levels["finest"]
    node = finest.node_positions(torch.tensor([finest.strides.sum().item() * 20]))
    with torch.no_grad():
        torch.testing.assert_close(field.query(node), exact.query(node), atol=1e-6, rtol=1e-5)


def test_the_bake_setting_switches_between_the_baked_and_the_exact_path():
    exact = _toy_field()
    assert isinstance(baked(exact, BakeConfig()), BakedField)
    assert baked(exact, BakeConfig(enabled=False)) is exact
    cfg = apply_overrides(BenchConfig(), ["fields.bake.enabled=false"])
    assert cfg.fields.bake.enabled is False and BenchConfig().fields.bake.enabled is True


def test_the_stage_reports_which_path_the_optimiser_read():
    from naf_bench.eval.stages import field_evaluation

    exact = _toy_field()
    assert field_evaluation(exact) == {"path": "exact"}
    report = field_evaluation(BakedField(exact, BakeConfig()))
    assert report["path"] == "baked" and set(report["nodes"]) == set(LEVEL_NAMES) and "bake_s" not in report


# -- the early stop ---------------------------------------------------------------------------------------------------


def _flat_energy_run(tolerance: float):
    from naf_bench.hand.model import hand_model_for
    from naf_bench.optim.transfer import initial_params, optimise_hands

    cfg = apply_overrides(BenchConfig(), ["optim.restarts=2", "optim.steps=60", f"optim.early_stop_tolerance={tolerance}"])
    hand = hand_model_for(cfg)
    init = initial_params(hand, np.zeros(3), cfg.optim, torch.Generator().manual_seed(0))

    def energy(state, step=None):  # a bowl reached quickly: the palm towards the origin
        total = (state.link_pos[:, 0] ** 2).sum(-1)
        return total, {"bowl": total}

    return optimise_hands(hand, init, energy, cfg.optim)


def test_the_optimisation_stops_early_once_every_restart_has_settled():
    stopped, full = _flat_energy_run(1e-3), _flat_energy_run(0.0)
    assert full.steps_run == 60
    assert stopped.steps_run < 60
    assert abs(stopped.energy - full.energy) < 1e-2


def test_demo_synthesis_runs_every_step(monkeypatch):
    from naf_bench.hand.model import hand_model_for
    from naf_bench.optim import synthesis

    seen = []

    class Stop(Exception):
        pass

    def capture(hand, init, energy, cfg):
        seen.append(cfg)
        raise Stop

    monkeypatch.setattr(synthesis, "optimise_hands", capture)
    monkeypatch.setattr(synthesis, "energy_for", lambda *a, **k: None)
    surface = type("Surface", (), {"part_points": np.zeros((4, 3))})()
    with pytest.raises(Stop):
        synthesis.synthesise_candidates(hand_model_for(BenchConfig()), surface, BenchConfig().synthesis,
                                        torch.Generator().manual_seed(0))
    # the demos and the oracle's candidates were made without the early stop; they must stay as they were
    assert seen[0].early_stop_tolerance == 0.0 and seen[0].steps == BenchConfig().synthesis.steps


# -- farthest-point sampling --------------------------------------------------------------------------------------------


def _reference_farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """The sampler as first written (one array of squared distances allocated per point chosen)."""
    p = points.astype(np.float64)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = int(np.argmax(((p - p.mean(axis=0)) ** 2).sum(1)))
    nearest = ((p - p[chosen[0]]) ** 2).sum(1)
    for k in range(1, count):
        chosen[k] = int(np.argmax(nearest))
        np.minimum(nearest, ((p - p[chosen[k]]) ** 2).sum(1), out=nearest)
    return np.sort(chosen)


@pytest.mark.parametrize("n,count", [(50, 10), (3000, 400)], ids=["small", "cloud"])
def test_farthest_point_sampling_picks_the_same_points_as_the_reference(n, count):
    points = (np.random.default_rng(3).random((n, 3)) * 0.4).astype(np.float32)
    np.testing.assert_array_equal(farthest_point_sampling(points, count), _reference_farthest_points(points, count))
