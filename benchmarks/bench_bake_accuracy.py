"""How close is a baked field to its exact field where the hands go? Per field kind, at the hand's query points.

For each row, field kind and seed the trial's own optimisation runs (default settings, baked), keeping every
restart's parameters every ``optim.trajectory_every`` steps; at every query point of those hands (10 restarts x
500 points x about 30 snapshots) the baked and the exact feature are compared: the per-point mean L1 difference
over channels, divided by the field's feature scale (what the optimiser's feature term is divided by). Also
printed: the time baking took and the nodes it baked per level, and the same error split by the point's distance
from the cloud.

Acceptance (issue 30): median at most 0.01 and 99th percentile at most 0.05, per field kind.

    python benchmarks/bench_bake_accuracy.py [--rows ...] [--kinds dff,sparsedff,naf,dff_sharp,naf_idw_residual] [--seeds 0-2]
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np
import torch
from _common import benchmark_parser

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval import stages
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.stages import SceneRequest
from naf_bench.eval.trials import prepare_row
from naf_bench.optim.transfer import feature_scale

ROWS = ("scene/monkey_back->monkey_in_context", "scene/monkey_right_arm->monkey_in_context",
        "object/horse_back->giraffe (horse, rhino)")
KINDS = ("dff", "sparsedff", "naf", "dff_sharp", "naf_idw_residual")
DISTANCE_BANDS_M = (0.01, 0.03, 0.12)
"""Edges of the distance-from-the-cloud bands the error is split by (m)."""


def trajectory_errors(row_name: str, method: str, seed: int, cfg: BenchConfig, ctx=None) -> dict:
    """Per query point of the trajectory: baked-vs-exact error / feature scale, and the distance to the cloud."""
    ctx = ctx or prepare_row(load_experiments().row(row_name), method, cfg)
    sensed = stages.sense(SceneRequest(ctx.row.test, seed), cfg)
    featured = stages.features(sensed, ctx.backbone, cfg)
    scene_field = stages.field(featured, ctx.method, ctx.pretrained, cfg)
    baked = scene_field.field
    result = stages.transfer(scene_field, ctx).result
    exact = baked.exact_field
    scale = feature_scale(exact, exact.support_points)
    support = torch.as_tensor(exact.support_points)
    errors, distances = [], []
    with torch.no_grad():
        for params in result.trajectory:
            q = ctx.hand.query_points(ctx.hand.forward(torch.as_tensor(params, dtype=ctx.hand.dtype))).reshape(-1, 3).float()
            errors.append(((baked.query(q) - exact.query(q)).abs().mean(1) / scale).numpy())
            distances.append(torch.cdist(q, support).min(1).values.numpy())
    stats = baked.stats()
    return {"error": np.concatenate(errors), "distance": np.concatenate(distances), "bake_s": stats["bake_s"],
            "nodes": stats["nodes"], "queries": stats["queries"], "steps": result.steps_run}


def main(argv=None) -> None:
    parser = benchmark_parser(__doc__, "bench_bake_accuracy")
    parser.add_argument("--rows", default=";".join(ROWS), help="row names separated by semicolons")
    parser.add_argument("--kinds", default=",".join(KINDS), help="methods whose field kinds are measured")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--json", default=None, help="also write the summary as JSON here")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting, as on the CLI")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    lo, _, hi = args.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    cfg = apply_overrides(BenchConfig(), args.set)
    exp = load_experiments()
    pooled = defaultdict(lambda: defaultdict(list))
    for row_name in args.rows.split(";"):
        for kind in args.kinds.split(","):
            ctx = prepare_row(exp.row(row_name), kind, cfg)
            for seed in seeds:
                r = trajectory_errors(row_name, kind, seed, cfg, ctx)
                for key in ("error", "distance"):
                    pooled[kind][key].append(r[key])
                pooled[kind]["bake_s"].append(r["bake_s"])
                pooled[kind]["nodes"].append(sum(r["nodes"].values()))
                print(f"{row_name} {kind} seed {seed}: median {np.median(r['error']):.4f} p99 {np.quantile(r['error'], 0.99):.4f} "
                      f"| bake {r['bake_s']:.2f} s, nodes {r['nodes']}, queries {r['queries']}, steps {r['steps']}", flush=True)
    summary = {}
    print("\n| field kind | query points | median error / scale | p99 | p99 within 1 cm | 1-3 cm | 3-12 cm | beyond | bake s (median) | nodes (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for kind, d in pooled.items():
        err, dist = np.concatenate(d["error"]), np.concatenate(d["distance"])
        edges = (0.0, *DISTANCE_BANDS_M, np.inf)
        bands = [np.quantile(err[(dist >= a) & (dist < b)], 0.99) if ((dist >= a) & (dist < b)).any() else float("nan")
                 for a, b in zip(edges[:-1], edges[1:])]
        summary[kind] = {"points": int(len(err)), "median": float(np.median(err)), "p99": float(np.quantile(err, 0.99)),
                         "p99_by_distance": [float(b) for b in bands], "bake_s": float(np.median(d["bake_s"])),
                         "nodes": float(np.median(d["nodes"]))}
        s = summary[kind]
        print(f"| {kind} | {s['points']} | {s['median']:.4f} | {s['p99']:.4f} | " + " | ".join(f"{b:.4f}" for b in bands)
              + f" | {s['bake_s']:.2f} | {s['nodes']:.0f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
