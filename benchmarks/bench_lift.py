"""Lift-test speed: simulated seconds per wall second for a full grasp-approach-squeeze-lift-hold.

Target: at least 5x real time on one core. Runs the committed smoke demo
(``primitives_cylinder``) ``--repeats`` times and times the physics phase
(IK is reported apart).

    python benchmarks/bench_lift.py [--repeats 5] [--demo primitives_cylinder]
"""

from __future__ import annotations

import numpy as np
from _common import benchmark_parser, pyplot, write_figure

from naf_bench.config import BenchConfig
from naf_bench.eval.demos import load_demo
from naf_bench.lift.protocol import LiftTest
from naf_bench.scene.tasks import scene_for


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_lift", repeats=5)
    parser.add_argument("--demo", default="primitives_cylinder")
    args = parser.parse_args()

    demo = load_demo(args.demo)
    lift = LiftTest(scene_for(demo.task, demo.seed), demo.target, demo.target_parts, BenchConfig())
    factors, ik_s, outcomes = [], [], []
    for _ in range(args.repeats):
        result = lift.run(demo.grasp)
        factors.append(result.measures["simulated_s"] / result.timings_s["physics"])
        ik_s.append(result.timings_s["ik"])
        outcomes.append(result.outcome)
    median = float(np.median(factors))
    print(f"demo {args.demo}: outcomes {outcomes}")
    print(f"simulated {result.measures['simulated_s']:.2f} s per trial; physics {median:.1f}x real time "
          f"(min {min(factors):.1f}x, max {max(factors):.1f}x); IK {np.median(ik_s):.2f} s per trial")
    print(f"target >= 5x real time: {'PASS' if median >= 5 else 'MISS'}")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 2.8), dpi=110)
    ax.bar(range(len(factors)), factors, color="#4c72b0")
    ax.axhline(5, color="k", ls="--", lw=1, label="target 5x")
    ax.set_xlabel("repeat")
    ax.set_ylabel("simulated s / wall s")
    ax.set_title(f"Lift test speed ({args.demo}, {result.measures['simulated_s']:.1f} s simulated)")
    ax.legend()
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
