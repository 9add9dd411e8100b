"""Search settings against the field's own minimum, on single trials, without a sweep.

For each seed: the descent started at the true grasp (``truth-descent``, lift-tested; what the field-minimum column
records), the energy at the true grasp itself (``at-truth``, no step), then one random-start search per variant,
lift-tested. Each line: final energy E, palm distance dm (cm) and angle deg from the true grasp, mean joint error dj
(rad), seconds, the energy's terms. A variant is ``default`` or comma-separated ``optim`` settings.

    MUJOCO_GL=egl python benchmarks/bench_search_variants.py "sanity/monkey_right_arm->monkey" dff 0,1,2,3 \\
        default joint_lr_scale=1.0

Rows: any table row, or a sanity row (``sanity/<demo>-><test>``, run with the sanity experiment's flawless features).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.eval import stages
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.field_minimum import rotation_angle_deg, truth_grasp
from naf_bench.eval.sanity import sanity_config
from naf_bench.eval.stages import SceneRequest
from naf_bench.eval.trials import prepare_row
from naf_bench.lift.protocol import Grasp, LiftTest
from naf_bench.optim.transfer import transfer_grasp


def parse_variant(text: str, optim) -> dict:
    """``a=1,b=x`` -> settings of ``optim``'s types."""
    if text == "default":
        return {}
    out = {}
    for item in text.split(","):
        key, value = item.split("=")
        current = getattr(optim, key)
        out[key] = value == "true" if isinstance(current, bool) else type(current)(value)
    return out


def main(row_name: str, method: str, seeds: list[int], variants: list[str]) -> None:
    torch.set_num_threads(1)
    exp, cfg = load_experiments(), BenchConfig()
    if row_name.startswith("sanity/"):
        row, cfg = next(r for r in exp.sanity.rows() if r.name == row_name), sanity_config(cfg)
    else:
        row = exp.row(row_name)
    ctx = prepare_row(row, method, cfg, "cpu")
    for seed in seeds:
        sensed = stages.sense(SceneRequest(row.test, seed), cfg)
        featured = stages.features(sensed, ctx.backbone, cfg)
        field = stages.field(featured, ctx.method, ctx.pretrained, cfg, "cpu")
        test = LiftTest(sensed.scene, sensed.scene.target, ctx.demo.target_parts, cfg)
        truth = truth_grasp(sensed, ctx, test)

        def search(optim, start=None, lift=True) -> dict:
            t0 = time.perf_counter()
            r = transfer_grasp(ctx.hand, field.field, ctx.demo_features, featured.features.points, optim,
                               torch.Generator().manual_seed(seed), start=start, demo_rotation=ctx.demo.grasp.rotation,
                               demo_distances=ctx.demo_distances)
            out = {"E": round(r.energy, 4), "dm": round(float(np.linalg.norm(r.position - truth.position)) * 100, 1),
                   "deg": round(rotation_angle_deg(r.rotation, truth.rotation), 1),
                   "dj": round(float(np.abs(r.joints - truth.joints).mean()), 3), "s": round(time.perf_counter() - t0, 1),
                   "terms": {k: round(v, 4) for k, v in r.terms.items()}}
            if lift:
                out["lift"] = test.run(Grasp(r.position, r.rotation, r.joints)).outcome
            return out

        start = ctx.hand.pack(truth.position[None], truth.rotation[None], truth.joints[None])
        print(seed, "truth-descent", search(cfg.optim, start), flush=True)
        print(seed, "at-truth", search(dataclasses.replace(cfg.optim, steps=0), start, lift=False), flush=True)
        for v in variants:
            print(seed, v, search(dataclasses.replace(cfg.optim, **parse_variant(v, cfg.optim))), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], [int(s) for s in sys.argv[3].split(",")], sys.argv[4:] or ["default"])
