"""How trials are run (not what they compute): the options ``run``, ``tables`` and ``ablate`` share.

What a trial computes lives in :class:`naf_bench.config.BenchConfig` (and in
its hash); these options only choose where and how fast it runs, plus two
conveniences that expand into config overrides. The command line is built
from this dataclass's fields and docstrings (:mod:`naf_bench.cli`), so the
defaults exist once.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.errors import NafBenchError

EXECUTORS = ("local", "ray")
"""Where a sweep's trials run: ``local`` (this process, or spawned processes on this machine) or ``ray`` (Ray
actors: a local instance, or an existing cluster); :func:`check_executor`."""

RAY_INSTALL_HINT = 'pip install -e ".[ray]"'
"""How to install the optional Ray dependency (the ``ray`` extra of pyproject.toml)."""


def check_executor(executor: str, ray_address: str | None = None) -> None:
    """Raise :class:`NafBenchError` for an unknown executor, an address without Ray, or Ray not installed.
    Imports Ray only for ``executor == "ray"``."""
    if executor not in EXECUTORS:
        raise NafBenchError(f"unknown executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    if ray_address is not None and executor != "ray":
        raise NafBenchError("--ray-address applies to --executor ray only")
    if executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError as exc:
            raise NafBenchError(f"--executor ray needs Ray, which is not installed ({exc}): {RAY_INSTALL_HINT}") from None


@dataclass(frozen=True)
class RunOptions:
    """Execution options of the commands that run trials."""

    backbone: str | None = None
    """Feature backbone: a shorthand of ``--set features.backbone=NAME`` (default: that setting, i.e. synthetic)."""
    device: str = "cpu"
    """Torch device for fields and optimisation: cpu or cuda."""
    workers: int = 1
    """Trials in parallel: processes (or Ray actors) kept busy across the whole sweep, each preparing a (row, method) once."""
    threads: int = 1
    """Torch threads per process (1 is fastest with --workers 2 on a 2-core machine); with Ray, the CPUs an actor takes."""
    executor: str = "local"
    """Where trials run: local (this machine's processes) or ray (one Ray actor a worker; needs the ray extra)."""
    ray_address: str | None = None
    """Ray cluster for --executor ray: auto, HOST:PORT or ray://HOST:10001 (default: a local instance of workers x threads CPUs on 127.0.0.1, stopped after)."""
    plugins: tuple[str, ...] = ()
    """Modules imported first, in this process and in every worker (they may register methods, backbones, fields)."""
    overrides: tuple[str, ...] = ()
    """Config overrides ``section.field=value`` (see ``naf-bench config``)."""

    def check(self) -> None:
        """Raise :class:`NafBenchError` for a bad option (nothing is written before this passes)."""
        if self.workers < 1:
            raise NafBenchError(f"--workers must be at least 1, got {self.workers}")
        if self.threads < 1:
            raise NafBenchError(f"--threads must be at least 1, got {self.threads}")
        check_executor(self.executor, self.ray_address)
        if self.device != "cpu":
            import torch

            if not self.device.startswith("cuda") or not torch.cuda.is_available():
                allowed = "cpu, cuda" if torch.cuda.is_available() else "cpu"
                raise NafBenchError(f"device {self.device!r} is not available; allowed: {allowed}")

    def apply(self) -> None:
        """Check the options, set this process's torch threads and import the plugins (before any trial runs)."""
        self.check()
        import torch

        from naf_bench.plugins import load_plugins

        # oversubscribed OpenMP threads spin against each other; each worker process sets 1 of its own
        torch.set_num_threads(self.threads)
        load_plugins(self.plugins)

    def config(self) -> BenchConfig:
        """The benchmark config these options select: the overrides, then ``backbone`` (validated by name)."""
        cfg = apply_overrides(BenchConfig(), self.overrides)
        if self.backbone is not None:
            from naf_bench.features.backbones import BACKBONES

            BACKBONES.get(self.backbone)
            cfg = dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, backbone=self.backbone))
        return cfg
