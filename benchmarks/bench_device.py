"""The same trials on the CPU and on a CUDA GPU: wall time by stage, the CPU / GPU ratio, and whether outcomes agree.

Issue 15, item 6: a researcher with a GPU should know what ``--device cuda`` buys. Each method's row context is
prepared once per device (:func:`naf_bench.eval.trials.prepare_row`, pre-training included), then the same seeds
run through the whole trial (:func:`naf_bench.eval.trials.run_trial`: sensing, features, field, optimisation,
selection, lift test) on each device in turn. Sensing and the lift test are MuJoCo's and stay on the CPU; the
fields, the hand model and the optimiser follow ``device``. Outcomes are compared seed by seed: float arithmetic
differs between devices, so a trial may end differently, and the count of disagreements is printed beside the
times. Without a GPU (or with ``--devices cpu``) only the CPU runs and the ratio is reported as not measured, so
the script passes on any machine; run it on a GPU machine and commit its ``--json`` output.

    python benchmarks/bench_device.py [--row NAME] [--methods naf,dff] [--trials 2] [--devices cpu,cuda] [--json PATH]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from _common import benchmark_parser, pyplot, write_figure

STAGES = ("sense", "features", "field", "optimise", "select", "lift")


def available_devices(requested: list[str]) -> tuple[list[str], list[str]]:
    """(the requested devices this machine has, a line for each it lacks)."""
    have, missing = [], []
    for device in requested:
        if device == "cpu" or (device.startswith("cuda") and torch.cuda.is_available()):
            have.append(device)
        else:
            missing.append(f"{device}: not available (torch {torch.__version__}, CUDA build: "
                           f"{torch.version.cuda or 'no'}, GPUs visible: {torch.cuda.device_count()})")
    return have, missing


def device_name(device: str) -> str:
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    import platform

    return platform.processor() or platform.machine()


def run_on(device: str, row, methods: list[str], seeds: list[int], log=print) -> list[dict]:
    """Every (method, seed) trial on ``device``: timings by stage, wall time, outcome."""
    from naf_bench.config import BenchConfig
    from naf_bench.eval.trials import prepare_row, run_trial

    cfg = BenchConfig()
    out = []
    for method in methods:
        t0 = time.perf_counter()
        ctx = prepare_row(row, method, cfg, device=device)
        prepare_s = time.perf_counter() - t0
        for seed in seeds:
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            t0 = time.perf_counter()
            record = run_trial(ctx, seed).to_dict()
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            wall = time.perf_counter() - t0
            out.append({"device": device, "method": method, "seed": seed, "prepare_s": prepare_s, "wall_s": wall,
                        "timings_s": {s: float(record["timings_s"].get(s, 0.0)) for s in STAGES},
                        "outcome": record["outcome"]})
            log(f"  {device} {method} seed {seed}: {wall:.1f} s, {record['outcome']}")
    return out


def summary(trials: list[dict], devices: list[str], methods: list[str]) -> dict:
    """Per method and device: median wall and optimise seconds; per method: CPU / GPU ratios and outcome agreement."""
    out: dict = {"per_device": {}, "ratio": {}, "agreement": {}}
    for m in methods:
        for d in devices:
            mine = [t for t in trials if t["method"] == m and t["device"] == d]
            out["per_device"][f"{m} {d}"] = {"trial_s": float(np.median([t["wall_s"] for t in mine])),
                                             "optimise_s": float(np.median([t["timings_s"]["optimise"] for t in mine])),
                                             "n": len(mine)}
        gpus = [d for d in devices if d != "cpu"]
        if "cpu" in devices and gpus:
            cpu, gpu = out["per_device"][f"{m} cpu"], out["per_device"][f"{m} {gpus[0]}"]
            out["ratio"][m] = {"trial": cpu["trial_s"] / gpu["trial_s"], "optimise": cpu["optimise_s"] / gpu["optimise_s"]}
            by_seed = {}
            for t in trials:
                if t["method"] == m:
                    by_seed.setdefault(t["seed"], {})[t["device"]] = t["outcome"]
            same = sum(1 for v in by_seed.values() if v.get("cpu") == v.get(gpus[0]))
            out["agreement"][m] = f"{same} of {len(by_seed)} seeds"
    return out


def figure(trials: list[dict], devices: list[str], methods: list[str], out: str) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 0.55 * len(methods) * len(devices) + 1.4), dpi=110)
    labels, left = [], None
    rows = [(m, d) for m in methods for d in devices]
    for k, stage in enumerate(STAGES):
        widths = [float(np.median([t["timings_s"][stage] for t in trials if t["method"] == m and t["device"] == d]))
                  for m, d in rows]
        left = np.zeros(len(rows)) if left is None else left
        ax.barh(range(len(rows)), widths, left=left, label=stage)
        left = left + np.asarray(widths)
    labels = [f"{m} {d}" for m, d in rows]
    ax.set_yticks(range(len(rows)), labels)
    ax.invert_yaxis()
    ax.set_xlabel("median seconds a trial, by stage")
    ax.set_title("One trial on each device (bench_device.py)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    write_figure(fig, out)


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_device")
    parser.add_argument("--row", default="", help="experiment row (default: the first monkey_in_context row)")
    parser.add_argument("--methods", default="naf,dff")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--devices", default="cpu,cuda")
    parser.add_argument("--json", default="", help="also write the trials and summary here")
    args = parser.parse_args()

    from naf_bench.eval.experiments import load_experiments

    torch.set_num_threads(1)
    exp = load_experiments()
    row = exp.row(args.row) if args.row else exp.rows_for_test("monkey_in_context")[0]
    methods = [m for m in args.methods.split(",") if m]
    devices, missing = available_devices([d for d in args.devices.split(",") if d])
    for line in missing:
        print(line)
    print(f"row {row.name}, methods {methods}, seeds {list(row.seeds[:args.trials])}, devices "
          + ", ".join(f"{d} ({device_name(d)})" for d in devices) + "; one torch thread on the CPU")
    trials = []
    for device in devices:
        trials += run_on(device, row, methods, list(row.seeds[:args.trials]))
    result = summary(trials, devices, methods)
    print(f"{'method device':<22} {'trial s':>8} {'optimise s':>11}")
    for key, v in result["per_device"].items():
        print(f"{key:<22} {v['trial_s']:8.1f} {v['optimise_s']:11.1f}")
    for m in methods:
        if m in result["ratio"]:
            r = result["ratio"][m]
            print(f"{m}: CPU / GPU {r['trial']:.2f}x a trial, {r['optimise']:.2f}x the optimisation; "
                  f"same outcome in {result['agreement'][m]}")
        else:
            print(f"{m}: CPU / GPU not measured (no GPU here)")
    figure(trials, devices, methods, args.out)
    if args.json:
        Path(args.json).write_text(json.dumps({"row": row.name, "devices": {d: device_name(d) for d in devices},
                                               "missing": missing, "trials": trials, "summary": result}, indent=1))
        print(f"json: {args.json}")


if __name__ == "__main__":
    main()
