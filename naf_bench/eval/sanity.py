"""The sanity experiment: perfect features and the target alone, where every method should transfer.

Every flaw of the ``synthetic`` backbone and all its noise are turned off
(:meth:`naf_bench.features.config.SyntheticBackboneConfig.flawless`: per-pixel codes that do not depend on the view)
and the demo's object stands alone on the table (``[sanity]`` of ``experiments/paper.toml``: the monkey task, the
monkey_back and monkey_right_arm demos). The demo part's features are then the same in the demo and the test scene up
to the clouds' sampling, so a method that fails here fails in its field or in its search, not in its features: a
check of the pipeline, not a comparison of methods.

Records (:mod:`naf_bench.eval.records`) go to ``OUT/sanity/records/<row>/<method>/``, written and resumed by the
tables' runner (:func:`naf_bench.eval.runs.run_sweep`); ``OUT/sanity/README.md`` (:func:`write_sanity`) is rebuilt
from the records alone.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Callable

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Experiments, Sanity

FOLDER = "sanity"
"""Subfolder of the results folder holding the sanity experiment's records and table."""


def sanity_config(cfg: BenchConfig) -> BenchConfig:
    """``cfg`` with every flaw and all noise of the synthetic backbone off, and the field-minimum diagnostic on (a
    failure here must say whether the field or the search failed)."""
    if cfg.features.backbone != "synthetic":
        raise NafBenchError(f"the sanity experiment turns off the synthetic backbone's flaws; backbone "
                            f"{cfg.features.backbone!r} has none to turn off (allowed: synthetic)")
    features = dataclasses.replace(cfg.features, synthetic=cfg.features.synthetic.flawless())
    return dataclasses.replace(cfg, features=features, optim=dataclasses.replace(cfg.optim, field_minimum=True))


def sanity_spec(experiments: Experiments) -> Sanity:
    """The experiments file's ``[sanity]`` section; an error naming the file's sections when it has none."""
    if experiments.sanity is None:
        raise NafBenchError("the experiments file has no [sanity] section (demos, test, pretrain, seeds, methods)")
    return experiments.sanity


def run_sanity(experiments: Experiments, cfg: BenchConfig, out: Path, options, methods: list[str] | None = None,
               trials: int | None = None, log: Callable[[str], None] = print) -> list[Path]:
    """Run (or finish) every demo x method of the sanity experiment into ``out/sanity/`` and write its table; the
    paths written. ``options``: a :class:`naf_bench.eval.options.RunOptions` (workers, threads, device, executor)."""
    from naf_bench.eval.runs import SweepGroup, run_sweep, summarise

    spec = sanity_spec(experiments)
    if trials is not None and trials < 1:
        raise NafBenchError(f"--trials must be at least 1, got {trials}")
    folder = Path(out) / FOLDER
    seeds = tuple(spec.seeds[:trials] if trials else spec.seeds)
    groups = [SweepGroup(row, method, seeds) for row in spec.rows() for method in (methods or spec.methods)]
    result = run_sweep(groups, sanity_config(cfg), folder, resume=True, workers=options.workers, threads=options.threads,
                       device=options.device, plugins=options.plugins, log=log, sweep_log=folder / "sweeps",
                       executor=options.executor, ray_address=options.ray_address,
                       group_done=lambda g, records: log(f"{g.method:>9} | {g.row.name}: {summarise(records)}"))
    return write_sanity(folder, [r for records in result.records.values() for r in records], spec)


def sanity_markdown(records: list[dict], spec: Sanity) -> str:
    """The sanity table: successes of each method on each demo, the outcomes of the failures and how often the
    field's own minimum lifted (:mod:`naf_bench.eval.field_minimum`; a column only when the records carry it)."""
    from naf_bench.eval.tables import provenance

    rows = spec.rows()
    methods = list(dict.fromkeys([*spec.methods, *(r["method"] for r in records)]))
    with_minimum = any(r.get("field_minimum") for r in records)
    lines = ["# Sanity experiment: perfect features, the target alone", "",
             "Every flaw and all noise of the synthetic backbone off, the demo's object alone on the table "
             f"(task `{spec.test}`): the features are as good as features get, so every method should transfer "
             "every demo. A failure here is the field's or the search's, not the features'.", "",
             "| demo | method | success | failures by outcome |" + (" field minimum lifts |" if with_minimum else ""),
             "|---|---|---|---|" + ("---|" if with_minimum else "")]
    for row in rows:
        for m in methods:
            recs = [r for r in records if r.get("row") == row.name and r.get("method") == m]
            if not recs:
                continue
            wins = sum(bool(r.get("success")) for r in recs)
            failed = Counter(r["outcome"] for r in recs if not r.get("success"))
            cell = ", ".join(f"{o} {n}" for o, n in sorted(failed.items(), key=lambda kv: (-kv[1], kv[0]))) or "-"
            line = f"| {row.demo} | {m} | {wins}/{len(recs)} | {cell} |"
            if with_minimum:
                fm = [r["field_minimum"] for r in recs if r.get("field_minimum")]
                line += f" {sum(bool(f.get('success')) for f in fm)}/{len(fm)} |" if fm else " - |"
            lines.append(line)
    lines += ["", "Produced by `naf-bench sanity` from `sanity/records/`:", ""]
    lines += [f"- {p}" for p in provenance(records)] if records else ["- no records yet"]
    return "\n".join(lines) + "\n"


def write_sanity(folder: Path, records: list[dict], spec: Sanity) -> list[Path]:
    """``folder/README.md`` from ``records``; the paths written."""
    from naf_bench.io import ensure_writable_dir

    path = ensure_writable_dir(Path(folder)) / "README.md"
    path.write_text(sanity_markdown(records, spec))
    return [path]
