"""Gymnasium environments over the lift test's world (``import naf_bench.envs.lift_env`` registers NafBench/Lift-v0)."""
