"""The ray executor (``--executor ray``): Ray actors give the records of the local executor and resume like it; an
actor killed during a trial loses only that trial, run again on another actor (a trial lost twice stops the sweep and
has no record); plugins reach the actors; without Ray, or with an unknown executor, the commands exit 2 having written
nothing, and the local executor never imports Ray.

Each Ray test starts a local instance (2 CPUs, loopback only) through the executor itself and checks that it is gone
after: one Ray instance at a time on this machine."""

import importlib.util
import json
import os
import shutil
import sys

import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Row, SceneRef
from naf_bench.eval.records import load_records, record_path
from naf_bench.eval.runs import SweepGroup, run_sweep
from naf_bench.lift.protocol import OUTCOMES

ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})
CHEAP = ["optim.steps=4", "optim.restarts=2", "synthesis.steps=4", "synthesis.restarts=3", "synthesis.oracle_rounds=2",
         "camera.width_px=160", "camera.height_px=144", "lift.approach_time_s=0.5", "lift.lift_time_s=0.5",
         "lift.hold_time_s=0.3"]
"""Small images, few optimisation steps and a short lift: a trial of a few seconds that still lifts."""

needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                               reason='Ray is an optional extra: pip install -e ".[ray]"')


@pytest.fixture(scope="module")
def cheap():
    return apply_overrides(BenchConfig(), CHEAP)


def _stable_json(record: dict) -> str:
    """A record as JSON text without its wall-clock timings and software versions: byte for byte what the trial
    computed (grasp, optimisation, outcome and measures)."""
    return json.dumps({k: v for k, v in record.items() if k not in ("timings_s", "versions")}, sort_keys=True)


def _ray_is_down() -> bool:
    import ray

    return not ray.is_initialized()


PLUGIN = "naf_bench_test_ray_plugin"
PLUGIN_SOURCE = '''"""Test methods whose transfer kills its own process: dies_once the first time only, dies_always every time."""
import os
import signal
from pathlib import Path

from naf_bench.methods import METHODS, Method

MARKERS = Path({markers!r})


class Dying(Method):
    def transfer(self, *args, **kwargs):
        marker = MARKERS / self.name
        if self.name == "dies_always" or not marker.exists():
            with open(marker, "a") as f:
                f.write(f"{{os.getpid()}}\\n")
            os.kill(os.getpid(), signal.SIGKILL)
        return super().transfer(*args, **kwargs)


for name in ("dies_once", "dies_always"):
    METHODS.register(Dying(name, "the DFF method, its process killed in transfer", field="dff"))
'''


@pytest.fixture
def dying_plugin(tmp_path, monkeypatch):
    """The plugin module, importable here only (on sys.path, not on PYTHONPATH): an actor has it only if it was
    shipped. The markers folder: one file per method, a line per process it killed."""
    from naf_bench.methods import METHODS

    markers = tmp_path / "markers"
    markers.mkdir()
    (tmp_path / "plugin").mkdir()
    (tmp_path / "plugin" / f"{PLUGIN}.py").write_text(PLUGIN_SOURCE.format(markers=str(markers)))
    monkeypatch.syspath_prepend(str(tmp_path / "plugin"))
    monkeypatch.setattr(METHODS, "_entries", dict(METHODS._entries))  # forget its methods after the test
    monkeypatch.delitem(sys.modules, PLUGIN, raising=False)
    yield markers
    sys.modules.pop(PLUGIN, None)


@needs_ray
def test_ray_actors_give_the_local_records_resume_and_run_a_killed_actors_trial_again_with_the_plugins(
        tmp_path, cheap, dying_plugin):
    """One sweep (one Ray start) for the three: records, resume, a killed actor."""
    import torch

    from naf_bench.eval.tables import load_sweeps

    groups = [SweepGroup(ROW, "oracle", (0, 1)), SweepGroup(ROW, "dff", (0,))]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as each actor runs: the record names its thread count
    try:
        local = run_sweep(groups, cheap, tmp_path / "local", progress=False, log=lambda s: None)
    finally:
        torch.set_num_threads(threads)
    assert local.trials_run == 3
    # the Ray sweep resumes one that was interrupted after its first trial: that record is kept, not run again
    kept = record_path(tmp_path / "ray", ROW.name, "oracle", 0)
    kept.parent.mkdir(parents=True)
    shutil.copy2(record_path(tmp_path / "local", ROW.name, "oracle", 0), kept)
    stamp = kept.stat().st_mtime_ns
    lines = []
    result = run_sweep(groups + [SweepGroup(ROW, "dies_once", (0,))], cheap, tmp_path / "ray", resume=True,
                       workers=2, executor="ray", plugins=(PLUGIN,), progress=False, log=lines.append,
                       sweep_log=tmp_path / "ray" / "sweeps")
    assert _ray_is_down()  # the instance it started is stopped
    assert any(line.startswith("ray: local instance at 127.0.0.1:") for line in lines), lines  # loopback only
    assert result.trials_run == 3 and result.trials_reused == 1 and result.processes == 2
    assert kept.stat().st_mtime_ns == stamp
    # each (row, method) prepared at most once an actor, by the actors (the driver prepares nothing)
    assert len(result.preparations) == len(set(result.preparations))
    assert {k for _, k in result.preparations} == {(ROW.name, m) for m in ("oracle", "dff", "dies_once")}
    one, two = ({(r["method"], r["seed"]): _stable_json(r) for r in load_records(tmp_path / d)} for d in ("local", "ray"))
    assert set(two) == set(one) | {("dies_once", 0)} and set(one) == {("oracle", 0), ("oracle", 1), ("dff", 0)}
    assert {k: two[k] for k in one} == one  # same seed, same record, whichever executor ran it
    assert json.loads(one[("oracle", 1)])["outcome"] in OUTCOMES
    # the plugin was shipped and reached an actor: its method ran there and killed that actor's process (not this
    # one); the trial it lost ran again on another actor and is recorded, whole
    assert any("shipping plugins" in line and PLUGIN in line for line in lines), lines
    [killed] = (dying_plugin / "dies_once").read_text().split()
    assert int(killed) != os.getpid()
    assert len(result.retried) == 1 and "running dies_once on 'test/primitives' seed 0 died (pid " + killed in result.retried[0]
    rec = json.loads(two[("dies_once", 0)])
    assert rec["method"] == "dies_once" and rec["outcome"] in OUTCOMES and rec["grasp"]["joints"]
    [log] = load_sweeps(tmp_path / "ray")
    assert (log["executor"], log["status"], log["processes"], log["trials_run"]) == ("ray", "complete", 2, 3)
    assert log["retried"] == result.retried and log["failure"] is None


@needs_ray
@pytest.mark.slow
def test_a_trial_that_kills_its_actor_twice_stops_the_sweep_with_the_reason_and_no_record(tmp_path, cheap,
                                                                                         dying_plugin):
    from naf_bench.eval.tables import load_sweeps

    out = tmp_path / "out"
    with pytest.raises(NafBenchError, match=r"dies_always on 'test/primitives' seed 0 died \(pid \d+.*\), the second time"):
        run_sweep([SweepGroup(ROW, "dies_always", (0,)), SweepGroup(ROW, "dff", (0,))], cheap, out, workers=2,
                  executor="ray", plugins=(PLUGIN,), progress=False, log=lambda s: None, sweep_log=out / "sweeps")
    assert _ray_is_down()
    assert len(set((dying_plugin / "dies_always").read_text().split())) == 2  # two actors' processes
    assert not (out / "records" / "test__primitives" / "dies_always").exists()
    assert record_path(out, ROW.name, "dff", 0).is_file()  # in flight beside the failure: recorded
    [log] = load_sweeps(out)
    assert (log["status"], log["trials_run"], len(log["retried"])) == ("failed", 1, 1)
    assert "dies_always" in log["failure"] and "second time" in log["failure"]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    import socket

    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@needs_ray
@pytest.mark.slow
def test_a_sweep_connects_to_an_existing_cluster_and_leaves_it_running(tmp_path, cheap, monkeypatch):
    import signal
    import subprocess
    import time

    # `ray start` turns Ray's token authentication on (writing ~/.ray/auth_token where none is); a driver that
    # joins sends the token only with RAY_AUTH_MODE=token, as the README tells users
    head_env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_MODE"}
    monkeypatch.setenv("RAY_AUTH_MODE", "token")

    port = _free_port()
    # a head node as `ray start --head` makes one, on loopback only and without the Ray Client server (that needs
    # ray[client]); --block: it stops its processes when it ends
    head = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), "ray"), "start", "--head", "--block",
                             f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
                             "--node-ip-address=127.0.0.1"],
                            env={**head_env, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not _listening(port):
            assert head.poll() is None and time.monotonic() < deadline, "the Ray head did not start"
            time.sleep(0.5)
        lines = []
        result = run_sweep([SweepGroup(ROW, "dff", (0, 1))], cheap, tmp_path / "out", workers=2, executor="ray",
                           ray_address=f"127.0.0.1:{port}", progress=False, log=lines.append)
        assert result.trials_run == 2 and result.processes == 2
        assert all(record_path(tmp_path / "out", ROW.name, "dff", s).is_file() for s in (0, 1))
        assert any(line.startswith(f"ray: cluster at 127.0.0.1:{port}, 2 CPUs") for line in lines), lines
        assert _ray_is_down()  # disconnected ...
        assert head.poll() is None  # ... and the cluster still runs
    finally:
        head.send_signal(signal.SIGTERM)
        head.wait(timeout=60)


@pytest.mark.parametrize("argv, env, message", [
    (["--executor", "ray"], "no ray", 'pip install -e ".[ray]"'),
    (["--executor", "dask"], "", "unknown executor 'dask'; allowed: local, ray"),
    (["--ray-address", "auto"], "", "--ray-address applies to --executor ray only"),
], ids=["ray-missing", "unknown-executor", "address-without-ray"])
def test_a_bad_executor_exits_2_naming_what_is_allowed_and_writes_nothing(tmp_path, monkeypatch, capsys, argv, env,
                                                                          message):
    from naf_bench.cli import main

    if env == "no ray":
        monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as where it is not installed
    for command in (["run", "--method", "oracle", "--trials", "1"], ["tables", "--row", ROW.name], ["ablate"]):
        out = tmp_path / command[0]
        assert main(command + argv + ["--out", str(out)]) == 2
        assert message in capsys.readouterr().err
        assert not out.exists()


def test_the_local_executor_never_imports_ray(tmp_path, monkeypatch):
    from naf_bench.eval import runs
    from naf_bench.eval.options import RunOptions
    from naf_bench.eval.records import row_config_hash

    monkeypatch.setitem(sys.modules, "ray", None)  # any `import ray` now fails
    monkeypatch.setattr(runs, "prepare_row", lambda row, method, cfg, device="cpu", log=None: (row, cfg))

    class Record:
        def __init__(self, seed, ctx):
            self.seed, self.ctx = seed, ctx

        def to_dict(self):
            row, cfg = self.ctx
            return {"row": row.name, "method": "dff", "seed": self.seed, "outcome": "dropped", "success": False,
                    "config_hash": row_config_hash(cfg, row), "timings_s": {}, "measures": {}}

    monkeypatch.setattr(runs, "run_trial", lambda ctx, seed, mcap=None: Record(seed, ctx))
    RunOptions().check()
    result = run_sweep([SweepGroup(ROW, "dff", (0, 1))], BenchConfig(), tmp_path, progress=False, log=lambda s: None)
    assert result.trials_run == 2 and result.executor == "local"
    assert record_path(tmp_path, ROW.name, "dff", 1).is_file()


@pytest.mark.parametrize("address, loopback", [
    ("127.0.0.1:6379", True), ("localhost:6379", True), ("ray://127.0.0.1:10001", True), ("[::1]:6379", True),
    ("10.0.0.5:6379", False), ("ray://head.example:10001", False), ("auto", False),
], ids=lambda v: str(v))
def test_a_loopback_cluster_address_is_recognised_so_ray_does_not_swap_it_for_the_routable_one(address, loopback):
    from naf_bench.eval.ray_executor import _is_loopback

    assert _is_loopback(address) is loopback
