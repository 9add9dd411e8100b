"""Sanity check of the transfer energy (issue 14, item 5): with every feature flaw off, is the oracle grasp at the minimum?

In a same-object row (the demo grasps the very object instance the test scene holds) the demo grasp moved by the
true object pose (the oracle's grasp, :func:`naf_bench.methods.oracle.moved_demo_grasp`) is the true
correspondence, so with flawless features no hand should match the demo's features better. For each seed this
prints the oracle's feature and total energy in the method's field of the test scene (the same energy the
optimiser minimises, :func:`naf_bench.optim.transfer.transfer_grasp`) beside the lowest the optimiser finds from
``--restarts`` random starts, and whether the oracle's feature energy is within 5% of the lowest (the issue's
acceptance: in at least 9 of 10 seeds of each same-object row), and how far apart one physical point of the target
is in feature space between the demo scene and the test scene (near 0 for flawless features, whose part frames are
the object's own, :mod:`naf_bench.features.synthetic`; depth noise and the 3 mm matching radius leave a little).
It also starts the optimiser at the oracle
("local"): if that descent lowers the feature energy by more than 5%, the oracle is not even a local minimum.
``--target-only`` builds the test field over the target object's points alone (a diagnostic: what is left without
the distractors' share of Eq. 2's blend). Restarts run in batches of ``--batch``; about 2-5 min per 10 restarts
on one busy core.

    python benchmarks/bench_energy_sanity.py [--rows NAME ...] [--seeds 0-9] [--restarts 100] [--method dff] [--target-only]

Every stage is the trial pipeline's own (:func:`naf_bench.eval.trials.prepare_row`, :mod:`naf_bench.eval.stages`);
only the features are switched to flawless (:func:`flawless`). One torch thread.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch
from _common import benchmark_parser

TOLERANCE = 0.05
"""The oracle's feature energy may exceed the lowest found by this fraction (issue 14's acceptance)."""


def flawless(cfg):
    """``cfg`` with every flaw of the synthetic backbone off: ``SyntheticBackboneConfig.without_flaws()`` where it
    exists, else quality 1 (no patch noise, no per-view distortion) and no viewpoint code."""
    syn = cfg.features.synthetic
    syn = syn.without_flaws() if hasattr(syn, "without_flaws") else dataclasses.replace(syn, quality=1.0, viewpoint_weight=0.0)
    return dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, synthetic=syn))


def parse_seeds(text: str) -> list[int]:
    """"0-9" or "0,3,5" or "0-2,7" -> seeds."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def same_object_rows(rows, cfg) -> list:
    """The rows whose demo grasps the same object instance as the test scene's target (the oracle's same-object case)."""
    from naf_bench.eval.demos import load_demo
    from naf_bench.methods import GroundTruth
    from naf_bench.scene.tasks import scene_for

    out = []
    for row in rows:
        demo = load_demo(row.demo)
        demo_scene = scene_for(demo.task, demo.seed, cfg.world)
        test_scene = scene_for(row.test, row.seeds[0], cfg.world)
        if GroundTruth(test_scene, demo, demo_scene).same_object:
            out.append(row)
    return out


def from_params(hand, field_fn, target, scene_points, ocfg, params: torch.Tensor, steps: int = 0):
    """:func:`naf_bench.optim.transfer.transfer_grasp` started from hands ``params`` (B, 31) instead of its random
    restarts, for ``steps`` Adam steps (0: the energy at ``params`` itself)."""
    from naf_bench.optim.transfer import transfer_grasp

    return transfer_grasp(hand, field_fn, target, scene_points, dataclasses.replace(ocfg, steps=steps, restarts=len(params)),
                          torch.Generator().manual_seed(0), start=params)


def energy_at(hand, field_fn, target, scene_points, ocfg, params: torch.Tensor):
    """Total energy (B,), terms (feature normalised, physics unweighted; (B,) each) and feature scale of hands
    ``params`` (B, 31) under the transfer energy (:func:`from_params` for zero steps)."""
    res = from_params(hand, field_fn, target, scene_points, ocfg, params)
    return np.asarray(res.restart_energies), {k: np.asarray(v) for k, v in res.restart_terms.items()}, res.feature_scale


def target_only(featured):
    """The featured scene cut to its target object's points (the field then reads no distractor): a diagnostic that
    separates the features' own error at the true correspondence from the distractors' share of Eq. 2's blend."""
    from naf_bench.eval.stages import FeaturedScene

    scene = featured.sensed.scene
    keep = featured.features.object_ids == scene.object_index(scene.target)
    return FeaturedScene(featured.sensed, featured.features.select(keep), featured.seconds)


def target_in_object_frame(featured) -> tuple[np.ndarray, np.ndarray]:
    """The featured scene's target points in the target's own frame (its true pose; m) and their fused features."""
    from naf_bench.methods.oracle import object_pose

    scene = featured.sensed.scene
    index = scene.object_index(scene.target)
    pose = object_pose(scene.objects[index - 1])
    keep = featured.features.object_ids == index
    return (featured.features.points[keep] - pose[:3, 3]) @ pose[:3, :3], featured.features.fused_features[keep]


def same_point_change(demo, test, radius_m: float = 0.003) -> tuple[float, float]:
    """Mean fused-feature distance of one physical point of the target in two featured scenes (test points matched
    to the demo's nearest within ``radius_m`` in the object frame), and of two random target points of the test
    scene (what unrelated points differ by). With flawless features the first should be near 0."""
    from scipy.spatial import cKDTree

    (p_demo, f_demo), (p_test, f_test) = target_in_object_frame(demo), target_in_object_frame(test)
    dist, nearest = cKDTree(p_demo).query(p_test)
    near = dist < radius_m
    same = float(np.linalg.norm(f_test[near] - f_demo[nearest[near]], axis=1).mean()) if near.any() else float("nan")
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, len(f_test), (2, 2000))
    return same, float(np.linalg.norm(f_test[a] - f_test[b], axis=1).mean())


def measure_seed(ctx, seed: int, restarts: int, batch: int, only_target: bool = False, demo_featured=None) -> dict:
    """Oracle versus the optimiser's best (``restarts`` in batches of ``batch``) in the test scene of ``seed``, and
    where the optimiser goes when started at the oracle; ``only_target``: the field over the target's points only."""
    from naf_bench.eval import stages
    from naf_bench.methods.oracle import moved_demo_grasp

    t0 = time.perf_counter()
    sensed = stages.sense(stages.SceneRequest(ctx.row.test, int(seed)), ctx.cfg)
    featured = stages.features(sensed, ctx.backbone, ctx.cfg)
    same, unrelated = same_point_change(demo_featured, featured) if demo_featured is not None else (float("nan"),) * 2
    if only_target:
        featured = target_only(featured)
    scene_field = stages.field(featured, ctx.method, ctx.pretrained, ctx.cfg, ctx.device)
    truth = stages.ground_truth(sensed, ctx)
    position, rotation, joints = moved_demo_grasp(truth)
    hand, points = ctx.hand, featured.features.points
    oracle_params = hand.pack(position[None], rotation[None], joints[None])
    e_or, t_or, scale = energy_at(hand, scene_field.field, ctx.demo_features, points, ctx.cfg.optim, oracle_params)
    local = from_params(hand, scene_field.field, ctx.demo_features, points, ctx.cfg.optim, oracle_params, ctx.cfg.optim.steps)

    energies, feats, positions = [], [], []
    done = 0
    while done < restarts:  # batches of restarts, each drawn from its own generator (seed, batch number)
        n = min(batch, restarts - done)
        ocfg = dataclasses.replace(ctx.cfg.optim, restarts=n)
        generator = torch.Generator().manual_seed(int(seed) * 1000 + done // batch)
        res = ctx.method.transfer(hand, scene_field.field, ctx.demo_features, points, dataclasses.replace(ctx.cfg, optim=ocfg),
                                  generator)
        energies += list(res.restart_energies)
        feats += list(res.restart_terms["feature"])
        positions += list(hand.unpack(res.restart_params)[0].double().numpy())
        done += n
    energies, feats = np.asarray(energies, dtype=float), np.asarray(feats, dtype=float)
    best = int(np.argmin(energies)) if len(energies) else None
    nan = float("nan")
    return {
        "seed": int(seed), "oracle_feature": float(t_or["feature"][0]), "oracle_total": float(e_or[0]),
        "oracle_terms": {k: float(v[0]) for k, v in t_or.items()},
        "best_feature": float(feats.min()) if best is not None else nan,
        "best_total": float(energies[best]) if best is not None else nan,
        "palm_cm": float(100 * np.linalg.norm(positions[best] - position)) if best is not None else nan,
        "local_feature": float(local.terms["feature"]), "local_palm_cm": float(100 * np.linalg.norm(local.position - position)),
        "below_oracle_feature": int((feats < t_or["feature"][0]).sum()), "restarts": len(energies),
        "feature_scale": scale, "same_point": same, "unrelated": unrelated, "seconds": time.perf_counter() - t0,
    }


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_energy_sanity")
    parser.add_argument("--rows", nargs="*", default=None, help="Row names (default: every same-object row of the experiments).")
    parser.add_argument("--seeds", default="0-9", help='Seeds, e.g. "0-9" or "0,2,5".')
    parser.add_argument("--restarts", type=int, default=100)
    parser.add_argument("--batch", type=int, default=50, help="Restarts optimised together.")
    parser.add_argument("--method", default="dff")
    parser.add_argument("--steps", type=int, default=0, help="Adam steps (0: optim.steps).")
    parser.add_argument("--target-only", action="store_true", help="Diagnostic: the test field over the target's points only.")
    args = parser.parse_args()

    from naf_bench.config import BenchConfig
    from naf_bench.eval import stages
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.trials import prepare_row

    torch.set_num_threads(1)
    cfg = flawless(BenchConfig())
    if args.steps:
        cfg = dataclasses.replace(cfg, optim=dataclasses.replace(cfg.optim, steps=args.steps))
    exp = load_experiments()
    rows = [exp.row(n) for n in args.rows] if args.rows else same_object_rows(exp.rows, cfg)
    seeds = parse_seeds(args.seeds)
    print(f"features: {cfg.features.synthetic}")
    print(f"method {args.method}, {args.restarts} random restarts + 1 from the oracle, x {cfg.optim.steps} steps, seeds {seeds}"
          + (", field over the target's points only" if args.target_only else ""))
    print("best: lowest over the random restarts; palm cm: best-total palm to oracle palm; n<orc: random restarts with a lower feature "
          "energy than the oracle; local: the optimiser started at the oracle (its feature energy, its palm's move)")
    head = (f"{'row':<42} {'seed':>4} {'orc featE':>9} {'best featE':>10} {'ratio':>6} {'<=5%':>5} "
            f"{'orc totE':>8} {'best totE':>9} {'palm cm':>7} {'n<orc':>5} {'local featE':>11} {'local cm':>8} {'s':>5}")
    for row in rows:
        ctx = prepare_row(row, args.method, cfg)
        demo_featured = stages.features(stages.sense(stages.SceneRequest(ctx.demo.task, ctx.demo.seed), cfg), ctx.backbone, cfg)
        print(head)
        results = []
        for seed in seeds:
            r = measure_seed(ctx, seed, args.restarts, args.batch, args.target_only, demo_featured)
            results.append(r)
            ratio = r["oracle_feature"] / r["best_feature"]
            ok = r["oracle_feature"] <= (1 + TOLERANCE) * r["best_feature"]  # False when no random restart ran
            print(f"{row.name:<42} {seed:>4} {r['oracle_feature']:>9.4f} {r['best_feature']:>10.4f} {ratio:>6.2f} "
                  f"{'yes' if ok else 'NO':>5} {r['oracle_total']:>8.4f} {r['best_total']:>9.4f} {r['palm_cm']:>7.1f} "
                  f"{r['below_oracle_feature']:>5} {r['local_feature']:>11.4f} {r['local_palm_cm']:>8.1f} {r['seconds']:>5.0f}", flush=True)
            terms = ", ".join(f"{k} {v:.4f}" for k, v in r["oracle_terms"].items())
            print(f"{'':<42}      oracle terms: {terms}; feature scale {r['feature_scale']:.4f}; one target point's fused "
                  f"feature, demo vs test scene: {r['same_point']:.3f} apart (two unrelated points: {r['unrelated']:.3f})",
                  flush=True)
        passed = sum(r["oracle_feature"] <= (1 + TOLERANCE) * r["best_feature"] for r in results)
        local = sum(r["oracle_feature"] <= (1 + TOLERANCE) * r["local_feature"] for r in results)
        print(f"{row.name}: started at the oracle, the optimiser stays within {TOLERANCE:.0%} of its feature energy in "
              f"{local}/{len(results)} seeds (the oracle is a local minimum there)")
        print(f"{row.name}: oracle within {TOLERANCE:.0%} of the lowest feature energy in {passed}/{len(results)} seeds "
              f"(target: 9 of 10) -> {'PASS' if passed >= 0.9 * len(results) else 'MISS'}")


if __name__ == "__main__":
    main()
