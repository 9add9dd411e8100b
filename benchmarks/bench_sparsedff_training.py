"""SparseDFF's refinement training: cross-view agreement on held-out scenes against iterations and learning rate.

What it sets: the defaults of ``fields.sparsedff`` (iterations, learning rate
and its exponential decay), chosen where the held-out agreement stops
improving by more than about a point (docs/sparsedff.md). Target on the
2-core development machine: the default training on the 4 pre-training
scenes under 60 s of one core.

Scenes: the ``monkey`` task sensed with the default config and the
``synthetic`` backbone, as the experiment rows build them; pre-training
seeds 100-103 (the rows' ``monkey:100..103``), held-out seeds 104-107, all
pruned by cross-view votes as the sparsedff field does. Each (iterations,
learning rate) cell is its own training run from the same seed, with the
public code's schedule shape scaled to its length: the learning rate times
``--gamma`` after every iterations/16 steps (the public code: 0.9 every
5000 of 81,000). Printed per cell: the mean loss of the last 10% of steps,
the cross-view agreement (for each point that has a partner in another view
closer than 1 cm, is its most similar point there such a partner?) on the
training scenes and the held-out ones, with the raw features' agreement for
reference, and the training CPU time. Finally the shipped defaults are
trained once more and timed (wall and process CPU).

    python benchmarks/bench_sparsedff_training.py [--iterations 200,500,1000,2000,5000] [--lrs 1e-4,1e-3]
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch
from _common import benchmark_parser, pyplot, write_figure

from naf_bench.config import BenchConfig
from naf_bench.features.backbones import make_backbone
from naf_bench.features.sparsedff import cross_view_agreement, prune_by_votes, refine, train_refiner
from naf_bench.fields.show import sense_task_scene
from naf_bench.scene.tasks import TASKS


def pruned(scene, cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, own-view features, view ids) of the points the sparsedff field keeps."""
    keep = prune_by_votes(scene.points, scene.view_ids, cfg)
    return scene.points[keep], scene.view_features[keep], scene.view_ids[keep]


def agreement(scenes, refiner, radius_m: float, hit_radius_m: float | None = None) -> float:
    """Mean cross-view agreement over ``scenes`` of the refined (or, refiner None, raw) features."""
    return float(np.mean([cross_view_agreement(p, f if refiner is None else refine(refiner, f), v, radius_m, hit_radius_m)
                          for p, f, v in scenes]))


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_sparsedff_training")
    parser.add_argument("--task", default="monkey")
    parser.add_argument("--iterations", default="200,500,1000,2000,5000", help="Training lengths (comma separated).")
    parser.add_argument("--lrs", default="1e-4,1e-3", help="Initial Adam learning rates (comma separated).")
    parser.add_argument("--gamma", type=float, default=0.9, help="Learning-rate decay factor, applied 16 times a run.")
    parser.add_argument("--train-seeds", default="100,101,102,103")
    parser.add_argument("--held-out-seeds", default="104,105,106,107")
    parser.add_argument("--default-seeds", default="0,1,2", help="Training seeds of the runs with the shipped defaults.")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = BenchConfig()
    sd = cfg.fields.sparsedff
    lengths = [int(x) for x in args.iterations.split(",")]
    lrs = [float(x) for x in args.lrs.split(",")]
    task, backbone = TASKS.get(args.task), make_backbone(cfg.features)
    t0 = time.perf_counter()
    train = [pruned(sense_task_scene(task, int(s), cfg, backbone), sd) for s in args.train_seeds.split(",")]
    held = [pruned(sense_task_scene(task, int(s), cfg, backbone), sd) for s in args.held_out_seeds.split(",")]
    r = sd.positive_radius_m
    raw_in, raw_out, raw_out2 = agreement(train, None, r), agreement(held, None, r), agreement(held, None, r, 2 * r)
    print(f"sensed {len(train)} + {len(held)} {args.task} scenes in {time.perf_counter() - t0:.1f} s "
          f"(C = {train[0][1].shape[1]}, ~{np.mean([len(p) for p, _, _ in train]):.0f} points kept a scene); "
          f"{args.threads} torch thread(s)")
    print(f"raw features: agreement held-in {raw_in:.3f}, held-out {raw_out:.3f}, held-out within {200 * r:.0f} cm "
          f"{raw_out2:.3f} (partners closer than {100 * r:.0f} cm)")
    print(f"{'lr':>7s} {'iters':>6s} {'decay_every':>11s} {'loss(last10%)':>13s} {'held-in':>8s} {'held-out':>8s} "
          f"{'out@2r':>7s} {'CPU s':>6s}")
    results, curves = {}, {}
    for lr in lrs:
        for n in lengths:
            run = dataclasses.replace(sd, iterations=n, learning_rate=lr, decay_every=max(1, round(n / 16)),
                                      decay_gamma=args.gamma)
            c0 = time.process_time()
            refiner, log = train_refiner(train, run, torch.Generator().manual_seed(0))
            cpu = time.process_time() - c0
            loss = float(np.mean(log["losses"][-max(1, n // 10):]))
            res = {"loss": loss, "held_in": log["held_in_agreement"]["refined"], "held_out": agreement(held, refiner, r),
                   "held_out2": agreement(held, refiner, r, 2 * r), "cpu": cpu}
            results[lr, n] = res
            curves[lr] = log["losses"]  # the longest run's, the lengths ascending
            print(f"{lr:7.0e} {n:6d} {run.decay_every:11d} {loss:13.3f} {res['held_in']:8.3f} {res['held_out']:8.3f} "
                  f"{res['held_out2']:7.3f} {cpu:6.1f}", flush=True)

    print(f"defaults ({sd.iterations} iterations, lr {sd.learning_rate:g} x {sd.decay_gamma:g} every {sd.decay_every}), "
          f"training seeds {args.default_seeds}:")
    for seed in (int(x) for x in args.default_seeds.split(",")):
        c0, t0 = time.process_time(), time.perf_counter()
        refiner, log = train_refiner(train, sd, torch.Generator().manual_seed(seed))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(f"  seed {seed}: wall {wall:.1f} s, CPU {cpu:.1f} s; agreement held-in {log['held_in_agreement']['refined']:.3f}, "
              f"held-out {agreement(held, refiner, r):.3f}, held-out within {200 * r:.0f} cm {agreement(held, refiner, r, 2 * r):.3f}")
    print(f"  positive pairs a training scene: {log['pairs']}")

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=100)
    for k, lr in enumerate(lrs):
        colour = f"C{k}"
        losses = np.asarray(curves[lr])
        w = max(1, len(losses) // 100)
        smooth = np.convolve(losses, np.ones(w) / w, mode="valid")
        ax.plot(np.arange(len(smooth)) + w, smooth, color=colour, label=f"lr {lr:g} ({len(losses)} iterations)")
        bx.plot(lengths, [results[lr, n]["held_out"] for n in lengths], color=colour, marker="o", label=f"held-out, lr {lr:g}")
        bx.plot(lengths, [results[lr, n]["held_in"] for n in lengths], color=colour, marker=".", linestyle=":",
                label=f"held-in, lr {lr:g}")
        bx.plot(lengths, [results[lr, n]["held_out2"] for n in lengths], color=colour, marker="s", linestyle="-.",
                label=f"held-out within {200 * r:.0f} cm, lr {lr:g}")
    bx.axhline(raw_out, color="k", linestyle="--", linewidth=1, label="raw features, held-out")
    bx.axhline(raw_out2, color="k", linestyle="-.", linewidth=1, label=f"raw, held-out within {200 * r:.0f} cm")
    bx.axvline(sd.iterations, color="grey", linewidth=1, label=f"default ({sd.iterations})")
    ax.set_xlabel("step")
    ax.set_ylabel("InfoNCE loss (moving mean)")
    ax.set_title(f"training loss, {len(train)} {args.task} scenes", fontsize=10)
    ax.legend(fontsize=7)
    bx.set_xscale("log")
    bx.set_xticks(lengths, [str(n) for n in lengths])
    bx.minorticks_off()
    bx.set_xlabel("iterations (each its own run, decay every iterations/16)")
    bx.set_ylabel("cross-view agreement")
    bx.set_title(f"most similar point in another view within {100 * r:.0f} cm", fontsize=10)
    bx.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
