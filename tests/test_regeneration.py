"""The regeneration's wall time per step comes from the records' own timings and the runs' own logs."""

import json

from naf_bench.eval.records import RECORD_VERSION
from naf_bench.eval.regeneration import (
    STEPS,
    regeneration_markdown,
    step_times,
    write_regeneration,
)


def _record(folder, row, method, seed, seconds, **extra):
    path = folder / "records" / row / method / f"seed_{seed:03d}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"record_version": RECORD_VERSION, "row": row, "method": method, "seed": seed,
                                "timings_s": {"optimise": seconds - 1.0, "lift": 1.0}, **extra}))


def _log(folder, name, methods, wall_s, trials_run, processes=2):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps({"methods": methods, "wall_s": wall_s, "trials_run": trials_run,
                                           "processes": processes}))


def _step(name):
    return next(s for s in STEPS if s.name == name)


def test_tables_and_controls_are_told_apart_by_method(tmp_path):
    _record(tmp_path, "scene__a", "naf", 0, 30.0)
    _record(tmp_path, "scene__a", "oracle", 0, 10.0)
    _record(tmp_path, "scene__a", "dff_sharp", 0, 20.0)
    _log(tmp_path / "sweeps", "sweep_1.json", ["oracle", "naf"], 25.0, 2)
    _log(tmp_path / "sweeps", "sweep_2.json", ["dff_sharp"], 21.0, 1, processes=1)
    tables, controls = step_times(tmp_path, _step("tables")), step_times(tmp_path, _step("controls"))
    assert (tables["trials"], tables["trial_s"], tables["wall_s"], tables["logged_trials"]) == (2, 40.0, 25.0, 2)
    assert (controls["trials"], controls["trial_s"], controls["wall_s"], controls["processes"]) == (1, 20.0, 21.0, 1)
    assert step_times(tmp_path, _step("generalisation")) is None


def test_a_lift_cell_of_the_feature_ablation_counts_only_its_lift(tmp_path):
    fa = tmp_path / "feature_ablation"
    _record(fa, "virtual__x", "dff", 0, 50.0, feature_ablation={"lift": False})
    _record(fa, "virtual__x-lift", "dff", 0, 50.0, feature_ablation={"lift": True})
    assert step_times(tmp_path, _step("feature ablation"))["trial_s"] == 51.0


def test_the_table_has_a_line_a_step_with_records_and_the_totals(tmp_path):
    _record(tmp_path, "scene__a", "naf", 0, 3600.0)
    _record(tmp_path / "ablation", "ablation__1", "naf", 0, 1800.0)
    _log(tmp_path / "ablation" / "sweeps", "sweep_1.json", ["naf"], 1800.0, 1)
    text = regeneration_markdown(tmp_path)
    assert "| tables | `naf-bench tables --workers 2` | 1 | 1.00 h | - | 0 | 0 | - | 1.00 h |" in text
    assert "| pre-training ablation | `naf-bench ablate --workers 2` | 1 | 0.50 h | 0.50 h | 1 | 1 | 2 | 0.50 h |" in text
    assert "| all | | 2 | 1.50 h | 0.50 h | 1 | 1 | | 1.50 h |" in text
    assert "generalisation" not in text.split("|---|")[-1]


def test_nothing_is_written_without_records(tmp_path):
    assert write_regeneration(tmp_path) == []
    _record(tmp_path, "scene__a", "naf", 0, 10.0)
    (path,) = write_regeneration(tmp_path)
    assert path == tmp_path / "tables" / "regeneration.md" and "| tables |" in path.read_text()


def _timed_log(folder, name, start, end, **extra):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps({"methods": ["naf"], "started_utc": f"2026-12-24T{start}+00:00",
                                           "finished_utc": f"2026-12-24T{end}+00:00", **extra}))


def test_runs_side_by_side_count_their_wall_time_once(tmp_path):
    fa = tmp_path / "feature_ablation"
    _record(fa, "virtual__x", "naf", 0, 10.0, feature_ablation={"lift": False})
    _timed_log(fa / "sweeps", "run_1.json", "06:00:00", "08:00:00", wall_s=7200.0, status="interrupted",
               trials_planned=100)
    _timed_log(fa / "sweeps", "run_2.json", "06:00:00", "07:00:00", wall_s=3600.0, status="complete",
               trials_planned=30)
    _timed_log(fa / "sweeps", "run_3.json", "09:00:00", "09:30:00", wall_s=1800.0, status="complete",
               trials_planned=12)
    t = step_times(tmp_path, _step("feature ablation"))
    assert t["wall_s"] == 2.5 * 3600 and t["processes"] == 2
    assert (t["logged_trials"], t["logged_unknown"]) == (42, 1)  # the interrupted run's plan is not what it ran
    assert "| 2.50 h | 3 | 42, and 1 run that logged no count | 2 | 2.50 h |" in regeneration_markdown(tmp_path)


def test_wall_at_least_is_the_trials_own_time_over_the_processes_where_the_logs_fall_short(tmp_path):
    for seed in range(4):
        _record(tmp_path, "scene__a", "naf", seed, 3600.0)  # 4 h of trials on 2 processes: at least 2 h
    _log(tmp_path / "sweeps", "sweep_1.json", ["naf"], 1800.0, 1)  # only half an hour of it logged
    t = step_times(tmp_path, _step("tables"))
    assert (t["wall_s"], t["least_wall_s"]) == (1800.0, 7200.0)
