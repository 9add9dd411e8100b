"""The device benchmark's pieces (benchmarks/bench_device.py): which devices run, and the CPU / GPU summary."""

from __future__ import annotations

import sys

import pytest
import torch

from naf_bench.paths import PROJECT_ROOT

sys.path.insert(0, str(PROJECT_ROOT / "benchmarks"))
import bench_device  # noqa: E402


def _trial(device, method, seed, wall, optimise, outcome):
    timings = dict.fromkeys(bench_device.STAGES, 0.0) | {"optimise": optimise}
    return {"device": device, "method": method, "seed": seed, "wall_s": wall, "timings_s": timings, "outcome": outcome}


def test_a_missing_gpu_is_reported_not_run():
    have, missing = bench_device.available_devices(["cpu", "cuda"])
    assert have[0] == "cpu"
    if not torch.cuda.is_available():
        assert have == ["cpu"] and missing and missing[0].startswith("cuda: not available")


def test_summary_gives_the_cpu_over_gpu_ratio_and_the_outcome_agreement():
    trials = [_trial("cpu", "dff", 0, 40.0, 30.0, "success"), _trial("cpu", "dff", 1, 60.0, 50.0, "dropped"),
              _trial("cuda", "dff", 0, 10.0, 5.0, "success"), _trial("cuda", "dff", 1, 10.0, 5.0, "success")]
    result = bench_device.summary(trials, ["cpu", "cuda"], ["dff"])
    assert result["per_device"]["dff cpu"]["trial_s"] == pytest.approx(50.0)
    assert result["ratio"]["dff"] == {"trial": pytest.approx(5.0), "optimise": pytest.approx(8.0)}
    assert result["agreement"]["dff"] == "1 of 2 seeds"


def test_summary_without_a_gpu_has_no_ratio():
    result = bench_device.summary([_trial("cpu", "naf", 0, 40.0, 30.0, "success")], ["cpu"], ["naf"])
    assert result["ratio"] == {} and result["per_device"]["naf cpu"]["n"] == 1
