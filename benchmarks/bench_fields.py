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

Side by side (issue 13's query budget, NAF <= 1.5 x DFF): ``--rounds``
rounds, each timing one forward + backward of dff and naf in turn on the
same queries; the medians of the per-round ratios are printed with the page
faults per call (freshly allocated (chunk, M) blocks cost faults, and the
two kinds share one process, so one kind's allocations can cost the other
faults: read the ratio together with them). Then a floor for any exact
implementation built from these PyTorch CPU operations: the (chunk, M)
operations each kind cannot do without (its products, logs, exps and
elementwise passes, as ``naf_bench/fields/naf.py`` and ``idw.py`` run them),
timed alone on warm buffers, so no allocation, autograd or Python overhead.
And the attention mass NAF would drop by reading only the k nearest support
points of each query (mean and max over the queries), the approximation a
top-k path would make.

    python benchmarks/bench_fields.py [--repeats 20] [--rounds 15] [--task monkey]
"""

from __future__ import annotations

import dataclasses
import resource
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


def _faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def side_by_side(fields: dict, q: torch.Tensor, rounds: int) -> dict[str, dict[str, float]]:
    """Forward + backward of dff and naf in turn, ``rounds`` times (after one warm-up round): per kind the median
    wall / CPU ms, the medians of the per-round ratios to dff, and page faults per call."""
    runs = {"dff": fields["dff"], "naf": fields["naf"]}
    wall = {k: [] for k in runs}
    cpu = {k: [] for k in runs}
    faults = dict.fromkeys(runs, 0)
    for rnd in range(rounds + 1):
        for k, fn in runs.items():
            qq = q.clone().requires_grad_(True)
            f0, c0, t0 = _faults(), time.process_time(), time.perf_counter()
            fn(qq).abs().sum().backward()
            t1, c1 = time.perf_counter(), time.process_time()
            if rnd:
                wall[k].append(t1 - t0)
                cpu[k].append(c1 - c0)
                faults[k] += _faults() - f0
    summary = {}
    print(f"\nside by side, 10 x 500 queries, forward+backward, {rounds} rounds (medians of per-round ratios to dff):")
    for k in runs:
        w_ratio = float(np.median(np.array(wall[k]) / np.array(wall["dff"])))
        c_ratio = float(np.median(np.array(cpu[k]) / np.array(cpu["dff"])))
        summary[k] = {"wall_ms": 1000 * float(np.median(wall[k])), "cpu_ms": 1000 * float(np.median(cpu[k])),
                      "wall_ratio": w_ratio, "cpu_ratio": c_ratio, "faults": faults[k] / rounds}
        print(f"  {k:4s} wall {summary[k]['wall_ms']:6.1f} ms (x dff {w_ratio:.2f}), CPU {summary[k]['cpu_ms']:6.1f} ms "
              f"(x dff {c_ratio:.2f}), {summary[k]['faults']:.0f} page faults a call")
    print(f"  issue 13 budget naf <= 1.5 x dff: {'PASS' if summary['naf']['cpu_ratio'] <= 1.5 else 'MISS'}")
    return summary


def operation_floor(m: int, c: int, key_dim: int, token_features: int, rows: int = 256, rounds: int = 15) -> dict:
    """Per (rows, m) chunk, the bare operations of each kind's forward + backward on warm buffers (ms, medians).

    dff (``idw._IDW``): distance product, clamp, reciprocal, product with [F, 1]; backward product with F^T and the
    row term, two multiplies, the thin product with [x, 1]. naf (one head, ``naf.DistanceIDW`` then
    ``naf.BiasedAttention``, the passes no exact rewrite removes): the same distance passes, the token's IDW (thin
    product), the log, the logit product (``key_dim`` content + position columns), the softmax, the value product;
    backward the product with [F, 1]^T (the softmax's row term folded in), the softmax's multiply, the product with
    the keys, the token's product, one pass combining it with the bias's gradient, the two multiplies by w and the
    thin product with [x, 1] (as dff)."""
    g = torch.Generator().manual_seed(0)
    r = lambda *s: torch.rand(*s, generator=g) + 0.1  # noqa: E731
    w, a, t1, t2 = r(rows, m), r(rows, m), torch.empty(rows, m), torch.empty(rows, m)
    qa, xa, f1, dq, x1 = r(rows, 5), r(5, m), r(m, c + 1), r(rows, c + 1), r(4, m)
    qv, keys, p, dp = r(rows, key_dim), r(m, key_dim), r(m, token_features + 1), r(rows, token_features + 1)
    shared = [lambda: torch.mm(qa, xa, out=t1), lambda: t1.clamp_min_(1e-8), lambda: torch.reciprocal(w, out=t1),
              lambda: w @ f1, lambda: torch.mm(dq, f1.T, out=t2), lambda: t2.mul_(w), lambda: t2.mul_(w),
              lambda: (x1 @ t2.T).T]
    extra = [lambda: (p.T @ w.T).T, lambda: torch.log(w, out=t1), lambda: t1.addmm_(qv, keys.T, beta=-1.0),
             lambda: torch.softmax(t1, -1), lambda: t2.mul_(a), lambda: t2 @ keys, lambda: torch.mm(dp, p.T, out=t1),
             lambda: t1.addcmul_(t2, w)]
    times = {"dff": [], "naf": []}
    for _ in range(rounds + 1):
        for kind, ops in (("dff", shared), ("naf", shared + extra)):
            t0 = time.process_time()
            for op in ops:
                op()
            times[kind].append(time.process_time() - t0)
    out = {k: 1000 * float(np.median(v[1:])) for k, v in times.items()}
    print(f"floor, bare (chunk, M) operations of forward + backward per {rows} x {m} chunk on warm buffers: dff "
          f"{out['dff']:.2f} ms, naf {out['naf']:.2f} ms = {out['naf'] / out['dff']:.2f} x dff (any exact implementation "
          "built from these operations pays at least this ratio, before overhead)")
    return out


def dropped_attention_mass(naf, q: torch.Tensor, ks: tuple[int, ...] = (128, 256, 512, 1024)) -> dict[int, tuple[float, float]]:
    """Attention mass outside each query's k nearest support points (what a top-k path would drop): (mean, max)."""
    with torch.no_grad():
        att = naf.attention_weights(q)
        support = torch.as_tensor(naf.support_points)
        order = torch.cdist(q, support).argsort(dim=1)
        kept = att.gather(1, order).cumsum(1)
    out = {}
    for k in ks:
        if k < att.shape[1]:
            dropped = 1.0 - kept[:, k - 1]
            out[k] = (float(dropped.mean()), float(dropped.max()))
    print("naf attention mass outside the k nearest of " f"{att.shape[1]} support points (mean / max over {len(q)} queries): "
          + ", ".join(f"k={k}: {m:.3f} / {x:.3f}" for k, (m, x) in out.items()))
    return out


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_fields", repeats=20)
    parser.add_argument("--task", default="monkey")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=15, help="Rounds of the side-by-side NAF / DFF timing.")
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
    results, results_fields = {}, {}
    for kind in kinds:
        t0 = time.perf_counter()
        field = FIELDS.get(kind).build(scene, fcfg, trained.get(kind))
        build_ms = 1000 * (time.perf_counter() - t0)
        results_fields[kind] = field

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

    side_by_side(results_fields, q, args.rounds)
    naf_cfg = fcfg.naf
    operation_floor(len(results_fields["naf"].support_points), scene.dim, naf_cfg.key_dim + 2 * naf_cfg.position_frequencies,
                    naf_cfg.token_features)
    dropped_attention_mass(results_fields["naf"], q.reshape(-1, 3))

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
