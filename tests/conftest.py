"""Shared fixtures. Rendering is offscreen through EGL."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses

import pytest

from naf_bench.config import BenchConfig, DepthNoiseConfig


@pytest.fixture(scope="session")
def noiseless_config() -> BenchConfig:
    return dataclasses.replace(BenchConfig(), noise=DepthNoiseConfig(enabled=False))


@pytest.fixture(scope="session")
def primitives_clean(noiseless_config):
    """The primitives scene (seed 0) sensed without depth noise."""
    from naf_bench.sensing.observe import observe
    from naf_bench.scene.tasks import TASKS

    return observe(TASKS.get("primitives"), 0, noiseless_config)


@pytest.fixture(scope="session")
def primitives_noisy():
    """The primitives scene (seed 0) sensed with the default depth-noise model."""
    from naf_bench.sensing.observe import observe
    from naf_bench.scene.tasks import TASKS

    return observe(TASKS.get("primitives"), 0, BenchConfig())
