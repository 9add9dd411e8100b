"""Sweeps over rows x methods x seeds: the scheduler keeps every process busy and prepares a (row, method) once a
process; a sweep resumes without losing or repeating a trial, records its wall time, and on two processes gives
the records of one."""

import json
import shutil

import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval.experiments import Row, SceneRef
from naf_bench.eval.records import record_path
from naf_bench.eval.runs import Scheduler, SweepGroup

ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})
ROW_B = Row("test/primitives-b", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})
QUIET = {"progress": False, "log": lambda s: None}


# -- the scheduler, simulated (no trials) ----------------------------------------------------------------


def _simulate(groups: dict, shared: dict, workers: int, trial_s=10.0, train_s=30.0, load_s=4.0, prep_s=2.0, held_max=2):
    """Run ``Scheduler`` against simulated processes: a trial takes ``trial_s``; preparing a group takes ``train_s``
    when its shared pre-training is not on disk yet, ``load_s`` when it is, ``prep_s`` when it has none. The
    processes keep ``held_max`` contexts (least recently used dropped). What happened, in simulated seconds."""
    order = list(groups)
    sched = Scheduler(order, groups, shared)
    clock, on_disk = 0.0, set()
    held = {w: [] for w in range(workers)}
    events = []  # (time, worker, kind, key, seed)
    runs, trainings, idle = [], [], []
    busy_until = {}  # worker -> (end time, key, seed, prepared?)

    def start(w):
        job = sched.next_job(w)
        if job is None:
            return False
        key, seed = job
        t = clock
        if key not in held[w]:
            s = shared[key]
            if s is None:
                t += prep_s
            elif s in on_disk:
                t += load_s
            else:
                t += train_s
                trainings.append(s)
            events.append((t, w, "prepared", key))
        busy_until[w] = (t + trial_s, key, seed)
        return True

    for w in range(workers):
        start(w)
    while busy_until or sched.remaining():
        # the next event: a preparation ending or a trial ending
        nxt = min([(e[0], 0, e) for e in events] + [(v[0], 1, (w, v)) for w, v in busy_until.items()], key=lambda x: x[:2])
        new_clock = nxt[0]
        for w in range(workers):
            if w not in busy_until and sched.remaining():
                idle.append((w, clock, new_clock, dict(sched.preparing)))
        clock = new_clock
        if nxt[1] == 0:
            _, w, _, key = nxt[2]
            events.remove(nxt[2])
            held[w] = [k for k in held[w] if k != key] + [key]
            held[w] = held[w][-held_max:]
            if shared[key] is not None:
                on_disk.add(shared[key])
            sched.prepared(w, key, held[w])
        else:
            w, (_, key, seed) = nxt[2]
            del busy_until[w]
            sched.finished(w, held[w])
            runs.append((key, seed))
        for w in range(workers):
            if w not in busy_until:
                start(w)
    return {"runs": runs, "trainings": trainings, "idle": [i for i in idle if i[2] > i[1]], "makespan": clock,
            "preparations": sched.preparations}


def _sweep(rows=4, methods=("naf", "dff"), seeds=5):
    groups = {(f"row{r}", m): list(range(seeds)) for r in range(rows) for m in methods}
    shared = {(r, m): (("naf", r) if m == "naf" else None) for r, m in groups}
    return groups, shared


def test_no_process_idles_at_the_end_of_a_row_when_nothing_is_pretrained():
    groups, _ = _sweep(rows=3, methods=("dff",), seeds=3)  # 9 trials on 2 processes: rows of odd length
    out = _simulate(groups, {k: None for k in groups}, workers=2)
    assert sorted(out["runs"]) == sorted((k, s) for k, ss in groups.items() for s in ss)  # each trial exactly once
    assert out["idle"] == []  # never idle while a trial was still to hand out
    # 9 trials of 10 s and 2 s preparations on 2 processes: the last trial ends one trial after the busiest
    assert out["makespan"] <= 5 * 10.0 + 3 * 2.0


def test_each_row_method_is_prepared_once_a_process_and_pretrained_once():
    groups, shared = _sweep(rows=4, seeds=5)
    out = _simulate(groups, shared, workers=2)
    assert sorted(out["runs"]) == sorted((k, s) for k, ss in groups.items() for s in ss)
    assert len(out["preparations"]) == len(set(out["preparations"]))  # no (process, group) prepared twice
    assert sorted(out["trainings"]) == sorted({s for s in shared.values() if s})  # each pre-training made once
    # a process waits only while another one makes a pre-training it will load afterwards
    for w, t0, t1, preparing in out["idle"]:
        assert any(other != w and shared[key] is not None for other, key in preparing.items()), (w, t0, t1)
    # the sweep ends within a trial and a pre-training of the least work (every trial and the preparations that
    # cannot be avoided: one pre-training each, the others' 2 s), divided evenly
    work = sum(len(s) for s in groups.values()) * 10.0 + 30.0 * len(out["trainings"]) + 2.0 * len(groups) / 2
    assert out["makespan"] <= work / 2 + 10.0 + 30.0


def test_the_last_rows_seeds_are_shared_between_processes():
    groups = {("row0", "dff"): list(range(8))}  # one group: both processes run it
    out = _simulate(groups, {k: None for k in groups}, workers=2)
    by_worker = {w for w, _ in out["preparations"]}
    assert by_worker == {0, 1} and out["makespan"] <= 4 * 10.0 + 2.0


def test_a_process_waits_for_a_pretraining_in_progress_instead_of_training_it_again():
    groups = {("row0", "naf"): list(range(4))}
    shared = {("row0", "naf"): ("naf", "row0")}
    sched = Scheduler(list(groups), groups, shared)
    assert sched.next_job(0) == (("row0", "naf"), 0)
    assert sched.next_job(1) is None  # process 0 is pre-training: process 1 would train the same again
    sched.prepared(0, ("row0", "naf"), [("row0", "naf")])
    assert sched.next_job(1) == (("row0", "naf"), 1)  # now on disk: process 1 loads it
    with pytest.raises(ValueError, match="already runs"):
        sched.next_job(1)


# -- a sweep in this process, with stand-in trials (fast) ------------------------------------------------


class _FakeRecord:
    def __init__(self, data):
        self.data = data

    def to_dict(self):
        return dict(self.data)


@pytest.fixture
def fake_trials(monkeypatch):
    """``runs.prepare_row`` and ``runs.run_trial`` replaced by stand-ins that count their calls; ``stop_at``
    (call number) raises KeyboardInterrupt there, as a killed run would stop."""
    from naf_bench.eval import runs
    from naf_bench.eval.records import row_config_hash

    state = {"prepared": [], "trials": [], "stop_at": None}

    def prepare(row, method, cfg, device="cpu", log=None):
        state["prepared"].append((row.name, method))
        return type("Ctx", (), {"row": row, "method": method, "cfg": cfg})()

    def trial(ctx, seed, mcap=None):
        state["trials"].append((ctx.row.name, ctx.method, seed))
        if len(state["trials"]) == state["stop_at"]:
            raise KeyboardInterrupt
        outcome = "sim_error" if seed == 1 else "dropped"  # a physics blow-up is an outcome like any other
        return _FakeRecord({"row": ctx.row.name, "method": ctx.method, "seed": seed, "outcome": outcome,
                            "success": False, "config_hash": row_config_hash(ctx.cfg, ctx.row),
                            "timings_s": {"sense": 0.1}, "measures": {}, "reason": "stand-in"})

    monkeypatch.setattr(runs, "prepare_row", prepare)
    monkeypatch.setattr(runs, "run_trial", trial)
    return state


def test_an_interrupted_sweep_resumes_without_losing_or_repeating_a_trial_and_logs_its_wall_time(tmp_path, fake_trials):
    from naf_bench.eval.runs import run_sweep
    from naf_bench.eval.tables import load_sweeps, sweeps_markdown

    cfg = BenchConfig()
    groups = [SweepGroup(ROW, "dff", (0, 1)), SweepGroup(ROW_B, "dff", (0, 1))]
    fake_trials["stop_at"] = 3  # killed during the first trial of the second row
    with pytest.raises(KeyboardInterrupt):
        run_sweep(groups, cfg, tmp_path, sweep_log=tmp_path / "sweeps", **QUIET)
    kept = record_path(tmp_path, ROW.name, "dff", 1)
    assert kept.is_file() and not record_path(tmp_path, ROW_B.name, "dff", 0).is_file()
    stamp = kept.stat().st_mtime_ns
    fake_trials["stop_at"], fake_trials["prepared"], fake_trials["trials"] = None, [], []
    finished = []
    result = run_sweep(groups, cfg, tmp_path, resume=True, sweep_log=tmp_path / "sweeps",
                       group_done=lambda g, recs: finished.append((g.row.name, [r["seed"] for r in recs])), **QUIET)
    assert fake_trials["trials"] == [(ROW_B.name, "dff", 0), (ROW_B.name, "dff", 1)]  # only what was missing
    assert fake_trials["prepared"] == [(ROW_B.name, "dff")]  # a finished group is not prepared again
    assert kept.stat().st_mtime_ns == stamp  # a finished trial's record is not rewritten
    assert finished == [(ROW.name, [0, 1]), (ROW_B.name, [0, 1])]
    assert result.trials_run == 2 and result.trials_reused == 2 and result.processes == 1
    assert [(r["seed"], r["outcome"]) for r in result.records[(ROW_B.name, "dff")]] == [(0, "dropped"), (1, "sim_error")]
    assert json.loads(record_path(tmp_path, ROW_B.name, "dff", 1).read_text())["outcome"] == "sim_error"
    sweeps = load_sweeps(tmp_path)
    assert [(s["status"], s["trials_run"], s["trials_reused"]) for s in sweeps] == [("interrupted", 2, 0), ("complete", 2, 2)]
    assert all(s["wall_s"] > 0 and s["trials_total"] == 4 for s in sweeps)
    assert sweeps[1]["rows"] == [ROW.name, ROW_B.name] and sweeps[1]["methods"] == ["dff"]
    table = sweeps_markdown(sweeps)
    assert "| complete | 2 of 4 | 2 | 2 x 1 | 1 x 1 | cpu |" in table and "| interrupted | 2 of 4 | 0 |" in table
    # nothing run: nothing measured, no new sweep log
    run_sweep(groups, cfg, tmp_path, resume=True, sweep_log=tmp_path / "sweeps", **QUIET)
    assert len(load_sweeps(tmp_path)) == 2


def test_a_sweeps_wall_time_reaches_the_readme_block(tmp_path, fake_trials):
    from naf_bench.eval.readme_blocks import _markdown_table, replace_blocks
    from naf_bench.eval.runs import run_sweep
    from naf_bench.eval.tables import write_tables
    from naf_bench.eval.experiments import load_experiments

    run_sweep([SweepGroup(ROW, "dff", (0,))], BenchConfig(), tmp_path, sweep_log=tmp_path / "sweeps", **QUIET)
    written = write_tables(load_experiments(), tmp_path)
    assert tmp_path / "tables" / "sweeps.md" in written
    log = json.loads(next((tmp_path / "sweeps").glob("sweep_*.json")).read_text())
    readme = "intro\n<!-- sweeps:begin (copy of tables/sweeps.md) -->\nold\n<!-- sweeps:end -->\nrest\n"
    body = _markdown_table((tmp_path / "tables" / "sweeps.md").read_text(), None)
    new = replace_blocks(readme, {"sweeps": body})
    assert "old" not in new and new.startswith("intro\n") and new.endswith("rest\n")
    assert f"| {log['started_utc']} | complete | 1 of 1 |" in new and "| wall | wall / trial |" in new


def test_a_sweep_refuses_a_group_listed_twice(tmp_path):
    from naf_bench.errors import NafBenchError
    from naf_bench.eval.runs import run_sweep

    with pytest.raises(NafBenchError, match="twice: dff on 'test/primitives'"):
        run_sweep([SweepGroup(ROW, "dff", (0,)), SweepGroup(ROW, "dff", (1,))], BenchConfig(), tmp_path, **QUIET)
    assert not (tmp_path / "records").exists()


# -- workers that die, on a stand-in backend (fast) ------------------------------------------------------


class _DyingBackend:
    """Workers in name only (the backend interface of ``runs._drive``): a job's record is made up at once, except
    that the jobs of ``deaths`` ((row, method), seed -> times) lose their worker that many times first."""

    noun = "stand-in worker"

    def __init__(self, deaths):
        self.deaths, self.sent, self.ran, self.workers, self.closed = dict(deaths), {}, [], 0, False
        self.held = {}

    def start(self, n):
        self.workers = n
        return list(range(n))

    def replace(self, worker):
        self.workers += 1
        return self.workers - 1

    def send(self, worker, job):
        self.sent[worker] = job

    def events(self):
        worker = min(self.sent)
        job = self.sent.pop(worker)
        self.ran.append((worker, job.seed))
        if self.deaths.get((job.key, job.seed)):
            self.deaths[(job.key, job.seed)] -= 1
            return [(worker, ("died", "killed on purpose"))]
        out = [] if job.key in self.held.get(worker, ()) else [(worker, ("prepared", job.key, [job.key]))]
        self.held[worker] = [job.key]
        rec = {"row": job.row.name, "method": job.method, "seed": job.seed, "outcome": "dropped", "success": False,
               "timings_s": {}, "measures": {}}
        return out + [(worker, ("done", job.key, job.seed, rec, [job.key]))]

    def close(self):
        self.closed = True


def test_a_dead_workers_trial_runs_again_on_another_worker_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from naf_bench.eval import runs
    from naf_bench.eval.tables import load_sweeps

    backend = _DyingBackend({((ROW.name, "dff"), 1): 1})
    monkeypatch.setattr(runs, "_backend", lambda *a, **k: backend)
    result = runs.run_sweep([SweepGroup(ROW, "dff", (0, 1, 2))], BenchConfig(), tmp_path, workers=2,
                            sweep_log=tmp_path / "sweeps", **QUIET)
    assert [r["seed"] for r in result.records[(ROW.name, "dff")]] == [0, 1, 2] and result.trials_run == 3
    assert all(record_path(tmp_path, ROW.name, "dff", s).is_file() for s in (0, 1, 2))
    [(lost, _)] = [(w, s) for w, s in backend.ran if s == 1][:1]
    again = [w for w, s in backend.ran if s == 1][1:]
    assert again and again[0] != lost  # run again, elsewhere (the dead worker gets nothing more)
    assert lost not in {w for w, _ in backend.ran[backend.ran.index((lost, 1)) + 1:]}
    assert backend.workers == 3 and backend.closed  # replaced, and closed at the end
    assert result.retried == ["the stand-in worker running dff on 'test/primitives' seed 1 died (killed on purpose)"]
    [log] = load_sweeps(tmp_path)
    assert (log["status"], log["retried"], log["failure"], log["executor"]) == ("complete", result.retried, None, "local")


def test_a_trial_lost_twice_stops_the_sweep_naming_it_and_is_not_recorded(tmp_path, monkeypatch):
    from naf_bench.errors import NafBenchError
    from naf_bench.eval import runs
    from naf_bench.eval.tables import load_sweeps

    backend = _DyingBackend({((ROW.name, "dff"), 0): 2})
    monkeypatch.setattr(runs, "_backend", lambda *a, **k: backend)
    with pytest.raises(NafBenchError, match=r"running dff on 'test/primitives' seed 0 died \(killed on purpose\), "
                                            r"the second time it ran that trial: no record written"):
        runs.run_sweep([SweepGroup(ROW, "dff", (0, 1, 2))], BenchConfig(), tmp_path, workers=2,
                       sweep_log=tmp_path / "sweeps", **QUIET)
    assert [s for _, s in backend.ran].count(0) == 2 and backend.closed
    assert not record_path(tmp_path, ROW.name, "dff", 0).is_file()
    [log] = load_sweeps(tmp_path)
    assert log["status"] == "failed" and "seed 0 died" in log["failure"] and len(log["retried"]) == 1


# -- real trials on two processes (slow) -----------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return apply_overrides(BenchConfig(), ["optim.steps=4", "optim.restarts=2", "fields.naf.iterations=3",
                                           f"fields.cache_dir={cache}"])


def _stable(record: dict) -> dict:
    """A stored record without its wall-clock timings and the software versions (a commit landing between the two
    runs of a test changes those, not what a trial computes)."""
    return {k: v for k, v in record.items() if k not in ("timings_s", "versions")}


@pytest.mark.slow
def test_two_processes_give_the_records_of_one_and_resume_a_sweep(tmp_path, tiny_config):
    import torch

    from naf_bench.eval.records import load_records
    from naf_bench.eval.runs import run_sweep

    groups = [SweepGroup(ROW, "dff", (0, 1)), SweepGroup(ROW, "naf", (0, 1))]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as each worker process runs: the record names its thread count
    try:
        serial = run_sweep(groups, tiny_config, tmp_path / "one", **QUIET)
    finally:
        torch.set_num_threads(threads)
    assert serial.trials_run == 4 and sorted(k for _, k in serial.preparations) == sorted(g.key for g in groups)
    # a sweep interrupted after its first trial: that record is kept and not run again
    first = record_path(tmp_path / "one", ROW.name, "dff", 0)
    kept = record_path(tmp_path / "two", ROW.name, "dff", 0)
    kept.parent.mkdir(parents=True)
    shutil.copy2(first, kept)
    stamp = kept.stat().st_mtime_ns
    parallel = run_sweep(groups, tiny_config, tmp_path / "two", resume=True, workers=2, **QUIET)
    assert parallel.trials_run == 3 and parallel.trials_reused == 1 and parallel.processes == 2
    assert kept.stat().st_mtime_ns == stamp
    # each (row, method) prepared at most once a process, never in this one
    assert len(parallel.preparations) == len(set(parallel.preparations)) and {w for w, _ in parallel.preparations} <= {0, 1}
    one, two = ({(r["row"], r["method"], r["seed"]): _stable(r) for r in load_records(tmp_path / d)} for d in ("one", "two"))
    assert set(one) == set(two) == {(ROW.name, m, s) for m in ("dff", "naf") for s in (0, 1)}
    assert one == two  # same seed, same record, whichever process ran it


PLUGIN = "naf_bench_test_broken_method"


@pytest.mark.slow
def _install_plugin(tmp_path, monkeypatch, name: str, source: str) -> None:
    """Write plugin module ``name`` (``source``) where this process and the spawned workers import it from; the
    methods it registers and the module itself are forgotten after the test (monkeypatch undoes both)."""
    import os
    import sys

    from naf_bench.methods import METHODS

    (tmp_path / "plugin").mkdir()
    (tmp_path / "plugin" / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path / "plugin"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path / "plugin"), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setattr(METHODS, "_entries", dict(METHODS._entries))
    sys.modules.pop(name, None)
    # monkeypatch remembers the module as absent, so at teardown it drops the one the test imports
    monkeypatch.setitem(sys.modules, name, None)
    del sys.modules[name]


def test_a_failing_trial_stops_the_sweep_naming_it_and_keeps_the_trials_in_flight(tmp_path, tiny_config, monkeypatch):

    from naf_bench.errors import NafBenchError
    from naf_bench.eval.runs import run_sweep
    from naf_bench.eval.tables import load_sweeps

    _install_plugin(tmp_path, monkeypatch, PLUGIN,
                    "from naf_bench.methods import METHODS, Method\n"
                    "class Broken(Method):\n"
                    "    def transfer(self, *args, **kwargs):\n"
                    "        raise RuntimeError('broken on purpose')\n"
                    "METHODS.register(Broken('broken', 'the DFF field, and a transfer that raises', field='dff'))\n")
    groups = [SweepGroup(ROW, "dff", (0,)), SweepGroup(ROW, "broken", (0, 1))]
    with pytest.raises(NafBenchError, match=r"broken on 'test/primitives' seed 0 failed:(.|\n)*broken on purpose"):
        run_sweep(groups, tiny_config, tmp_path / "out", workers=2, plugins=(PLUGIN,),
                  sweep_log=tmp_path / "out" / "sweeps", **QUIET)
    assert record_path(tmp_path / "out", ROW.name, "dff", 0).is_file()  # in flight beside the failure: recorded
    assert not (tmp_path / "out" / "records" / "test__primitives" / "broken").exists()
    [log] = load_sweeps(tmp_path / "out")
    assert log["status"] == "failed" and log["trials_run"] == 1


@pytest.mark.slow
def test_a_process_killed_during_a_trial_loses_only_that_trial_which_runs_again(tmp_path, tiny_config, monkeypatch):
    import os

    from naf_bench.eval.runs import run_sweep

    plugin, markers = "naf_bench_test_dying_method", tmp_path / "markers"
    markers.mkdir()
    _install_plugin(tmp_path, monkeypatch, plugin,
        "import os, signal\n"
        "from naf_bench.methods import METHODS, Method\n"
        "class DiesOnce(Method):\n"
        "    def transfer(self, *args, **kwargs):\n"
        f"        marker = {str(markers / 'killed')!r}\n"
        "        if not os.path.exists(marker):\n"
        "            open(marker, 'w').write(str(os.getpid()))\n"
        "            os.kill(os.getpid(), signal.SIGKILL)\n"
        "        return super().transfer(*args, **kwargs)\n"
        "METHODS.register(DiesOnce('dies_once', 'the DFF method, its process killed in its first transfer', field='dff'))\n")
    result = run_sweep([SweepGroup(ROW, "dies_once", (0,)), SweepGroup(ROW, "dff", (0,))], tiny_config,
                       tmp_path / "out", workers=2, plugins=(plugin,), **QUIET)
    killed = (markers / "killed").read_text()
    assert killed != str(os.getpid()) and len(result.retried) == 1
    assert result.retried[0].startswith("the process running dies_once on 'test/primitives' seed 0 died (exit code -9)")
    assert record_path(tmp_path / "out", ROW.name, "dies_once", 0).is_file() and result.trials_run == 2


def test_a_worker_fixes_its_software_versions_when_it_starts_so_a_later_commit_is_not_named(monkeypatch):
    import torch

    from naf_bench.eval.records import software_versions
    from naf_bench.eval.runs import setup_worker

    monkeypatch.setattr(torch, "set_num_threads", lambda n: None)  # this process's threads stay as they are
    software_versions.cache_clear()
    assert setup_worker(1, ()) is None
    assert software_versions.cache_info().currsize == 1
