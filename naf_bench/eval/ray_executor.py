"""The ``ray`` executor: a sweep's workers as Ray actors, on a local instance or an existing cluster.

One actor a worker (:class:`_SweepActor`, a :class:`naf_bench.eval.runs.Worker` whose messages are
returned by its calls instead of sent down a pipe), so each actor prepares a (row, method) once and
keeps it for its next seeds; the sweep's scheduler and its records stay in the driver
(:func:`naf_bench.eval.runs._drive`), exactly as with local processes. A trial is two actor calls,
``prepare`` then ``run``, so the scheduler learns of a finished pre-training (which idle workers may
be waiting for) before the trial ends.

Without an address a local instance is started for the sweep (``workers x threads`` CPUs, no
dashboard, listening on 127.0.0.1 only) and stopped after it; with one (``auto``, ``HOST:PORT``,
``ray://HOST:10001``) the sweep connects to that cluster and disconnects after, leaving it running; a
process already connected to Ray is used as it is (and left connected). Every node needs naf-bench
(and its task and asset files) installed, the same version as the driver; plugin modules that are not
installed packages are shipped with the job (Ray's ``py_modules``). Ray is imported only here, and
only when a sweep runs on it.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError

OBJECT_STORE_BYTES = 256 * 2**20
"""Object store of a local instance (bytes): the jobs and records a sweep passes are kilobytes, and Ray's default
(30% of the memory) would reserve shared memory that the trials need."""


class _SweepActor:
    """A sweep worker in a Ray actor process: ``prepare`` and ``run`` return :class:`~naf_bench.eval.runs.Worker`'s
    messages, the log lines written meanwhile first (as ``("log", text)``)."""

    def __init__(self, cfg: BenchConfig, device: str, threads: int, plugins: tuple[str, ...]):
        from naf_bench.eval.runs import Worker, setup_worker

        self.logs: list[str] = []
        self.worker = Worker(cfg, device, self.logs.append, failure=setup_worker(threads, plugins))

    def _with_logs(self, messages: list[tuple]) -> list[tuple]:
        logs = [("log", text) for text in self.logs]
        self.logs.clear()
        return logs + messages

    def prepare(self, job) -> list[tuple]:
        return self._with_logs(self.worker.prepare(job))

    def run(self, job) -> list[tuple]:
        return self._with_logs([self.worker.run(job)])


def plugin_paths(plugins) -> list[str]:
    """The files or folders of the (imported) plugin modules' top-level packages to ship to the actors: all but
    naf_bench and the installed packages (expected on every node, like naf_bench)."""
    import sysconfig

    installed = {Path(sysconfig.get_paths()[k]).resolve() for k in ("purelib", "platlib")}
    paths = []
    for name in plugins:
        top = name.split(".")[0]
        module = sys.modules.get(top)
        if top == "naf_bench" or module is None:
            continue
        places = list(getattr(module, "__path__", None) or [module.__file__])
        if len(places) != 1 or places[0] is None:  # a namespace package: Ray ships one folder only
            continue
        path = Path(places[0]).resolve()
        if not any(path.is_relative_to(p) for p in installed):
            paths.append(str(path))
    return sorted(set(paths))


@contextmanager
def _loopback_only():
    """Ray binds a node's servers to its routable address unless it believes it runs alone (its setting for Windows
    and macOS, read when it picks the node's address): a local instance is started believing so, so that it listens
    on 127.0.0.1 only. Nothing changes where the setting is gone (another Ray version)."""
    try:
        from ray._private import ray_constants
    except ImportError:
        yield
        return
    if not hasattr(ray_constants, "ENABLE_RAY_CLUSTER"):
        yield
        return
    before = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = before


AUTH_HINT = "RAY_AUTH_MODE=token and the cluster's token in ~/.ray/auth_token or RAY_AUTH_TOKEN"
"""What a driver needs to join a cluster with Ray's token authentication (Ray 2.60's `ray start` turns it on)."""


def _is_loopback(address: str) -> bool:
    """Whether a Ray address (``HOST:PORT``, ``ray://HOST:PORT``, ``auto``) names this machine's loopback interface."""
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _reason(exc: BaseException, limit: int = 300) -> str:
    """Ray's account of a lost actor or task, on one line: its process and how it ended where Ray says so (the whole
    story is in Ray's logs), else the start of Ray's message."""
    import re

    text = " ".join(str(exc).split())
    pid = re.search(r"\bpid: (\d+)", text)
    kind = re.search(r"Worker exit type: (\w+)", text)
    detail = re.search(r"Worker exit detail: (.*?\.)(?: |$)", text)
    if pid or kind:
        return ", ".join(part for part in (f"pid {pid[1]}" if pid else "", kind[1] if kind else "",
                                           detail[1] if detail else "") if part)
    return text if len(text) <= limit else text[:limit] + " ..."


class RayBackend:
    """Sweep workers as Ray actors (a backend of :func:`naf_bench.eval.runs._drive`)."""

    noun = "Ray actor"

    def __init__(self, cfg: BenchConfig, device: str, threads: int, plugins: tuple[str, ...], address: str | None,
                 log: Callable[[str], None]):
        self.cfg, self.device, self.threads, self.plugins = cfg, device, threads, tuple(plugins)
        self.address, self.log = address, log
        self.actors: dict[int, object] = {}
        self.calls: dict = {}
        """Ray object ref -> (worker, job, "prepare" or "run") of every call not yet answered."""
        self.connected = False
        """Whether this backend called ray.init (and so calls ray.shutdown)."""
        self.actor_class = None

    def _connect(self, n: int) -> None:
        import ray

        if ray.is_initialized():
            self.log("ray: using this process's Ray connection as it is")
            return
        paths = plugin_paths(self.plugins)
        runtime_env = {"py_modules": paths} if paths else None
        common = {"runtime_env": runtime_env, "logging_level": "warning", "log_to_driver": True}
        try:
            if self.address is None:
                with _loopback_only():
                    ray.init(address="local", num_cpus=n * self.threads, include_dashboard=False,
                             object_store_memory=OBJECT_STORE_BYTES, **common)
            elif _is_loopback(self.address):  # else Ray swaps 127.0.0.1 for this machine's routable address
                with _loopback_only():
                    ray.init(address=self.address, **common)
            else:
                ray.init(address=self.address, **common)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            if self.address is None:
                raise NafBenchError(f"cannot start a local Ray instance: {_reason(exc)}") from exc
            raise NafBenchError(f"cannot connect to the Ray cluster at {self.address!r}: {_reason(exc)} (a cluster that "
                                f"`ray start` made uses token authentication: run with {AUTH_HINT})") from exc
        self.connected = True
        cpus = ray.cluster_resources().get("CPU", 0)
        try:
            where = ray.get_runtime_context().gcs_address
        except Exception:  # noqa: BLE001  not known to a Ray Client connection
            where = self.address
        kind = "local instance" if self.address is None else "cluster"
        self.log(f"ray: {kind} at {where}, {cpus:g} CPUs" + (f"; shipping plugins {', '.join(paths)}" if paths else ""))

    def start(self, n: int) -> list[int]:
        import ray

        self._connect(n)
        have = ray.cluster_resources()
        gpus = 1 if self.device.startswith("cuda") else 0  # Ray hides the GPUs from an actor that asks for none
        fit = int(have.get("CPU", 0) // self.threads)
        if gpus:
            fit = min(fit, int(have.get("GPU", 0)))
        if fit < 1:
            raise NafBenchError(f"the Ray cluster has {have.get('CPU', 0):g} CPUs and {have.get('GPU', 0):g} GPUs; "
                                f"each actor takes {self.threads} CPU(s) (--threads) and {gpus} GPU(s) (--device)")
        if fit < n:  # an actor the cluster has no room for never starts, and its jobs would wait forever
            self.log(f"ray: room for {fit} actors, not {n}: running {fit}")
            n = fit
        # the actors are never restarted by Ray: the driver replaces a dead one and runs its trial again itself
        self.actor_class = ray.remote(num_cpus=self.threads, num_gpus=gpus, max_restarts=0,
                                      max_task_retries=0)(_SweepActor)
        return [self._new_actor() for _ in range(n)]

    def _new_actor(self) -> int:
        index = len(self.actors)
        self.actors[index] = self.actor_class.remote(self.cfg, self.device, self.threads, self.plugins)
        return index

    def replace(self, worker: int) -> int:
        return self._new_actor()

    def send(self, worker: int, job) -> None:
        self.calls[self.actors[worker].prepare.remote(job)] = (worker, job, "prepare")

    def events(self) -> list[tuple[int, tuple]]:
        import ray
        from ray import exceptions as rex

        ready: list = []
        while not ready:  # a bounded wait keeps Ctrl-C prompt
            ready, _ = ray.wait(list(self.calls), num_returns=1, timeout=1.0)
        out = []
        for ref in ready:
            worker, job, phase = self.calls.pop(ref)
            try:
                replies = ray.get(ref)
            except (rex.RayActorError, rex.WorkerCrashedError, rex.ObjectLostError) as exc:
                out.append((worker, ("died", _reason(exc))))
                continue
            except rex.RayError as exc:  # e.g. its runtime environment could not be set up
                out.append((worker, ("error", job.key, job.seed, str(exc))))
                continue
            out += [(worker, msg) for msg in replies]
            if phase == "prepare" and not (replies and replies[-1][0] == "error"):
                self.calls[self.actors[worker].run.remote(job)] = (worker, job, "run")
        return out

    def close(self) -> None:
        import ray

        if not ray.is_initialized():
            return
        for actor in self.actors.values():
            try:
                ray.kill(actor, no_restart=True)
            except Exception:  # noqa: BLE001  already gone
                pass
        if self.connected:  # a local instance stops; a cluster is only disconnected from
            ray.shutdown()
