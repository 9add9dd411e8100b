"""NAF pre-training on real task scenes: keypoints, held-out retrieval against steps and learning rate, and cost.

Scenes: the ``monkey`` task sensed with the default config and the synthetic
backbone; pre-training seeds 1000-1003 (as ``naf-bench field``), held-out
seeds 1004-1005. Printed (docs/naf.md quotes a run):

1. cyclic-MNN keypoints over the 4 pre-training scenes: the first decoder's
   rule (512 farthest points, k = 5, chains may share points) against the
   default (the 2048-point IDW support, k = 1% of it, no point in two
   keypoints), and the 512-point subset under the default rule;
2. for each learning rate, held-out retrieval every ``--every`` steps up to
   ``--steps``: on the 20% of keypoints kept out of training (training
   scenes) and on every cyclic-MNN keypoint of the two held-out scenes
   (queries ``retrieval_jitter_m`` off the keypoints; top-1 cross-scene
   retrieval, chance 1/K), with IDW, ``dff_sharp`` and ``naf_idw_residual``
   on the same queries as references;
3. forward + backward of 10 x 500 query points (0-6 cm off the cloud) on
   the 2048-point support, one torch thread: dff, naf (and naf with 0 or 1
   hidden blocks), dff_sharp, naf_idw_residual. The machine may be shared,
   so every kind is timed in turn, round after round, and each ratio is the
   median over rounds of (kind / dff in the same round).

    python benchmarks/bench_naf_pretraining.py [--steps 300] [--every 25] [--lrs 1e-3,3e-3,1e-2,3e-2] [--rounds 15]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from naf_bench.config import BenchConfig  # noqa: E402
from naf_bench.features.backbones import make_backbone  # noqa: E402
from naf_bench.fields import dff_sharp as sharp  # noqa: E402
from naf_bench.fields import naf as core  # noqa: E402
from naf_bench.fields import naf_idw_residual as residual  # noqa: E402
from naf_bench.fields.idw import IDWField, thinned  # noqa: E402
from naf_bench.fields.show import sense_task_scene  # noqa: E402
from naf_bench.scene.tasks import TASKS  # noqa: E402


def keypoint_counts(scenes, fields_cfg) -> dict:
    torch_feats = lambda sel: [torch.tensor(f[sel(p)]) for p, f in scenes]  # noqa: E731
    order = list(range(len(scenes)))
    fps512 = lambda p: core.farthest_point_sampling(p, 512)  # noqa: E731
    support = lambda p: thinned(p, fields_cfg.idw)  # noqa: E731
    frac = fields_cfg.naf.mnn_fraction
    return {"512 points, k=5, chains may share points (the first decoder's rule)":
                len(core.cyclic_mnn(torch_feats(fps512), order, 5, unique=False)),
            "512 points, k=5": len(core.cyclic_mnn(torch_feats(fps512), order, 5)),
            f"512 points, k={core.mnn_rank(fields_cfg.naf, [512])} (1%)": len(core.cyclic_mnn(torch_feats(fps512), order, core.mnn_rank(fields_cfg.naf, [512]))),
            f"{fields_cfg.idw.max_support_points}-point support, k={core.mnn_rank(fields_cfg.naf, [fields_cfg.idw.max_support_points])} ({frac:.0%}, default)":
                len(core.cyclic_mnn(torch_feats(support), order, core.mnn_rank(fields_cfg.naf, [fields_cfg.idw.max_support_points])))}


def references(train, held_set, fields_cfg) -> dict:
    """Held-out-scene retrieval of IDW, dff_sharp and naf_idw_residual (each trained with its defaults on ``train``)."""
    ncfg = fields_cfg.naf
    q = core.jittered_queries(held_set, held_set.train, ncfg.retrieval_jitter_m, torch.Generator().manual_seed(12345))
    out = {"idw": core.cross_scene_retrieval(core.idw_fields(held_set, fields_cfg.idw.eps_m2), q)}
    model, log = sharp.pretrain(train, fields_cfg.dff_sharp, ncfg, fields_cfg.idw, torch.Generator().manual_seed(0))
    out[f"dff_sharp (p={log['power']:.2f})"] = core.cross_scene_retrieval(
        [lambda x, p=model.prepare(pts, f): model.query(x, p) for pts, f in held_set.supports], q)
    dec, _ = residual.pretrain(train, fields_cfg.naf_idw_residual, fields_cfg.idw, torch.Generator().manual_seed(0))
    fields = []
    for pts, f in held_set.supports:
        keep = torch.as_tensor(residual.key_subset(pts.numpy(), fields_cfg.naf_idw_residual.key_points))
        keys = dec.prepare(pts[keep], f[keep])
        fields.append(lambda x, k=keys: dec.query(x, k))
    out["naf_idw_residual"] = core.cross_scene_retrieval(fields, q)
    return out


def curves(train, held_set, fields_cfg, lrs, steps, every) -> dict:
    out = {}
    for lr in lrs:
        cfg = dataclasses.replace(fields_cfg.naf, learning_rate=lr, iterations=steps)
        t0 = time.perf_counter()
        _, log = core.pretrain(train, cfg, fields_cfg.idw, torch.Generator().manual_seed(0), curve_every=every, curve_sets=[held_set])
        out[lr] = {"curve": [(c["step"], *c["retrieval"]) for c in log["curve"]], "losses": log["losses"],
                   "idw_heldout_keypoints": log["heldout_retrieval"]["idw"], "seconds": time.perf_counter() - t0,
                   "heldout_keypoints": log["heldout_keypoints"]}
        print(f"lr {lr:g}: {steps} steps in {out[lr]['seconds']:.0f} s; IDW on the held-out keypoints "
              f"{out[lr]['idw_heldout_keypoints']:.3f}; loss {np.mean(log['losses'][:5]):.2f} -> {np.mean(log['losses'][-5:]):.2f}")
        for step, kp, scenes in out[lr]["curve"]:
            print(f"    step {step:4d}: held-out keypoints {kp:.3f}   held-out scenes {scenes:.3f}")
    return out


def query_points(points: np.ndarray, rng: np.random.Generator) -> torch.Tensor:
    base = points[rng.integers(0, len(points), 5000)]
    d = rng.normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return torch.tensor(base + d * rng.uniform(0.0, 0.06, (5000, 1)), dtype=torch.float32).reshape(10, 500, 3)


def costs(scene, fields_cfg, rounds: int) -> dict:
    keep = thinned(scene.points, fields_cfg.idw)
    pts, feats = scene.points[keep], scene.fused_features[keep]
    chunk = fields_cfg.idw.chunk_pairs
    fields = {"dff": IDWField(pts, feats, fields_cfg.idw)}
    for layers in (fields_cfg.naf.layers, 1, 0):
        cfg = dataclasses.replace(fields_cfg.naf, layers=layers)
        name = "naf" if layers == fields_cfg.naf.layers else f"naf layers={layers}"
        if name in fields:
            continue
        dec = core.NAFDecoder(scene.dim, cfg, fields_cfg.idw.eps_m2, torch.Generator().manual_seed(0))
        torch.nn.init.normal_(dec.final_q.weight, std=0.3)  # as after training: every path does work
        fields[name] = core.NAFField(dec, pts, feats, chunk)
    fields["dff_sharp"] = sharp.SharpIDWField(sharp.SharpIDW(1.5, fields_cfg.idw.eps_m2), pts, feats, chunk)
    rk = residual.key_subset(scene.points, fields_cfg.naf_idw_residual.key_points)
    rdec = residual.IDWResidualDecoder(scene.dim, fields_cfg.naf_idw_residual, fields_cfg.idw.eps_m2, torch.Generator().manual_seed(0))
    fields["naf_idw_residual (512 keys)"] = core.NAFField(rdec, scene.points[rk], scene.fused_features[rk], chunk)
    q = query_points(scene.points, np.random.default_rng(0))

    def run(field):
        qq = q.clone().requires_grad_(True)
        field(qq).abs().sum().backward()

    for f in fields.values():
        run(f)
    wall = {k: [] for k in fields}
    for _ in range(rounds):
        for name, f in fields.items():
            t0 = time.perf_counter()
            run(f)
            wall[name].append(time.perf_counter() - t0)
    base = np.array(wall["dff"])
    out = {}
    for name, t in wall.items():
        out[name] = {"ms": 1000 * float(np.median(t)), "ratio": float(np.median(np.array(t) / base))}
        print(f"{name:28s} forward+backward 10 x 500: median {out[name]['ms']:6.1f} ms, {out[name]['ratio']:.2f} x dff")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="monkey")
    parser.add_argument("--pretrain-seeds", default="1000,1001,1002,1003")
    parser.add_argument("--heldout-seeds", default="1004,1005")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--every", type=int, default=25)
    parser.add_argument("--lrs", default="1e-3,3e-3,1e-2,3e-2")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--skip", default="", help="comma-separated parts to skip: keypoints, references, curves, costs")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args()
    torch.set_num_threads(1)
    skip = set(filter(None, args.skip.split(",")))
    cfg = BenchConfig()
    fields_cfg = dataclasses.replace(cfg.fields, cache_dir="")
    task, backbone = TASKS.get(args.task), make_backbone(cfg.features)
    t0 = time.perf_counter()
    pre = [sense_task_scene(task, int(s), cfg, backbone) for s in args.pretrain_seeds.split(",")]
    held = [sense_task_scene(task, int(s), cfg, backbone) for s in args.heldout_seeds.split(",")]
    print(f"sensed {len(pre) + len(held)} {args.task} scenes in {time.perf_counter() - t0:.0f} s "
          f"({[len(s) for s in pre + held]} points, C = {pre[0].dim})")
    train = [(s.points, s.fused_features) for s in pre]
    held_set = core.training_set([(s.points, s.fused_features) for s in held], dataclasses.replace(fields_cfg.naf, heldout_fraction=0.0),
                                 fields_cfg.idw, torch.Generator().manual_seed(1))
    print(f"held-out scenes: {held_set.keypoints} cyclic-MNN keypoints (chance {1 / held_set.keypoints:.4f})")
    result: dict = {"default_naf": dataclasses.asdict(fields_cfg.naf)}
    if "keypoints" not in skip:
        result["keypoints"] = keypoint_counts(train, fields_cfg)
        for k, v in result["keypoints"].items():
            print(f"keypoints over {len(train)} scenes, {k}: {v}")
    if "references" not in skip:
        result["references"] = references(train, held_set, fields_cfg)
        print("held-out scenes, references: " + ", ".join(f"{k} {v:.3f}" for k, v in result["references"].items()))
    if "curves" not in skip:
        result["curves"] = curves(train, held_set, fields_cfg, [float(x) for x in args.lrs.split(",")], args.steps, args.every)
    if "costs" not in skip:
        result["costs"] = costs(held[0], fields_cfg, args.rounds)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
