"""How long the whole regeneration of a results folder took, step by step, from what the runs measured themselves.

Two measures, both written by the code as it ran, never by hand:

- *measured wall*: the time during which at least one of the step's runs was running, from the start and end
  times that each sweep or run logged when it ended (``sweeps/``, ``generalisation/sweeps/``, ``ablation/sweeps/``,
  ``feature_ablation/sweeps/``). Runs side by side (the feature ablation's two processes) are counted once, as a
  clock on the wall would. A run stopped without ending (a session killed) logs nothing, so this can fall short;
  *trials in logged runs* says how much of the step it covers, where the logs say (a feature-ablation run logs the
  trials it planned, which it ran only if it ended complete).
- *trials' own time*: the sum over the step's records of each trial's own stage timings (``timings_s``, seconds of
  wall time in the process that ran it), which every record keeps. With P processes side by side the step's wall
  time is about this divided by P. A lift-tested cell of the feature ablation shares its seed's optimisation with
  the lift-free cell, so only its selection and lift are counted.

- *wall, at least*: the larger of the two lower bounds on the step's wall time, the measured wall and the trials'
  own time divided by the most processes the step had going at once (P processes cannot do more than P seconds
  of trial work a second). Where every run logged its times the two agree to within the processes' idle time.

``tables/regeneration.md`` is written by ``naf-bench tables`` (and ``ablate``) and copied into the README between
``regeneration`` markers. Nothing here runs a trial.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from naf_bench.eval.records import load_records

CONTROLS = frozenset({"dff_sharp", "naf_idw_residual"})
"""The control methods (docs/naf.md): their sweep is a step of its own."""


@dataclass(frozen=True)
class Step:
    """One command of the regeneration: where its records and its runs' wall-time logs live."""

    name: str
    command: str
    records: str
    """Folder (under the results folder) whose ``records/`` hold the step's trials."""
    logs: str
    """Folder (under the results folder) of the step's wall-time logs."""
    methods: str = "any"
    """Which records and logs are the step's: "paper" (the methods of the paper's tables and the oracle),
    "controls", or "any"."""


STEPS = (
    Step("tables", "naf-bench tables --workers 2", ".", "sweeps", "paper"),
    Step("controls", "naf-bench tables --workers 2 --method dff_sharp --method naf_idw_residual --no-pictures", ".",
         "sweeps", "controls"),
    Step("generalisation", "naf-bench tables --generalisation --workers 2", "generalisation", "generalisation/sweeps"),
    Step("pre-training ablation", "naf-bench ablate --workers 2", "ablation", "ablation/sweeps"),
    Step("feature ablation", "naf-bench ablate-features (two processes split by --flaw)", "feature_ablation",
         "feature_ablation/sweeps"),
)


def _belongs(step: Step, methods) -> bool:
    methods = set(methods)
    if step.methods == "controls":
        return bool(methods) and methods <= CONTROLS
    if step.methods == "paper":
        return not (methods & CONTROLS)
    return True


def _trial_seconds(record: dict) -> float:
    timings = record.get("timings_s") or {}
    fa = record.get("feature_ablation")
    if fa and fa.get("lift"):  # the optimisation is the lift-free cell's, already counted there
        return float(timings.get("select", 0.0)) + float(timings.get("lift", 0.0))
    return float(sum(float(v) for v in timings.values() if isinstance(v, (int, float))))  # stages, not their details


def _logs(folder: Path) -> list[dict]:
    if not folder.is_dir():
        return []
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h"


def _span(log: dict) -> tuple[float, float] | None:
    """The run's (start, end), POSIX seconds, from its logged UTC times; None where it logged no times."""
    try:
        return (datetime.fromisoformat(log["started_utc"]).timestamp(),
                datetime.fromisoformat(log["finished_utc"]).timestamp())
    except (KeyError, TypeError, ValueError):
        return None


def _wall_seconds(logs: list[dict]) -> float:
    """Seconds during which at least one run was running (overlaps counted once); a log without times adds its
    ``wall_s``."""
    spans = sorted(span for span in map(_span, logs) if span is not None)
    total = sum(float(log.get("wall_s", 0.0)) for log in logs if _span(log) is None)
    end = float("-inf")
    for start, finish in spans:
        if finish > end:
            total += finish - max(start, end)
            end = finish
    return total


def _most_processes(logs: list[dict]) -> int:
    """The most worker processes that the step's runs had going at once (a run with no count is one process; a
    run that logged no times is taken on its own)."""
    events, most = [], 0
    for log in logs:
        n, span = int(log.get("processes", 1)), _span(log)
        if span is None:
            most = max(most, n)
        else:
            events += [(span[0], n), (span[1], -n)]
    running = 0
    for _, change in sorted(events):  # at the same instant an end (negative) sorts before a start
        running += change
        most = max(most, running)
    return most


def _trials_run(log: dict) -> int | None:
    """The trials the run ran, where its log says: ``trials_run``, or the trials it planned if it ended complete."""
    if "trials_run" in log:
        return int(log["trials_run"])
    if log.get("status") == "complete" and "trials_planned" in log:
        return int(log["trials_planned"])
    return None


def step_times(results: Path, step: Step) -> dict | None:
    """The step's records and logs: trials, trials' own seconds, measured wall seconds, the trials the logs say
    they ran (``logged_unknown``: runs whose logs do not say) and the most processes at once; None where the step
    has no records."""
    records = [r for r in load_records(Path(results) / step.records) if _belongs(step, [r.get("method")])]
    if not records:
        return None
    logs = [s for s in _logs(Path(results) / step.logs) if _belongs(step, s.get("methods", []))]
    counts = [_trials_run(s) for s in logs]
    trial_s, wall_s, processes = sum(_trial_seconds(r) for r in records), _wall_seconds(logs), _most_processes(logs)
    return {"trials": len(records), "trial_s": trial_s, "wall_s": wall_s, "runs": len(logs),
            "logged_trials": sum(c for c in counts if c is not None),
            "logged_unknown": sum(c is None for c in counts), "processes": processes,
            "least_wall_s": max(wall_s, trial_s / max(processes, 1))}


def _logged(trials: int, unknown: int) -> str:
    if not unknown:
        return str(trials)
    runs = f"{unknown} run{'s' if unknown > 1 else ''} that logged no count"
    return f"{trials}, and {runs}" if trials else runs


def regeneration_markdown(results: Path) -> str:
    """``tables/regeneration.md``: one line a step that has records, and the totals."""
    lines = ["# The regeneration's wall time, step by step", "",
             "*measured wall*: the time during which at least one of the step's runs was running, from the start and "
             "end times the runs logged when they ended (runs side by side counted once; a run stopped without ending "
             "logs nothing: *trials in logged runs* says how much they cover); *processes*: the most the step had "
             "going at once; *wall, at least*: the larger of the measured wall and the trials' own time over the "
             "processes, both lower bounds on the step's wall time; *trials' own time*: the sum of the "
             "step's trials' stage timings, as each record keeps them (about P times the wall time on P processes). "
             "`naf_bench/eval/regeneration.py` explains them.", "",
             "| step | command | trials recorded | trials' own time | measured wall | runs logged | trials in logged runs "
             "| processes | wall, at least |", "|---|---|---|---|---|---|---|---|---|"]
    total = {"trials": 0, "trial_s": 0.0, "wall_s": 0.0, "logged_trials": 0, "logged_unknown": 0, "runs": 0,
             "least_wall_s": 0.0}
    for step in STEPS:
        t = step_times(results, step)
        if t is None:
            continue
        for k in total:
            total[k] += t[k]
        procs = str(t["processes"]) if t["runs"] else "-"
        lines.append(f"| {step.name} | `{step.command}` | {t['trials']} | {_hours(t['trial_s'])} | "
                     f"{_hours(t['wall_s']) if t['runs'] else '-'} | {t['runs']} | "
                     f"{_logged(t['logged_trials'], t['logged_unknown'])} | {procs} | {_hours(t['least_wall_s'])} |")
    if total["trials"]:
        lines.append(f"| all | | {total['trials']} | {_hours(total['trial_s'])} | "
                     f"{_hours(total['wall_s']) if total['runs'] else '-'} | {total['runs']} | "
                     f"{_logged(total['logged_trials'], total['logged_unknown'])} | | {_hours(total['least_wall_s'])} |")
    else:
        lines += ["", "No records yet."]
    lines += ["", "Produced by `naf-bench tables` from the records and the runs' logs."]
    return "\n".join(lines) + "\n"


def write_regeneration(results: Path) -> list[Path]:
    """Write ``results/tables/regeneration.md`` (:func:`regeneration_markdown`) where any step has records; the
    paths written."""
    from naf_bench.io import atomic_write_bytes

    results = Path(results)
    if not any(step_times(results, step) for step in STEPS):
        return []
    path = results / "tables" / "regeneration.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, regeneration_markdown(results).encode())
    return [path]
