"""Do baked fields give the trials the exact fields give? Outcomes of the same trials three ways, side by side.

For each (row, method, seed) the whole trial (sense to lift) runs three times:

- ``exact``: the exact field at every query (``fields.bake.enabled=false``);
- ``exact_moved``: the same, with every query point moved by 1 micrometre (a fixed random direction per query
  point): how far the exact path agrees with itself, the noise floor the baked path is held to;
- ``baked``: the default (``fields.bake``: lazily baked grids, trilinear lookup).

Acceptance (issue 30): baked and exact agree on the outcome at least as often as exact and exact_moved do, and no
(row, method) success count differs by more than 1 between baked and exact. One JSON line a trial is appended to
``--records`` as it ends, so an interrupted run resumes where it stopped (``--shard K/N`` splits the trials over
processes); ``--summary`` prints the agreement table from the records alone.

    python benchmarks/bench_bake_agreement.py --shard 0/2 &  python benchmarks/bench_bake_agreement.py --shard 1/2
    python benchmarks/bench_bake_agreement.py --summary
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import torch
from _common import benchmark_parser

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.trials import prepare_row, run_trial
from naf_bench.fields.base import FeatureField
from naf_bench.methods import Method
from naf_bench.paths import PROJECT_ROOT

ROWS = ("scene/monkey_back->monkey_in_context", "scene/monkey_right_arm->monkey_in_context",
        "object/horse_back->giraffe (horse, rhino)")
METHODS = ("naf", "sparsedff", "dff")
VARIANTS = ("exact", "exact_moved", "baked")
MOVE_M = 1e-6
"""How far ``exact_moved`` moves every query point (m)."""


class MovedQueries(FeatureField):
    """``field`` asked at every query point moved by ``MOVE_M`` in a fixed random direction (one per query slot)."""

    def __init__(self, field: FeatureField, seed: int):
        self.field, self.dim, self.device, self.support_points = field, field.dim, field.device, field.support_points
        self.generator = torch.Generator().manual_seed(seed)
        self.offsets = torch.empty(0, 3)

    def query(self, points: torch.Tensor) -> torch.Tensor:
        if len(self.offsets) < len(points):
            extra = torch.randn(len(points) - len(self.offsets), 3, generator=self.generator)
            self.offsets = torch.cat([self.offsets, MOVE_M * extra / extra.norm(dim=1, keepdim=True)])
        return self.field.query(points + self.offsets[:len(points)].to(points))


@dataclasses.dataclass(frozen=True)
class MovedMethod(Method):
    """A method whose test-scene field is asked at queries moved by 1 micrometre (the record keeps its name)."""

    def build_field(self, scene, cfg, pretrained, device: str = "cpu"):
        return MovedQueries(super().build_field(scene, cfg, pretrained, device), seed=0)


def variant_config(variant: str) -> BenchConfig:
    return apply_overrides(BenchConfig(), [f"fields.bake.enabled={'true' if variant == 'baked' else 'false'}"])


def run(records: Path, shard: tuple[int, int], seeds: list[int], rows, methods, variants=VARIANTS) -> None:
    done = set()
    if records.is_file():
        done = {(r["variant"], r["row"], r["method"], r["seed"]) for r in map(json.loads, records.read_text().splitlines())}
    exp = load_experiments()
    jobs = [(v, r, m) for r in rows for m in methods for v in variants]
    jobs = [j for k, j in enumerate(jobs) if k % shard[1] == shard[0]]
    records.parent.mkdir(parents=True, exist_ok=True)
    for variant, row_name, method in jobs:
        todo = [s for s in seeds if (variant, row_name, method, s) not in done]
        if not todo:
            continue
        cfg = variant_config(variant)
        ctx = prepare_row(exp.row(row_name), method, cfg)
        if variant == "exact_moved":
            ctx = dataclasses.replace(ctx, method=MovedMethod(**{f.name: getattr(ctx.method, f.name)
                                                                 for f in dataclasses.fields(Method)}))
        for seed in todo:
            t0 = time.perf_counter()
            record = run_trial(ctx, seed).to_dict()
            line = {"variant": variant, "row": row_name, "method": method, "seed": seed, "outcome": record["outcome"],
                    "success": record["success"], "energy": record["optimisation"]["energy"],
                    "position": [float(x) for x in record["grasp"]["position"]],
                    "rotation": [[float(x) for x in r] for r in record["grasp"]["rotation"]],
                    "steps_run": record["optimisation"]["steps_run"],
                    "field_evaluation": record["optimisation"]["field_evaluation"], "timings_s": record["timings_s"],
                    "wall_s": time.perf_counter() - t0, "torch_threads": torch.get_num_threads(),
                    "git_commit": record["versions"].get("git_commit"), "git_dirty": record["versions"].get("git_dirty")}
            with records.open("a") as f:
                f.write(json.dumps(line) + "\n")
            print(f"{variant:11s} {row_name} {method:9s} seed {seed}: {record['outcome']} ({line['wall_s']:.1f} s)", flush=True)


def summary(records: Path) -> str:
    """The agreement table (markdown) from the records."""
    import numpy as np

    trials = defaultdict(dict)
    for r in map(json.loads, records.read_text().splitlines()):
        trials[(r["row"], r["method"], r["seed"])][r["variant"]] = r
    complete = {k: v for k, v in trials.items() if all(x in v for x in VARIANTS)}

    def angle_deg(a, b):
        c = (np.trace(np.asarray(a).T @ np.asarray(b)) - 1) / 2
        return float(np.degrees(np.arccos(np.clip(c, -1, 1))))

    lines = ["| row | method | trials | exact successes | baked successes | exact_moved successes | outcome agrees: baked/exact "
             "| exact_moved/exact | palm moved (cm, median): baked | exact_moved | palm turned (deg, median): baked | exact_moved |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    totals = defaultdict(int)
    for row in ROWS:
        for method in METHODS:
            cell = [v for (r, m, _), v in sorted(complete.items()) if r == row and m == method]
            if not cell:
                continue
            succ = {v: sum(t[v]["success"] for t in cell) for v in VARIANTS}
            agree_b = sum(t["baked"]["outcome"] == t["exact"]["outcome"] for t in cell)
            agree_m = sum(t["exact_moved"]["outcome"] == t["exact"]["outcome"] for t in cell)
            move = {v: np.median([100 * np.linalg.norm(np.subtract(t[v]["position"], t["exact"]["position"])) for t in cell])
                    for v in ("baked", "exact_moved")}
            turn = {v: np.median([angle_deg(t[v]["rotation"], t["exact"]["rotation"]) for t in cell]) for v in ("baked", "exact_moved")}
            lines.append(f"| {row} | {method} | {len(cell)} | {succ['exact']} | {succ['baked']} | {succ['exact_moved']} | "
                         f"{agree_b}/{len(cell)} | {agree_m}/{len(cell)} | {move['baked']:.2f} | {move['exact_moved']:.2f} | "
                         f"{turn['baked']:.1f} | {turn['exact_moved']:.1f} |")
            totals["n"] += len(cell)
            totals["agree_b"] += agree_b
            totals["agree_m"] += agree_m
            totals["max_diff"] = max(totals["max_diff"], abs(succ["baked"] - succ["exact"]))
    lines.append(f"\nAll: outcome agrees baked/exact {totals['agree_b']}/{totals['n']}, exact_moved/exact "
                 f"{totals['agree_m']}/{totals['n']}; largest (row, method) success-count difference baked - exact: "
                 f"{totals['max_diff']}.")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = benchmark_parser(__doc__, "bench_bake_agreement")
    parser.add_argument("--records", default=str(PROJECT_ROOT / "results" / "bake" / "agreement.jsonl"))
    parser.add_argument("--shard", default="0/1", help="K/N: run every N-th job from the K-th")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--rows", default=";".join(ROWS), help="row names separated by semicolons")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--variants", default=",".join(VARIANTS),
                        help="which of the three to run (e.g. only baked, after the baked path changed)")
    parser.add_argument("--summary", action="store_true", help="print the agreement table from the records and stop")
    args = parser.parse_args(argv)
    records = Path(args.records)
    if args.summary:
        print(summary(records))
        return
    torch.set_num_threads(1)
    lo, _, hi = args.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    k, _, n = args.shard.partition("/")
    unknown = sorted(set(args.variants.split(",")) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variant(s) {', '.join(unknown)}; allowed: {', '.join(VARIANTS)}")
    run(records, (int(k), int(n)), seeds, args.rows.split(";"), args.methods.split(","), tuple(args.variants.split(",")))
    print(summary(records))


if __name__ == "__main__":
    main(sys.argv[1:])
