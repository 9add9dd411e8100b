"""Field quality on held-out scenes: where each method's field looks, and where its optimised hand ends up.

For every method (default: dff, dff_sharp, sparsedff, naf_idw_residual, naf) on one table row (default
``scene/monkey_back->monkey_in_context``: pre-trained on monkey scenes 100-103, demo monkey_back), in the
row's test scenes (held out from pre-training; default seeds 0-2):

- **share on the target**: queries are points of the target's demo part in the test cloud, moved 1, 3 and 6 cm
  along random directions; the share is the fraction of the field's interpolation weight (IDW weights, or
  NAF's attention) that falls on support points of the target object, and of its demo part. A field that
  mixes in the distractors' features has a low share away from the surface.
- **query-to-part distance**: the row's transfer optimisation (the method's own energy and initialisation,
  all restarts, no lift test), then the mean distance (m) from the winning hand's query points to the
  target part in the test cloud: the paper's ablation metric (Fig. 6).

    python benchmarks/bench_field_quality.py [--seeds 0,1,2] [--methods dff,naf] [--row NAME] [--json out.json]
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch
from _common import benchmark_parser, pyplot, write_figure
from scipy.spatial import cKDTree

from naf_bench.config import BenchConfig
from naf_bench.eval import stages
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.stages import SceneRequest, target_part_distance
from naf_bench.eval.trials import prepare_row
from naf_bench.objects.parts import PART_NAMES

OFFSETS_M = (0.01, 0.03, 0.06)
METHODS = ("dff", "dff_sharp", "sparsedff", "naf_idw_residual", "naf")


def offset_queries(points: np.ndarray, offset_m: float, rng: np.random.Generator, count: int = 400) -> torch.Tensor:
    """``count`` points ``offset_m`` from random ones of ``points`` along random directions (world, m)."""
    base = points[rng.integers(0, len(points), count)]
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return torch.tensor(base + offset_m * d, dtype=torch.float32)


def target_shares(field, featured, part_names, seed: int) -> dict[str, float] | None:
    """Mean weight share on the target object and on its demo part for queries at each of OFFSETS_M; None if the
    field does not expose its weights."""
    feats, scene = featured.features, featured.sensed.scene
    on_object = feats.object_ids == scene.object_index(scene.target)
    on_part = on_object & np.isin(feats.part_ids, [PART_NAMES.index(p) for p in part_names])
    # which cloud point each support point is (the support is a subset of the cloud, possibly pruned)
    _, index = cKDTree(feats.points).query(field.support_points)
    sup_object, sup_part = on_object[index], on_part[index]
    rng = np.random.default_rng(seed)
    out = {}
    with torch.no_grad():
        for off in OFFSETS_M:
            try:
                w = field.weights(offset_queries(feats.points[on_part], off, rng)).double().numpy()
            except NotImplementedError:  # a plug-in field that does not expose its weights: no share column
                return None
            out[f"object@{off * 100:.0f}cm"] = float(w[:, sup_object].sum(1).mean())
            out[f"part@{off * 100:.0f}cm"] = float(w[:, sup_part].sum(1).mean())
    return out


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_field_quality")
    parser.add_argument("--row", default="scene/monkey_back->monkey_in_context")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", default=None, help="Also write the numbers here.")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = BenchConfig()
    row = load_experiments().row(args.row)
    seeds = [int(s) for s in args.seeds.split(",")]
    methods = args.methods.split(",")
    results: dict[str, dict] = {}
    for method in methods:
        t0 = time.perf_counter()
        ctx = prepare_row(row, method, cfg)
        shares, distances = [], []
        for seed in seeds:
            sensed = stages.sense(SceneRequest(row.test, seed), cfg)
            featured = stages.features(sensed, ctx.backbone, cfg)
            scene_field = stages.field(featured, ctx.method, ctx.pretrained, cfg)
            share = target_shares(scene_field.field, featured, ctx.demo.target_parts, seed)
            if share is not None:
                shares.append(share)
            transferred = stages.transfer(scene_field, ctx)
            distances.append(target_part_distance(ctx.hand, ctx.demo.target_parts, featured, transferred.result))
        mean_share = {k: float(np.mean([s[k] for s in shares])) for k in shares[0]} if shares else {}
        results[method] = {"share": mean_share, "distance_m": distances,
                           "mean_distance_m": float(np.mean([d for d in distances if d is not None])),
                           "seconds": time.perf_counter() - t0}
        r = results[method]
        print(f"{method:17s} " + " ".join(f"{k} {v:.3f}" for k, v in mean_share.items())
              + f" | query-to-part {100 * r['mean_distance_m']:.1f} cm (per seed "
              + ", ".join(f"{100 * d:.1f}" for d in distances if d is not None) + f") | {r['seconds']:.0f} s", flush=True)

    print()
    keys = [f"object@{o * 100:.0f}cm" for o in OFFSETS_M] + [f"part@{o * 100:.0f}cm" for o in OFFSETS_M]
    print("| method | " + " | ".join(f"share {k}" for k in keys) + " | query-to-part (cm) |")
    print("|---|" + "---|" * (len(keys) + 1))
    for m, r in results.items():
        cells = [f"{r['share'][k]:.3f}" if k in r["share"] else "n/a" for k in keys]
        print(f"| {m} | " + " | ".join(cells) + f" | {100 * r['mean_distance_m']:.1f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"row": row.name, "seeds": seeds, "results": results}, fh, indent=1)

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.6), dpi=100)
    x = np.arange(len(OFFSETS_M))
    width = 0.8 / max(1, len(results))
    for i, (m, r) in enumerate(results.items()):
        if r["share"]:
            ax.bar(x + i * width, [r["share"][f"object@{o * 100:.0f}cm"] for o in OFFSETS_M], width, label=m)
    ax.set_xticks(x + 0.4 - width / 2, [f"{o * 100:.0f} cm" for o in OFFSETS_M])
    ax.set_ylim(0, 1)
    ax.set_xlabel("query offset from the target part")
    ax.set_ylabel("weight share on the target object")
    ax.legend(fontsize=7)
    names = list(results)
    bx.barh(names, [100 * results[m]["mean_distance_m"] for m in names], color="C7")
    bx.set_xlabel(f"query-to-part distance after optimisation (cm), mean of seeds {args.seeds}")
    fig.suptitle(f"field quality, {row.name}", fontsize=10)
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
