"""Wall time per trial by stage, for each method, and the ratios that stay meaningful on a shared machine.

Target (issue 15): median trial <= 10 s for every method on the default row with one torch thread; NAF / DFF
trial time <= 1.5. On a shared machine absolute times follow the other users' load, so one run prints ratios
measured side by side (issue 15, item 7):

(a) the fast IDW (:func:`naf_bench.fields.idw.idw_interpolate`, the path every IDW field uses) against the exact
    dense Eq. 2 as SparseDFF's public code computes it (:func:`naf_bench.fields.idw.idw_reference`: every
    point, every channel, the whole weight matrix, autograd), same support, same 10 x 500 hand query points,
    forward + backward, with their largest difference;
(b) NAF trial time / DFF trial time (and the same for the optimise stage and for one field query);
(c) trial time now / trial time of the commit before this work: ``--baseline PATH`` runs the same trials with
    the code checked out at PATH (``git worktree add /tmp/old efaea90``) in a subprocess of this run; without it
    the figures measured for that commit (:data:`BASELINE`, below) are used, which were taken on another day and
    load;
(d) baked against exact fields (issue 30): every trial runs with ``fields.bake`` on and off, interleaved seed by
    seed in one process on one core, so both meet the same load; targets: median DFF trial (warm caches, sense to
    record) at most 5 s baked, NAF's median at most 1.2x DFF's, and the 660-trial table sweep on 2 processes in
    at most 1 hour at the measured per-trial time.

    python benchmarks/bench_trial.py [--trials 3] [--paths baked,exact] [--row NAME] [--methods naf,sparsedff,dff] [--baseline /tmp/old]
    python benchmarks/bench_trial.py --records results       # summarise the timings stored in trial records
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from _common import benchmark_parser, pyplot, stacked_barh, write_figure

STAGES = ("sense", "features", "field", "optimise", "select", "lift")
METHODS = ("naf", "sparsedff", "dff")

BASELINE = {
    "commit": "efaea90",
    "measured": "2026-12-17 05:00-05:20 UTC on this 2-core machine while other sessions ran (load average 6-8): "
                "python benchmarks/bench_trial.py --trials 2 --baseline /tmp/old; the old commit's trials ran after "
                "the new ones, so load differed between the two halves",
    "median_trial_s": {"naf": 114.9, "sparsedff": 81.5, "dff": 93.8},
    "median_optimise_s": {"naf": 104.9, "sparsedff": 72.2, "dff": 82.3},
}
"""What the commit before the performance work (efaea90) measured; filled from a ``--baseline`` run (see below)."""


def fresh_records(row_name: str, trials: int, methods: list[str], log=print, paths: tuple[str, ...] = ("baked",)) -> list[dict]:
    """Trial records of ``trials`` seeds per method on a row, for each field path ("baked": ``fields.bake`` on, the
    default; "exact": off), interleaved seed by seed so every path meets the same load; each record's ``method`` is
    ``method/path`` when more than one path is timed (uses only prepare_row / run_trial, which every commit since
    the records gained timings has, so it also times an older checkout)."""
    from naf_bench.config import BenchConfig, apply_overrides
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.trials import prepare_row, run_trial

    torch.set_num_threads(1)
    exp = load_experiments()
    row = exp.row(row_name) if row_name else exp.rows_for_test("monkey_in_context")[0]
    contexts = {}
    for method in methods:
        for path in paths:
            cfg = BenchConfig() if path == "baked" and len(paths) == 1 else apply_overrides(
                BenchConfig(), [f"fields.bake.enabled={'true' if path == 'baked' else 'false'}"])
            contexts[(method, path)] = prepare_row(row, method, cfg)
            run_trial(contexts[(method, path)], row.seeds[0])  # warm caches (sensed scenes, pre-training, imports)
    out = []
    for seed in row.seeds[:trials]:
        for (method, path), ctx in contexts.items():
            t0 = time.perf_counter()
            record = run_trial(ctx, seed).to_dict()
            record["wall_s"] = time.perf_counter() - t0
            if len(paths) > 1:
                record["method"] = f"{method}/{path}"
            out.append(record)
            log(f"  {record['method']} seed {seed}: {record['wall_s']:.1f} s")
    return out


def trial_seconds(record: dict) -> float:
    t = record["timings_s"]
    return float(record.get("wall_s", sum(float(t.get(s, 0.0)) for s in STAGES)))


def summarise(records: list[dict]) -> dict[str, dict]:
    """Per method: median trial seconds, median seconds by stage, n."""
    by_method: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        for s in STAGES:
            by_method[r["method"]][s].append(float(r["timings_s"].get(s, 0.0)))
        by_method[r["method"]]["bake"].append(float((r["timings_s"].get("optimise_detail") or {}).get("bake", 0.0)))
        by_method[r["method"]]["steps"].append(float(r["optimisation"].get("steps_run") or 0))
        by_method[r["method"]]["trial"].append(trial_seconds(r))
    return {m: {k: float(np.median(v)) for k, v in d.items()} | {"n": len(d["trial"])} for m, d in by_method.items()}


def idw_ratio(row_name: str, repeats: int = 5) -> dict:
    """Item (a): the fast IDW against the dense reference on the DFF field of the row's test scene, seed 0."""
    from naf_bench.config import BenchConfig
    from naf_bench.eval import stages
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.stages import SceneRequest
    from naf_bench.features.backbones import make_backbone
    from naf_bench.fields.idw import idw_interpolate, idw_reference
    from naf_bench.fields.registry import FIELDS
    from naf_bench.hand.model import hand_model_for
    from naf_bench.optim.transfer import initial_params

    cfg = BenchConfig()
    exp = load_experiments()
    row = exp.row(row_name) if row_name else exp.rows_for_test("monkey_in_context")[0]
    featured = stages.features(stages.sense(SceneRequest(row.test, 0), cfg), make_backbone(cfg.features), cfg)
    field = FIELDS.get("dff").build(featured.features, cfg.fields)
    hand = hand_model_for(cfg)
    # the 10 x 500 query points of a trial's first step, moved halfway towards the cloud's centre (where the
    # optimiser spends most of its steps)
    centre = featured.features.points.mean(axis=0)
    with torch.no_grad():
        q = hand.query_points(hand.forward(initial_params(hand, centre, cfg.optim, torch.Generator().manual_seed(0))))
        q = (0.5 * (q + torch.as_tensor(centre, dtype=q.dtype))).reshape(-1, 3)
    x, f, eps = field.points, field.features, cfg.fields.idw.eps_m2

    def run(fn):
        qq = q.clone().requires_grad_(True)
        out = fn(qq)
        out.abs().sum().backward()
        return out.detach(), qq.grad

    fns = {"fast": lambda qq: idw_interpolate(qq, x, f, eps, cfg.fields.idw.chunk_pairs),
           "reference": lambda qq: idw_reference(qq, x, f, eps)}
    times = {k: [] for k in fns}
    results = {k: run(fn) for k, fn in fns.items()}  # warm-up
    for _ in range(repeats):  # interleaved, so both meet the same load
        for k, fn in fns.items():
            t0 = time.perf_counter()
            run(fn)
            times[k].append(time.perf_counter() - t0)
    ref64 = idw_reference(q.double(), x.double(), f.double(), eps)
    fast_ms, ref_ms = (1000 * float(np.median(times[k])) for k in ("fast", "reference"))
    return {"support": len(x), "queries": len(q), "channels": int(f.shape[1]), "fast_ms": fast_ms, "reference_ms": ref_ms,
            "ratio": ref_ms / fast_ms,
            "max_abs_diff_vs_float64": float((results["fast"][0].double() - ref64).abs().max()),
            "reference_float32_max_abs_diff_vs_float64": float((results["reference"][0].double() - ref64).abs().max()),
            "grad_max_rel_diff": float((results["fast"][1] - results["reference"][1]).abs().max()
                                       / results["reference"][1].abs().max())}


def field_ratio(row_name: str, repeats: int = 5) -> dict:
    """NAF / DFF for one forward + backward of 10 x 500 points on the same support (issue 13's query budget)."""
    from naf_bench.config import BenchConfig
    from naf_bench.eval import stages
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.stages import SceneRequest
    from naf_bench.eval.trials import prepare_row

    cfg = BenchConfig()
    exp = load_experiments()
    row = exp.row(row_name) if row_name else exp.rows_for_test("monkey_in_context")[0]
    fields = {}
    featured = None
    for method in ("naf", "dff"):
        ctx = prepare_row(row, method, cfg)
        if featured is None:
            featured = stages.features(stages.sense(SceneRequest(row.test, 0), cfg), ctx.backbone, cfg)
        fields[method] = stages.field(featured, ctx.method, ctx.pretrained, cfg).field
    rng = np.random.default_rng(0)
    pts = featured.features.points
    d = rng.normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    q = torch.tensor(pts[rng.integers(0, len(pts), 5000)] + d * rng.uniform(0.0, 0.06, (5000, 1)), dtype=torch.float32).reshape(10, 500, 3)
    times = {k: [] for k in fields}
    for rep in range(repeats + 1):
        for k, fld in fields.items():
            qq = q.clone().requires_grad_(True)
            t0 = time.perf_counter()
            fld(qq).abs().sum().backward()
            if rep:
                times[k].append(time.perf_counter() - t0)
    ms = {k: 1000 * float(np.median(v)) for k, v in times.items()}
    return {"naf_ms": ms["naf"], "dff_ms": ms["dff"], "ratio": ms["naf"] / ms["dff"]}


def run_baseline(path: str, row: str, trials: int, methods: list[str]) -> list[dict]:
    """The same trials with the code at ``path`` (another checkout), in a subprocess; their records."""
    env = dict(os.environ, PYTHONPATH=str(Path(path).resolve()), OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--trials-only", "--trials", str(trials), "--row", row,
           "--methods", ",".join(methods)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=path)
    if out.returncode:
        raise SystemExit(f"baseline run failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_trial")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--row", default="")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--baseline", default="", help="A checkout of the commit before the performance work, timed in this run.")
    parser.add_argument("--records", default="", help="Summarise the records under this results folder instead of running.")
    parser.add_argument("--trials-only", action="store_true", help="Print the fresh records as one JSON line (for --baseline).")
    parser.add_argument("--paths", default="baked,exact", help="field paths timed side by side: baked (the default), exact")
    args = parser.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    paths = tuple(p for p in args.paths.split(",") if p)

    if args.trials_only:
        records = fresh_records(args.row, args.trials, methods, log=lambda s: print(s, file=sys.stderr))
        print(json.dumps([{"method": r["method"], "timings_s": {s: r["timings_s"].get(s, 0.0) for s in STAGES},
                           "wall_s": r["wall_s"]} for r in records]))
        return

    torch.set_num_threads(1)
    if args.records:
        from naf_bench.eval.records import load_records

        records = [r for r in load_records(Path(args.records)) if "timings_s" in r and "outcome" in r]
        source = f"{len(records)} trial records in {args.records}"
    else:
        print("fresh trials (one torch thread):")
        records = fresh_records(args.row, args.trials, methods, paths=paths)
        source = f"{len(records)} fresh trials"
        if len(paths) > 1:
            methods = [f"{m}/{p}" for m in methods for p in paths]
    now = summarise(records)
    print(f"source: {source}")
    for m in methods:
        if m in now:
            parts = ", ".join(f"{s} {now[m][s]:.1f}" for s in STAGES) + f" (of which baking {now[m]['bake']:.2f}); steps {now[m]['steps']:.0f}"
            print(f"{m:>9}: median trial {now[m]['trial']:.1f} s (n={now[m]['n']}); median by stage (s): {parts}; "
                  f"target <= 10 s: {'PASS' if now[m]['trial'] <= 10 else 'MISS'}")

    print("\nratios measured in this run:")
    if not args.records:
        a = idw_ratio(args.row)
        print(f"(a) IDW forward+backward, {a['queries']} hand points x {a['support']} support points x {a['channels']} channels: "
              f"fast {a['fast_ms']:.1f} ms, dense reference {a['reference_ms']:.1f} ms -> {a['ratio']:.1f}x "
              f"(target >= 10x: {'PASS' if a['ratio'] >= 10 else 'MISS'}); largest difference from float64 Eq. 2: "
              f"fast {a['max_abs_diff_vs_float64']:.1e}, reference in float32 {a['reference_float32_max_abs_diff_vs_float64']:.1e}; "
              f"gradients differ by at most {a['grad_max_rel_diff']:.1e} of the largest")
        fr = field_ratio(args.row)
        print(f"(b) one field query (10 x 500, forward+backward, same 2048-point support): NAF {fr['naf_ms']:.1f} ms / "
              f"DFF {fr['dff_ms']:.1f} ms = {fr['ratio']:.2f} (issue 13 budget <= 1.5: {'PASS' if fr['ratio'] <= 1.5 else 'MISS'})")
    if "naf/baked" in now and "dff/baked" in now:
        d, n = now["dff/baked"]["trial"], now["naf/baked"]["trial"]
        print(f"(d) baked: median DFF trial {d:.1f} s (target <= 5 s: {'PASS' if d <= 5 else 'MISS'}); NAF / DFF {n / d:.2f} "
              f"(target <= 1.2: {'PASS' if n <= 1.2 * d else 'MISS'})")
        per_trial = float(np.median([trial_seconds(r) for r in records if r["method"].endswith("/baked")]))
        print(f"(d) 11 rows x 6 methods x 10 seeds at the median baked trial of these methods ({per_trial:.1f} s) on 2 "
              f"processes: {660 * per_trial / 2 / 3600:.2f} h (the oracle's trials are not among them; target <= 1 h)")
        for m in {r["method"].split("/")[0] for r in records}:
            if f"{m}/exact" in now:
                print(f"(d) {m:>9}: exact / baked median trial {now[f'{m}/exact']['trial'] / now[f'{m}/baked']['trial']:.2f}x, "
                      f"optimise {now[f'{m}/exact']['optimise'] / now[f'{m}/baked']['optimise']:.2f}x")
    if "naf" in now and "dff" in now:
        r = now["naf"]["trial"] / now["dff"]["trial"]
        print(f"(b) NAF / DFF median trial: {r:.2f} (target <= 1.5: {'PASS' if r <= 1.5 else 'MISS'}); optimise stage "
              f"{now['naf']['optimise'] / now['dff']['optimise']:.2f}")
    if args.baseline:
        old = summarise(run_baseline(args.baseline, args.row, args.trials, [m.split("/")[0] for m in methods]))
        where = f"{args.baseline}, timed in this run"
    else:
        old = {m: {"trial": BASELINE["median_trial_s"].get(m), "optimise": BASELINE["median_optimise_s"].get(m)}
               for m in methods}
        where = f"stored figures of {BASELINE['commit']} ({BASELINE['measured']})"
    for m in methods:
        if m in now and old.get(m, {}).get("trial"):
            print(f"(c) {m:>9} now / before ({where}): trial {now[m]['trial']:.1f} / {old[m]['trial']:.1f} s = "
                  f"{now[m]['trial'] / old[m]['trial']:.2f}; optimise {now[m]['optimise']:.1f} / {old[m]['optimise']:.1f} s = "
                  f"{now[m]['optimise'] / old[m]['optimise']:.2f}")
    print("absolute times depend on what else runs on the machine; the ratios were measured side by side")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.0), dpi=110)
    shown = [m for m in methods if m in now]
    stacked_barh(ax, shown, {s: [now[m][s] for m in shown] for s in STAGES},
                 colours=["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#937860", "#8172b3"])
    ax.axvline(10, color="k", ls="--", lw=1, label="target 10 s")
    ax.set_xlabel("median seconds per trial, by stage")
    ax.set_title(f"Trial wall time ({source})", fontsize=9)
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
