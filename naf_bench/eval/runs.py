"""Runs of many trials: a sweep over (row, method, seed) kept busy on N workers, resumable, with plugins.

A run writes one record a trial under ``OUT/records/`` (:mod:`naf_bench.eval.records`);
records of other settings or input files (another :func:`naf_bench.eval.records.config_hash`)
are refused, never replaced.

A sweep (:func:`run_sweep`) is a list of :class:`SweepGroup` (a row, a method, its seeds). With
``workers > 1`` it starts that many spawned processes (one torch thread each by default) and hands
each idle one the next trial chosen by :class:`Scheduler`: a seed of a (row, method) it has already
prepared, else a (row, method) nobody has started, else a seed of one prepared elsewhere. So no
process idles at the end of a row, and a (row, method) is prepared (pre-trained, the demo's target
features computed) at most once a process, never in the driver. The driver alone writes records
(atomically), as each trial comes back: an interrupted sweep keeps every finished trial and reruns
none of them. With ``workers == 1`` the same scheduler runs the trials in this process.

Where the workers live is a backend of the one driver loop (:func:`_drive`): this process, spawned
processes (executor ``local``), or Ray actors (executor ``ray``, :mod:`naf_bench.eval.ray_executor`).
A worker that dies loses only the trial it was running: it is replaced and that trial is handed out once
more; a trial lost twice stops the sweep like a trial that raises, and has no record.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Hashable

import torch

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Row
from naf_bench.eval.records import (
    check_same_settings,
    read_record,
    record_path,
    row_config_hash,
    write_record,
)
from naf_bench.eval.trials import prepare_row, run_trial
from naf_bench.plugins import load_plugins

CONTEXTS_PER_WORKER = 2
"""Prepared (row, method) contexts a process keeps (least recently used dropped first): the scheduler sends a
process back to an older one only when it steals work, so two are enough."""

SWEEP_LOG_VERSION = 2
"""Bumped whenever the layout of a sweep's JSON (``OUT/sweeps/*.json``) changes."""


def existing_records(out: Path, row: Row, method: str, seeds) -> dict[int, Path]:
    """The records of ``seeds`` already under ``out``, by seed."""
    return {s: record_path(out, row.name, method, s) for s in seeds if record_path(out, row.name, method, s).is_file()}


def check_resume(out: Path, row: Row, method: str, seeds, resume: bool, cfg: BenchConfig) -> list[int]:
    """Seeds still to run. Existing records need ``resume`` and the same config hash; nothing is overwritten."""
    done = existing_records(out, row, method, seeds)
    if done and not resume:
        raise NafBenchError(f"{len(done)} trial records of {row.name!r} / {method} already exist under {out}: "
                            "pass --resume to finish the run, or --out to write elsewhere (nothing was overwritten)")
    check_same_settings(done.values(), row_config_hash(cfg, row))
    return [s for s in seeds if s not in done]


@dataclass(frozen=True)
class SweepGroup:
    """One (row, method) of a sweep and the trial seeds it should have."""

    row: Row
    method: str
    seeds: tuple[int, ...]
    trial: Callable | None = None
    """What one trial is: ``trial(context, seed, mcap_path) -> TrialRecord``; None: the lift trial
    (:func:`~naf_bench.eval.trials.run_trial`). It is sent to the worker processes, so a module-level function or
    a :func:`functools.partial` of one (e.g. the ablation's lift-free evaluation)."""

    @property
    def key(self) -> tuple[str, str]:
        return (self.row.name, self.method)


@dataclass
class SweepResult:
    """What a sweep did: every record (old and new) by (row name, method) in seed order, and its bookkeeping."""

    records: dict[tuple[str, str], list[dict]]
    wall_s: float
    """Wall time (s) of the whole sweep, from the first check of existing records to the last record written."""
    trials_run: int
    trials_reused: int
    """Records found from an earlier run (resume) and kept."""
    processes: int
    """Processes that ran trials: 1 (this one) or the started workers."""
    preparations: list[tuple[int, tuple[str, str]]]
    """(process, (row name, method)) of every preparation done, in order."""
    busy_s: list[float] = field(default_factory=list)
    """Per worker (replacements of dead ones included), seconds between handing it a trial and getting its record
    (preparation included)."""
    executor: str = "local"
    retried: list[str] = field(default_factory=list)
    """Trials lost with their worker and handed out again, each with the worker's death."""
    failure: str | None = None
    """What stopped the sweep, None when nothing did."""


# -- which trial an idle process runs next ---------------------------------------------------------------


class Scheduler:
    """Hands out (group key, seed) jobs to processes so that none idles while work remains and expensive
    preparations are not repeated.

    ``order``: the group keys in sweep order; ``todo``: the seeds still to run of each; ``shared``: per key,
    what its preparation leaves for others to reuse (the identity of a disk-cached pre-training), or None
    when a preparation shares nothing (no pre-training, or caching off). A process is given, in turn:

    1. a seed of a group it holds prepared (the most recently used first);
    2. a group nobody has started, in sweep order, unless its shared pre-training is being made right now by
       another process (that one would be trained twice);
    3. a seed of a group started elsewhere (the one with most seeds left): prepared again here, but from the
       disk cache once another process has made it.

    Otherwise it waits: only while another process makes a pre-training that it could load afterwards.
    The process's report of the contexts it holds (:meth:`prepared`, :meth:`finished`) is authoritative.
    """

    def __init__(self, order: list[Hashable], todo: dict[Hashable, list[int]], shared: dict[Hashable, Hashable | None]):
        self.order = list(order)
        self.pending = {k: deque(todo.get(k, ())) for k in self.order}
        self.shared = {k: shared.get(k) for k in self.order}
        self.held: dict[int, list[Hashable]] = {}
        """Per process, the group keys it holds prepared, least recently used first."""
        self.preparing: dict[int, Hashable] = {}
        """Per process, the group it is preparing now (handed out but not yet reported prepared)."""
        self.in_flight: dict[int, tuple[Hashable, int]] = {}
        self.shared_ready: set = set()
        self.preparations: list[tuple[int, Hashable]] = []
        """(process, key) of every preparation reported, in order."""

    def remaining(self) -> int:
        """Seeds not yet handed out."""
        return sum(len(q) for q in self.pending.values())

    def _started(self, key) -> bool:
        return any(key in keys for keys in self.held.values()) or key in self.preparing.values()

    def _shared_busy(self, key, worker: int) -> bool:
        """Whether another process is making the pre-training ``key`` would reuse."""
        s = self.shared[key]
        return s is not None and s not in self.shared_ready and any(
            w != worker and self.shared[k] == s for w, k in self.preparing.items())

    def next_job(self, worker: int) -> tuple[Hashable, int] | None:
        """The job ``worker`` runs next, or None (nothing left for it now: wait, or stop when nothing remains)."""
        if worker in self.in_flight:
            raise ValueError(f"process {worker} already runs {self.in_flight[worker]}")
        for key in reversed(self.held.get(worker, [])):
            if self.pending.get(key):
                return self._take(worker, key)
        for key in self.order:
            if self.pending[key] and not self._started(key) and not self._shared_busy(key, worker):
                return self._take(worker, key)
        stealable = [k for k in self.order if self.pending[k] and not self._shared_busy(k, worker)]
        if stealable:
            return self._take(worker, max(stealable, key=lambda k: len(self.pending[k])))  # first of the longest
        return None

    def _take(self, worker: int, key) -> tuple[Hashable, int]:
        seed = self.pending[key].popleft()
        self.in_flight[worker] = (key, seed)
        if key not in self.held.get(worker, []):
            self.preparing[worker] = key
        return key, seed

    def prepared(self, worker: int, key, held: list[Hashable]) -> None:
        """``worker`` finished preparing ``key`` and now holds ``held`` (least recently used first)."""
        self.preparing.pop(worker, None)
        self.held[worker] = list(held)
        self.preparations.append((worker, key))
        if self.shared[key] is not None:
            self.shared_ready.add(self.shared[key])

    def finished(self, worker: int, held: list[Hashable] | None = None) -> tuple[Hashable, int]:
        """``worker``'s trial is done (its record is in); the (key, seed) it ran."""
        self.preparing.pop(worker, None)
        if held is not None:
            self.held[worker] = list(held)
        return self.in_flight.pop(worker)

    def lost(self, worker: int) -> tuple[Hashable, int]:
        """``worker`` died: it holds nothing any more. The (key, seed) it was running, not done."""
        self.preparing.pop(worker, None)
        self.held.pop(worker, None)
        return self.in_flight.pop(worker)

    def retry(self, key, seed: int) -> None:
        """Hand ``seed`` of ``key`` out again, before the group's other seeds (a trial lost with its worker)."""
        self.pending[key].appendleft(seed)

    def stop(self) -> None:
        """Hand out nothing more (after a failure): the trials in flight still finish."""
        for q in self.pending.values():
            q.clear()


def _shared_preparation(group: SweepGroup, cfg: BenchConfig) -> Hashable | None:
    """What preparing ``group`` leaves on disk for other processes: its pre-training's identity (field kind and
    scenes; the settings are the sweep's), or None when it has no pre-training or caching is off."""
    from naf_bench.fields.base import cache_folder
    from naf_bench.methods import METHODS

    kind = METHODS.get(group.method).field_kind()
    if not kind.needs_pretraining or cache_folder(cfg.fields.cache_dir) is None:
        return None
    return (kind.name, tuple(group.row.pretrain))


# -- the workers: what runs a job, wherever it runs -------------------------------------------------------


class _Contexts:
    """A worker's prepared (row, method) contexts, least recently used dropped first."""

    def __init__(self, cfg: BenchConfig, device: str, size: int = CONTEXTS_PER_WORKER):
        self.cfg, self.device, self.size = cfg, device, size
        self.items: OrderedDict = OrderedDict()

    def get(self, row: Row, method: str, log: Callable[[str], None]):
        """(context, whether it was prepared now)."""
        key = (row.name, method)
        if key in self.items:
            self.items.move_to_end(key)
            return self.items[key], False
        ctx = prepare_row(row, method, self.cfg, self.device, log)
        self.items[key] = ctx
        while len(self.items) > self.size:
            self.items.popitem(last=False)
        return ctx, True

    def keys(self) -> list:
        return list(self.items)


@dataclass(frozen=True)
class Job:
    """One trial as the driver hands it to a worker (sent to other processes and Ray actors: picklable)."""

    row: Row
    method: str
    seed: int
    record_dir: str
    """Folder of the trial's MCAP recording ("" for none); written by the worker itself."""
    trial: Callable | None = None
    """:attr:`SweepGroup.trial`."""

    @property
    def key(self) -> tuple[str, str]:
        return (self.row.name, self.method)


def _mcap_path(record_dir, seed: int) -> Path | None:
    return Path(record_dir) / f"seed_{seed:03d}.mcap" if record_dir else None


class Worker:
    """The trial-running side of a sweep, the same in this process, a spawned process and a Ray actor: keeps
    :data:`CONTEXTS_PER_WORKER` prepared (row, method) contexts and answers a job with messages for the driver:
    ``("prepared", key, held keys)``, ``("done", key, seed, record, held keys)``, ``("error", key, seed, traceback)``
    (its log lines go to ``log``). ``catch`` False lets a trial's exception propagate (this process: a bug shows its
    own traceback); ``failure`` (a traceback, e.g. of a plugin import) fails every job."""

    def __init__(self, cfg: BenchConfig, device: str, log: Callable[[str], None], catch: bool = True,
                 failure: str | None = None):
        self.contexts, self.log, self.catch, self.failure = _Contexts(cfg, device), log, catch, failure

    def _error(self, job: Job) -> tuple:
        import traceback

        if not self.catch:
            raise  # the exception being handled where this is called
        return ("error", job.key, job.seed, traceback.format_exc())

    def prepare(self, job: Job) -> list[tuple]:
        """Prepare the job's (row, method) unless held: ``[("prepared", ...)]``, ``[]`` (held already) or ``[("error", ...)]``."""
        if self.failure:
            return [("error", job.key, job.seed, self.failure)]
        try:
            _, new = self.contexts.get(job.row, job.method, self.log)
        except Exception:  # noqa: BLE001  the driver stops the sweep and names this trial
            return [self._error(job)]
        return [("prepared", job.key, self.contexts.keys())] if new else []

    def run(self, job: Job) -> tuple:
        """Run the trial (after :meth:`prepare`): ``("done", ...)`` or ``("error", ...)``."""
        try:
            ctx, _ = self.contexts.get(job.row, job.method, self.log)
            rec = (job.trial or run_trial)(ctx, job.seed, _mcap_path(job.record_dir, job.seed)).to_dict()
        except Exception:  # noqa: BLE001
            return self._error(job)
        return ("done", job.key, job.seed, rec, self.contexts.keys())


def setup_worker(threads: int, plugins: tuple[str, ...]) -> str | None:
    """Make a fresh process a sweep worker: offscreen rendering, ``threads`` torch threads, the plugins imported
    (it has none of the driver's imports). The traceback of a plugin that failed to import (the failure of every
    job it is given), else None."""
    import traceback

    from naf_bench.eval.records import software_versions

    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(threads)
    software_versions()  # cached now: records name the commit this process loaded, not one made while it runs
    try:
        load_plugins(plugins)
    except Exception:  # noqa: BLE001  reported as the failure of the first trial it is given
        return traceback.format_exc()
    return None


def _worker_main(conn, cfg: BenchConfig, device: str, threads: int, plugins: tuple[str, ...]) -> None:
    """A spawned sweep process: answer the jobs the driver sends until it sends None (messages: :class:`Worker`'s
    and ``("log", text)``)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's: it stops the processes itself
    worker = Worker(cfg, device, lambda s: conn.send(("log", s)), failure=setup_worker(threads, plugins))
    while (job := conn.recv()) is not None:
        replies = worker.prepare(job)
        for msg in replies:
            conn.send(msg)
        if not (replies and replies[-1][0] == "error"):
            conn.send(worker.run(job))


# -- the backends: where the workers live ------------------------------------------------------------------
#
# The driver (:func:`_drive`) needs five things of a backend: ``start(n)`` (worker ids), ``send(worker, job)``,
# ``events()`` (blocks until a worker reports: (worker, message) pairs, the messages of :class:`Worker`, ``("log",
# text)``, or ``("died", reason)`` when a worker was lost with its job), ``replace(worker)`` (a new worker in place of
# a dead one: its id) and ``close()``; ``noun`` names a worker in messages. Local: :class:`_HereBackend` (this process)
# and :class:`_ProcessBackend` (spawned processes); Ray: :class:`naf_bench.eval.ray_executor.RayBackend`.


class _HereBackend:
    """Every job in this process, one at a time."""

    noun = "process"

    def __init__(self, cfg: BenchConfig, device: str, log: Callable[[str], None]):
        self.worker, self.job = Worker(cfg, device, log, catch=False), None

    def start(self, n: int) -> list[int]:
        return [0]

    def send(self, worker: int, job: Job) -> None:
        self.job = job

    def events(self):
        job, self.job = self.job, None
        for msg in self.worker.prepare(job):
            yield 0, msg  # taken in before the trial runs, as from any other worker
        yield 0, self.worker.run(job)

    def replace(self, worker: int) -> int:
        raise AssertionError("this process cannot die and go on")

    def close(self) -> None:
        pass


class _ProcessBackend:
    """Spawned processes on this machine, one job at a time each, talking through pipes."""

    noun = "process"

    def __init__(self, cfg: BenchConfig, device: str, threads: int, plugins: tuple[str, ...]):
        import multiprocessing

        self.args = (cfg, device, threads, plugins)
        self.mp = multiprocessing.get_context("spawn")
        self.procs: dict[int, tuple] = {}
        """Worker id -> (process, pipe)."""
        self.busy: set[int] = set()
        self.lost: list[tuple[int, tuple]] = []
        """Deaths found when sending, reported by the next :meth:`events`."""

    def _spawn(self) -> int:
        index = len(self.procs)
        parent, child = self.mp.Pipe()
        proc = self.mp.Process(target=_worker_main, args=(child, *self.args), daemon=True, name=f"naf-bench-sweep-{index}")
        proc.start()
        child.close()
        self.procs[index] = (proc, parent)
        return index

    def start(self, n: int) -> list[int]:
        return [self._spawn() for _ in range(n)]

    def replace(self, worker: int) -> int:
        return self._spawn()

    def send(self, worker: int, job: Job) -> None:
        self.busy.add(worker)
        try:
            self.procs[worker][1].send(job)
        except OSError:  # it died while idle
            self.busy.discard(worker)
            self.procs[worker][0].join(timeout=5)
            self.lost.append((worker, ("died", f"exit code {self.procs[worker][0].exitcode}")))

    def events(self) -> list[tuple[int, tuple]]:
        from multiprocessing.connection import wait

        if self.lost:
            lost, self.lost = self.lost, []
            return lost
        handles = {}
        for w in self.busy:
            proc, conn = self.procs[w]
            handles[conn] = handles[proc.sentinel] = w
        out = []
        for handle in wait(list(handles)):
            w = handles[handle]
            proc, conn = self.procs[w]
            if w not in self.busy:  # its job ended through its other handle
                continue
            if handle is proc.sentinel and conn.poll():
                continue  # its last messages (or the end of its pipe) are read through the pipe
            try:
                msg = None if handle is proc.sentinel else conn.recv()
            except (EOFError, OSError):  # the pipe ended with the process
                msg = None
            if msg is None:
                self.busy.discard(w)
                proc.join(timeout=5)  # reaped, so that its exit code is known
                out.append((w, ("died", f"exit code {proc.exitcode}")))
                continue
            if msg[0] in ("done", "error"):
                self.busy.discard(w)
            out.append((w, msg))
        return out

    def close(self) -> None:
        for w, (proc, conn) in self.procs.items():
            if w not in self.busy and proc.is_alive():
                try:
                    conn.send(None)
                except OSError:
                    pass
        for w, (proc, conn) in self.procs.items():
            proc.join(timeout=0 if w in self.busy else 30)  # a busy one (Ctrl-C) is stopped at once
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=10)
            conn.close()


def _backend(executor: str, workers: int, cfg: BenchConfig, device: str, threads: int, plugins: tuple[str, ...],
             ray_address: str | None, log: Callable[[str], None]):
    if executor == "ray":
        from naf_bench.eval.ray_executor import RayBackend

        return RayBackend(cfg, device, threads, plugins, ray_address, log)
    if workers == 1:
        return _HereBackend(cfg, device, log)
    return _ProcessBackend(cfg, device, threads, plugins)


# -- the driver ----------------------------------------------------------------------------------------


class _Sweep:
    """The driver's bookkeeping: records by group, the progress bar, the callbacks, what was lost and retried."""

    def __init__(self, groups: list[SweepGroup], done: dict, out: Path, log, progress: bool, group_done, total: int):
        from tqdm import tqdm

        self.groups = {g.key: g for g in groups}
        self.done = done
        self.out, self.log, self.group_done = Path(out), log, group_done
        self.bar = tqdm(total=total, desc="sweep", unit="trial", disable=not progress or not total, leave=False, dynamic_ncols=True)
        self.trials_run = 0
        self.retried: list[str] = []
        """Trials lost with their worker and handed out again, with the reason."""
        self.failure: str | None = None
        """What stopped the sweep (a trial that raised, or was lost twice), None while none did."""
        self.processes: int | None = None
        """Workers started (a Ray cluster may have room for fewer than asked), once started."""

    def say(self, text: str) -> None:
        with self.bar.external_write_mode():
            self.log(text)

    def record(self, key, seed: int, rec: dict) -> None:
        """Write one finished trial's record (atomically) and report it."""
        group = self.groups[key]
        write_record(record_path(self.out, group.row.name, group.method, seed), rec)
        self.done[key][seed] = rec
        self.trials_run += 1
        self.bar.update(1)
        t = rec.get("timings_s", {})
        total = sum(v for v in t.values() if isinstance(v, float))
        self.bar.write(f"  {group.method} | {group.row.name} seed {seed}: {rec.get('outcome', '-'):<12} rise "
                       f"{_fmt(rec.get('measures', {}).get('height_gain_m'))} m, {total:.1f} s  {rec.get('reason', '')}")
        if len(self.done[key]) == len(group.seeds) and self.group_done is not None:
            with self.bar.external_write_mode():
                self.group_done(group, [self.done[key][s] for s in group.seeds])

    def close(self) -> None:
        self.bar.close()


def _drive(scheduler: Scheduler, sweep: _Sweep, backend, n: int, record_dir) -> list[float]:
    """Every job on ``n`` workers of ``backend``, each idle one given the scheduler's next; the seconds each worker
    was busy. The driver alone writes records, as each comes back. A worker lost with its trial (``died``) is
    replaced and the trial handed out once more; the first trial that fails (raises, or is lost twice) stops the
    handing out, the trials in flight still finish and are recorded, then it is raised naming its trial. The backend
    is closed in every case."""
    record_dir = str(record_dir) if record_dir else ""
    live: list[int] = []
    since: dict[int, float] = {}
    """Per worker in flight, when its trial was handed out (perf_counter)."""
    busy: dict[int, float] = {}
    retried: set = set()

    def dispatch(w: int) -> None:
        job = scheduler.next_job(w)
        if job is not None:
            key, seed = job
            group = sweep.groups[key]
            since[w] = time.perf_counter()
            backend.send(w, Job(group.row, group.method, seed, record_dir, group.trial))

    def settle(w: int) -> None:
        busy[w] += time.perf_counter() - since.pop(w)

    def fail(text: str) -> None:
        sweep.failure = sweep.failure or text
        scheduler.stop()

    try:
        for w in backend.start(n):
            live.append(w)
            busy[w] = 0.0
        sweep.processes = len(live)
        for w in live:
            dispatch(w)
        while since:
            for w, msg in backend.events():
                kind = msg[0]
                if kind == "log":
                    sweep.say(msg[1])
                elif kind == "prepared":
                    scheduler.prepared(w, msg[1], msg[2])
                elif kind == "done":
                    _, key, seed, rec, held = msg
                    scheduler.finished(w, held)
                    settle(w)
                    sweep.record(key, seed, rec)
                elif kind == "error":
                    _, key, seed, trace = msg
                    scheduler.finished(w)
                    settle(w)
                    fail(f"{key[1]} on {key[0]!r} seed {seed} failed:\n{trace}")
                elif kind == "died":
                    key, seed = scheduler.lost(w)
                    settle(w)
                    live.remove(w)
                    what = f"the {backend.noun} running {key[1]} on {key[0]!r} seed {seed} died ({msg[1]})"
                    if (key, seed) in retried:
                        fail(f"{what}, the second time it ran that trial: no record written")
                    elif sweep.failure is None:
                        retried.add((key, seed))
                        sweep.retried.append(what)
                        sweep.say(f"{what}: the trial runs again")
                        scheduler.retry(key, seed)
                        new = backend.replace(w)
                        live.append(new)
                        busy[new] = 0.0
            # a finished or prepared worker frees jobs (and shared pre-training) for the idle ones
            for w in live:
                if w not in since:
                    dispatch(w)
    finally:
        backend.close()
    if sweep.failure:
        raise NafBenchError(f"sweep stopped: {sweep.failure}")
    return [busy[w] for w in sorted(busy)]


def run_sweep(groups: list[SweepGroup], cfg: BenchConfig, out: Path, resume: bool = False, workers: int = 1,
              threads: int = 1, device: str = "cpu", record_dir: Path | None = None,
              log: Callable[[str], None] = print, progress: bool = True, plugins: tuple[str, ...] = (),
              group_done: Callable[[SweepGroup, list[dict]], None] | None = None,
              sweep_log: Path | None = None, executor: str = "local", ray_address: str | None = None) -> SweepResult:
    """Run (or finish) every trial of ``groups``; every record, old and new.

    Every group's existing records are checked (``resume``, same config hash) before anything runs.
    ``executor`` "local": ``workers`` > 1 runs the trials on that many spawned processes with ``threads`` torch
    threads each, 1 in this process; "ray": on ``workers`` Ray actors (:mod:`naf_bench.eval.ray_executor`) of a
    local instance, or of the cluster at ``ray_address``. ``plugins`` (module names) are imported here and in every
    worker first. ``group_done(group, records)`` is called once each group has all its records (at the start for
    groups already complete). With ``sweep_log`` (a folder), the sweep's wall time and bookkeeping are written there
    as JSON (:func:`write_sweep_log`) whenever it ran a trial, also when it is interrupted or fails.
    """
    from naf_bench.eval.options import check_executor
    from naf_bench.eval.records import software_versions

    start, started_utc = time.perf_counter(), datetime.now(timezone.utc)
    check_executor(executor, ray_address)
    versions = software_versions()  # the code that starts the sweep (a commit may land while it runs)
    if workers < 1:
        raise NafBenchError(f"workers must be at least 1, got {workers}")
    keys = [g.key for g in groups]
    if len(set(keys)) != len(keys):
        raise NafBenchError("a sweep lists a (row, method) twice: " + ", ".join(
            f"{m} on {r!r}" for r, m in sorted({k for k in keys if keys.count(k) > 1})))
    plugins = tuple(plugins)
    load_plugins(plugins)
    todo = {g.key: check_resume(out, g.row, g.method, list(g.seeds), resume, cfg) for g in groups}
    done = {g.key: {s: read_record(p) for s, p in existing_records(out, g.row, g.method, g.seeds).items()} for g in groups}
    reused = sum(len(d) for d in done.values())
    total = sum(len(t) for t in todo.values())
    if reused:
        log(f"resuming: {reused} of {reused + total} trials already recorded")
    if group_done is not None:
        for g in groups:
            if not todo[g.key]:
                group_done(g, [done[g.key][s] for s in g.seeds])
    processes = 1 if workers == 1 and executor == "local" else max(1, min(workers, total))
    scheduler = Scheduler(keys, todo, {g.key: _shared_preparation(g, cfg) for g in groups})
    sweep = _Sweep(groups, done, out, log, progress, group_done, total)
    status, busy = "failed", []
    try:
        if total:
            backend = _backend(executor, workers, cfg, device, threads, plugins, ray_address, sweep.say)
            busy = _drive(scheduler, sweep, backend, processes, record_dir)
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        sweep.close()
        result = SweepResult({g.key: [done[g.key][s] for s in g.seeds if s in done[g.key]] for g in groups},
                             time.perf_counter() - start, sweep.trials_run, reused, sweep.processes or processes,
                             list(scheduler.preparations), busy, executor, list(sweep.retried), sweep.failure)
        if sweep_log is not None and result.trials_run:
            write_sweep_log(sweep_log, result, groups, cfg, started_utc, status, workers=workers, threads=threads,
                            device=device, versions=versions)
    return result


def write_sweep_log(folder: Path, result: SweepResult, groups: list[SweepGroup], cfg: BenchConfig,
                    started_utc: datetime, status: str, workers: int, threads: int, device: str,
                    versions: dict | None = None) -> Path:
    """``folder/<UTC start>.json``: what a sweep ran and how long it took (wall s, measured by the sweep), with
    ``versions`` (default: this process's :func:`naf_bench.eval.records.software_versions`); the path written.
    :func:`naf_bench.eval.tables.sweeps_markdown` makes a table of these files."""
    from naf_bench.eval.records import config_hash, software_versions
    from naf_bench.io import ensure_writable_dir, write_stamped_json

    return write_stamped_json(ensure_writable_dir(Path(folder)), "sweep", started_utc, {
        "sweep_version": SWEEP_LOG_VERSION, "status": status,
        "started_utc": started_utc.isoformat(timespec="seconds"),
        "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "wall_s": round(result.wall_s, 3), "trials_run": result.trials_run, "trials_reused": result.trials_reused,
        "trials_total": sum(len(g.seeds) for g in groups),
        "rows": list(dict.fromkeys(g.row.name for g in groups)), "methods": list(dict.fromkeys(g.method for g in groups)),
        "executor": result.executor, "workers": int(workers), "processes": result.processes, "threads": int(threads),
        "device": device, "retried": list(result.retried), "failure": result.failure,
        "preparations": len(result.preparations), "busy_s": [round(b, 3) for b in result.busy_s],
        "cpu_count": os.cpu_count(), "config_hash": config_hash(cfg),
        "versions": versions if versions is not None else software_versions(),
    })


def run_row(row: Row, method: str, seeds, cfg: BenchConfig, out: Path, resume: bool = False, workers: int = 1,
            device: str = "cpu", record_dir: Path | None = None, log: Callable[[str], None] = print,
            progress: bool = True, plugins: tuple[str, ...] = (), threads: int = 1, executor: str = "local",
            ray_address: str | None = None) -> list[dict]:
    """Run (or finish) the trials of ``row`` with ``method`` for ``seeds``; every record, old and new, by seed.
    A sweep of one group (:func:`run_sweep`)."""
    group = SweepGroup(row, method, tuple(seeds))
    result = run_sweep([group], cfg, out, resume=resume, workers=workers, threads=threads, device=device,
                       record_dir=record_dir, log=log, progress=progress, plugins=plugins, executor=executor,
                       ray_address=ray_address)
    return result.records[group.key]


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:+.3f}"


def summarise(records: list[dict]) -> str:
    """``"NAF: 7/10 [0.40, 0.89] success; outcomes: success 7, dropped 3"``."""
    from collections import Counter

    from naf_bench.eval.metrics import format_rate

    n = len(records)
    k = sum(1 for r in records if r.get("success"))
    outcomes = Counter(r.get("outcome") for r in records)
    return f"{format_rate(k, n)} success; outcomes: " + ", ".join(f"{o} {c}" for o, c in outcomes.most_common())

