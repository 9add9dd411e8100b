"""Wall time per trial by stage, for each method.

Target: median trial under 30 s on the 2-core development machine (so the full
tables, 330 trials, fit in about three hours with two workers).

Either runs fresh trials of one row (default: the README's default row, 3
seeds per method, one torch thread), or summarises the timings stored in
existing trial records (``--records results``):

    python benchmarks/bench_trial.py [--trials 3] [--row NAME]
    python benchmarks/bench_trial.py --records results
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from _common import benchmark_parser, pyplot, stacked_barh, write_figure

STAGES = ("sense", "features", "field", "optimise", "lift")
METHODS = ("naf", "sparsedff", "dff")


def fresh_records(row_name: str, trials: int) -> list[dict]:
    from naf_bench.config import BenchConfig
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.trials import prepare_row, run_trial

    torch.set_num_threads(1)
    cfg = BenchConfig()
    exp = load_experiments()
    row = exp.row(row_name) if row_name else exp.rows_for_test("monkey_in_context")[0]
    out = []
    for method in METHODS:
        ctx = prepare_row(row, method, cfg)
        for seed in row.seeds[:trials]:
            out.append(run_trial(ctx, seed).to_dict())
    return out


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_trial")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--row", default="")
    parser.add_argument("--records", default="", help="Summarise the records under this results folder instead of running.")
    args = parser.parse_args()

    if args.records:
        from naf_bench.eval.records import load_records

        records = [r for r in load_records(Path(args.records)) if "timings_s" in r and "outcome" in r]
        source = f"{len(records)} trial records in {args.records}"
    else:
        records = fresh_records(args.row, args.trials)
        source = f"{len(records)} fresh trials"
    by_method: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    totals: dict[str, list[float]] = defaultdict(list)
    for r in records:
        t = r["timings_s"]
        for s in STAGES:
            by_method[r["method"]][s].append(float(t.get(s, 0.0)))
        totals[r["method"]].append(sum(float(t.get(s, 0.0)) for s in STAGES))
    print(f"source: {source}")
    for m in METHODS:
        if m not in by_method:
            continue
        parts = ", ".join(f"{s} {np.median(by_method[m][s]):.1f}" for s in STAGES)
        print(f"{m:>9}: median trial {np.median(totals[m]):.1f} s (n={len(totals[m])}); median by stage (s): {parts}")
    everything = [x for v in totals.values() for x in v]
    if everything:
        print(f"all methods: median trial {np.median(everything):.1f} s; target < 30 s: {'PASS' if np.median(everything) < 30 else 'MISS'}")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.0), dpi=110)
    methods = [m for m in METHODS if m in by_method]
    stacked_barh(ax, methods, {s: [np.median(by_method[m][s]) for m in methods] for s in STAGES},
                 colours=["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3"])
    ax.axvline(30, color="k", ls="--", lw=1, label="target 30 s")
    ax.set_xlabel("median seconds per trial, by stage")
    ax.set_title(f"Trial wall time ({source})", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
