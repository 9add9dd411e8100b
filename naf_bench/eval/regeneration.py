"""How long the whole regeneration of a results folder took, step by step, from what the runs measured themselves.

Two measures, both written by the code as it ran, never by hand:

- *measured wall*: the sum of the wall times that each sweep or run logged when it ended
  (``sweeps/``, ``generalisation/sweeps/``, ``ablation/sweeps/``, ``feature_ablation/sweeps/``). A run stopped
  without ending (a session killed) logs nothing, so this can fall short; *trials in logged runs* says how much of
  the step it covers.
- *trials' own time*: the sum over the step's records of each trial's own stage timings (``timings_s``, seconds of
  wall time in the process that ran it), which every record keeps. With P processes side by side the step's wall
  time is about this divided by P. A lift-tested cell of the feature ablation shares its seed's optimisation with
  the lift-free cell, so only its selection and lift are counted.

``tables/regeneration.md`` is written by ``naf-bench tables`` (and ``ablate``) and copied into the README between
``regeneration`` markers. Nothing here runs a trial.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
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


def step_times(results: Path, step: Step) -> dict | None:
    """The step's records and logs: trials, trials' own seconds, logged wall seconds and the trials those logs ran;
    None where the step has no records."""
    records = [r for r in load_records(Path(results) / step.records) if _belongs(step, [r.get("method")])]
    if not records:
        return None
    logs = [s for s in _logs(Path(results) / step.logs) if _belongs(step, s.get("methods", []))]
    logged_trials = sum(int(s.get("trials_run", s.get("trials_planned", 0))) for s in logs)
    processes = sorted({int(s.get("processes", 1)) for s in logs})
    return {"trials": len(records), "trial_s": sum(_trial_seconds(r) for r in records),
            "wall_s": sum(float(s.get("wall_s", 0.0)) for s in logs), "runs": len(logs),
            "logged_trials": logged_trials, "processes": processes}


def regeneration_markdown(results: Path) -> str:
    """``tables/regeneration.md``: one line a step that has records, and the totals."""
    lines = ["# The regeneration's wall time, step by step", "",
             "*measured wall*: the sum of the wall times the step's runs logged when they ended (a run stopped without "
             "ending logs nothing: *trials in logged runs* says how much they cover); *trials' own time*: the sum of the "
             "step's trials' stage timings, as each record keeps them (about P times the wall time on P processes). "
             "`naf_bench/eval/regeneration.py` explains both.", "",
             "| step | command | trials recorded | trials' own time | measured wall | runs logged | trials in logged runs "
             "| processes |", "|---|---|---|---|---|---|---|---|"]
    total = {"trials": 0, "trial_s": 0.0, "wall_s": 0.0, "logged_trials": 0, "runs": 0}
    for step in STEPS:
        t = step_times(results, step)
        if t is None:
            continue
        for k in total:
            total[k] += t[k]
        procs = ", ".join(str(p) for p in t["processes"]) or "-"
        lines.append(f"| {step.name} | `{step.command}` | {t['trials']} | {_hours(t['trial_s'])} | "
                     f"{_hours(t['wall_s']) if t['runs'] else '-'} | {t['runs']} | {t['logged_trials']} | {procs} |")
    if total["trials"]:
        lines.append(f"| all | | {total['trials']} | {_hours(total['trial_s'])} | "
                     f"{_hours(total['wall_s']) if total['runs'] else '-'} | {total['runs']} | {total['logged_trials']} | |")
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
