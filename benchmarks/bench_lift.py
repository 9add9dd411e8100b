"""Lift-test speed: simulated seconds per wall second for a full grasp-approach-squeeze-lift-hold.

Target: at least 5x real time on one core. Runs the committed smoke demo
(``primitives_cylinder``) ``--repeats`` times and times the physics phase
(IK is reported apart).

    python benchmarks/bench_lift.py [--repeats 5] [--demo primitives_cylinder]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.eval.demos import load_demo
from naf_bench.scene.tasks import scene_for
from naf_bench.lift.protocol import LiftTest
from naf_bench.viz import _figure, figure_png_bytes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--demo", default="primitives_cylinder")
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "results" / "figures" / "bench_lift.png"))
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
    print(f"simulated {result.measures['simulated_s']:.2f} s per trial; physics {np.median([f for f in factors]):.1f}x real time "
          f"(min {min(factors):.1f}x, max {max(factors):.1f}x); IK {np.median(ik_s):.2f} s per trial")
    print(f"target >= 5x real time: {'PASS' if median >= 5 else 'MISS'}")

    plt = _figure()
    fig, ax = plt.subplots(figsize=(5.5, 2.8), dpi=110)
    ax.bar(range(len(factors)), factors, color="#4c72b0")
    ax.axhline(5, color="k", ls="--", lw=1, label="target 5x")
    ax.set_xlabel("repeat")
    ax.set_ylabel("simulated s / wall s")
    ax.set_title(f"Lift test speed ({args.demo}, {result.measures['simulated_s']:.1f} s simulated)")
    ax.legend()
    fig.tight_layout()
    Path(args.out).write_bytes(figure_png_bytes(fig))
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
