"""Feature fields: NAF pre-training time and query throughput of every field kind.

Targets on the 2-core development machine (one torch thread: the machine is
shared, and small ops run slower with two):

- NAF pre-training, 100 iterations on 4 scenes: under 60 s;
- a query of 10 x 500 hand points: under 50 ms for dff, sparsedff and naf.

Scenes: the ``monkey`` task sensed with the default config and the synthetic
backbone, pre-training seeds 100-103 (as the experiment rows), the queried
scene seed 0. Query points lie 0-6 cm off the cloud's surface, where hand
points are during optimisation. Timed: pre-training (cache off; SparseDFF's
refiner too), building each field, and a query forward (no gradient, as
when the demo hand's features are computed) and forward + backward to the
query points (as in each optimisation step). Wall-clock and process CPU
medians are reported: wall time grows with the other users' load, CPU time
much less. (What pre-training learns is measured by
``bench_naf_pretraining.py`` and ``bench_field_quality.py``.)

    python benchmarks/bench_fields.py [--repeats 20] [--task monkey]
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch
from _common import benchmark_parser, pyplot, write_figure

from naf_bench.config import BenchConfig
from naf_bench.features.backbones import make_backbone
from naf_bench.fields.registry import FIELDS
from naf_bench.fields.show import sense_task_scene
from naf_bench.scene.tasks import TASKS


def query_points(points: np.ndarray, rng: np.random.Generator) -> torch.Tensor:
    """10 x 500 points 0-6 cm off the cloud along random directions."""
    base = points[rng.integers(0, len(points), 5000)]
    d = rng.normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return torch.tensor(base + d * rng.uniform(0.0, 0.06, (5000, 1)), dtype=torch.float32).reshape(10, 500, 3)


def timed(fn, repeats: int) -> tuple[float, float]:
    """Median wall and process-CPU milliseconds of fn() over repeats (after one warm-up)."""
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1000 * float(np.median(wall)), 1000 * float(np.median(cpu))


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_fields", repeats=20)
    parser.add_argument("--task", default="monkey")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = BenchConfig()
    fcfg = dataclasses.replace(cfg.fields, cache_dir="")  # time real training, never a cache hit
    task, backbone = TASKS.get(args.task), make_backbone(cfg.features)
    t0 = time.perf_counter()
    pre_scenes = [sense_task_scene(task, s, cfg, backbone) for s in (100, 101, 102, 103)]
    scene = sense_task_scene(task, 0, cfg, backbone)
    print(f"sensed 5 {args.task} scenes in {time.perf_counter() - t0:.1f} s; queried scene: {len(scene)} points, "
          f"C = {scene.dim}; {args.threads} torch thread(s)")

    trained, pretrain_s = {}, {}
    kinds = [k for k in FIELDS.names() if k != "oracle"]
    for kind in [k for k in kinds if FIELDS.get(k).needs_pretraining]:
        c0, t0 = time.process_time(), time.perf_counter()
        trained[kind] = FIELDS.get(kind).load_or_pretrain(pre_scenes, fcfg, seed=0)
        pretrain_s[kind] = (time.perf_counter() - t0, time.process_time() - c0)
        log = trained[kind].log
        print(f"{kind:16s} pre-training (4 scenes): wall {pretrain_s[kind][0]:.1f} s, CPU {pretrain_s[kind][1]:.1f} s"
              + (f", {log['keypoints']} keypoints" if "keypoints" in log else ""))

    q = query_points(scene.points, np.random.default_rng(0))
    results = {}
    for kind in kinds:
        t0 = time.perf_counter()
        field = FIELDS.get(kind).build(scene, fcfg, trained.get(kind))
        build_ms = 1000 * (time.perf_counter() - t0)

        def forward():
            with torch.no_grad():
                field(q)

        def forward_backward():
            qq = q.clone().requires_grad_(True)
            field(qq).abs().sum().backward()

        results[kind] = {"build": build_ms, "forward": timed(forward, args.repeats),
                         "forward+backward": timed(forward_backward, args.repeats), "support": len(field.support_points)}
        r = results[kind]
        print(f"{kind:16s} build {build_ms:6.0f} ms ({r['support']} support points); 10 x 500 query: forward wall "
              f"{r['forward'][0]:6.1f} ms (CPU {r['forward'][1]:6.1f}), forward+backward wall {r['forward+backward'][0]:6.1f} ms "
              f"(CPU {r['forward+backward'][1]:6.1f})")

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.4), dpi=100, gridspec_kw={"width_ratios": [3, 1.3]})
    kinds = list(results)
    y = np.arange(len(kinds))
    ax.barh(y + 0.2, [results[k]["forward"][0] for k in kinds], height=0.38, label="forward (wall)")
    ax.barh(y - 0.2, [results[k]["forward+backward"][0] for k in kinds], height=0.38, label="forward + backward (wall)")
    ax.scatter([results[k]["forward"][1] for k in kinds], y + 0.2, color="k", marker="|", s=200, zorder=3, label="process CPU")
    ax.scatter([results[k]["forward+backward"][1] for k in kinds], y - 0.2, color="k", marker="|", s=200, zorder=3)
    ax.axvline(50.0, color="k", linestyle="--", linewidth=1, label="target 50 ms (query)")
    ax.set_yticks(y, kinds)
    ax.set_xlabel(f"ms per query of 10 x 500 points (median of {args.repeats}), {args.threads} thread")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"field queries ({args.task} scene, {len(scene)} points, C = {scene.dim})", fontsize=10)
    names = list(pretrain_s)
    bx.barh(names, [pretrain_s[k][0] for k in names], color="C2")
    bx.axvline(60.0, color="k", linestyle="--", linewidth=1, label="target 60 s (naf)")
    bx.set_xlabel("pre-training wall time (s), 4 scenes")
    bx.legend(fontsize=7)
    bx.set_title("pre-training", fontsize=10)
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
