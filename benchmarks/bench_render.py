"""Render-and-fuse time for the four corner cameras at full resolution (640 x 576).

Target: under 1.5 s per scene on the 2-core development machine. Stages timed
separately: offscreen rendering of RGB, depth and segmentation for four
cameras (with depth noise), back-projection and fusion, segmentation (crop +
RANSAC), voxel downsampling and outlier removal.

    python benchmarks/bench_render.py [--repeats 5]
"""

from __future__ import annotations

import os
import time

import numpy as np
from _common import benchmark_parser, pyplot, stacked_barh, write_figure

from naf_bench.config import BenchConfig
from naf_bench.scene.tasks import TASKS, seed_streams
from naf_bench.scene.world import build_world
from naf_bench.sensing.cameras import Cameras
from naf_bench.sensing.pointcloud import fuse_views, remove_isolated_points, segment_scene, voxel_downsample


def main() -> None:
    parser = benchmark_parser(__doc__, "bench_render", repeats=5)
    parser.add_argument("--task", default="primitives")
    args = parser.parse_args()

    cfg = BenchConfig()
    scene_rng, noise_rng, ransac_rng = seed_streams(0, 3)
    task = TASKS.get(args.task)
    world = build_world(task.sample_scene(scene_rng, cfg.world), cfg.world, cfg.camera)
    stages = {"render 4 RGBD views": [], "back-project + fuse": [], "crop + RANSAC": [], "voxel + outliers": []}
    with Cameras(world, cfg.camera) as cams:
        cams.render(cfg.noise, noise_rng)  # warm-up: GL context and buffers
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            views = cams.render(cfg.noise, noise_rng)
            t1 = time.perf_counter()
            fused = fuse_views(views)
            t2 = time.perf_counter()
            seg = segment_scene(fused, "ransac", cfg.cloud, ransac_rng)
            t3 = time.perf_counter()
            remove_isolated_points(voxel_downsample(seg, cfg.cloud.voxel_size_m), cfg.cloud.outlier_radius_m, cfg.cloud.outlier_min_neighbours)
            t4 = time.perf_counter()
            for key, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                stages[key].append(dt)
    medians = {k: float(np.median(v)) for k, v in stages.items()}
    total = sum(medians.values())
    for k, v in medians.items():
        print(f"{k:24s} {v * 1000:8.1f} ms")
    print(f"{'total (median stages)':24s} {total * 1000:8.1f} ms   target < 1500 ms   {'PASS' if total < 1.5 else 'MISS'}")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 2.6), dpi=110)
    left = stacked_barh(ax, [0], {f"{k} ({v * 1000:.0f} ms)": [v] for k, v in medians.items()},
                        colours=["#4c72b0", "#dd8452", "#55a868", "#c44e52"])[0]
    ax.axvline(1.5, color="k", ls="--", lw=1, label="target 1.5 s")
    ax.set_yticks([])
    ax.set_xlabel("seconds per scene (median of %d, %s, %d cores)" % (args.repeats, args.task, os.cpu_count() or 0))
    ax.set_title("Render and fuse: four 640x576 RGBD cameras")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_xlim(0, max(1.6, left * 1.1))
    fig.tight_layout()
    write_figure(fig, args.out)


if __name__ == "__main__":
    main()
