"""A static HTML report of per-trial records: ``naf-bench report --records DIR --out report/``.

The output folder is a self-contained site (relative links only, no server, no script library)::

    index.html        the paper's tables with the paper and the oracle beside each method, Wilson 95% intervals
                      drawn as bars, the summary, the outcome chart and every trial, filterable by row, method
                      and outcome (a small inline script; ``index.html#row=..&method=..&outcome=..`` presets it)
    style.css
    outcomes.png      the outcome chart (:func:`naf_bench.eval.tables.outcomes_figure`)
    trials/<name>.html, trials/<name>.json
                      a page per trial (demo, executed grasp and palm path, outcome and measures, optimisation,
                      provenance) and a copy of its record
    assets/           thumbnails of the demo pictures and the rows' pictures; mcap/ the recordings found

The tables, intervals and paper numbers come from :mod:`naf_bench.eval.tables`, :mod:`naf_bench.eval.comparison`
and :mod:`naf_bench.eval.metrics`; nothing here runs physics or sensing. Pictures are those already on disk (the
demo's own picture, ``figures/rows/`` and ``figures/scenes/`` beside the records folder) shrunk to thumbnails;
the executed grasp is drawn from the record alone (the hand model's query points at the recorded pose).
"""

from __future__ import annotations

import os
import shutil
import time
from collections import Counter
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import Callable
from urllib.parse import quote

import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.eval import report_html as H
from naf_bench.eval.comparison import PAPER_ORDER, gap_to_ceiling, order_verdict, scenes_text
from naf_bench.eval.experiments import TABLES, Experiments
from naf_bench.eval.records import read_record, slug
from naf_bench.eval.tables import (METHOD_LABEL, METHOD_ORDER, OUTCOME_COLOURS, group_records, outcomes_figure,
                                   paper_cell, provenance, summary_markdown, table_rows)

MARKER = ".naf-bench-report"
"""File that marks a folder as a report, so a later ``naf-bench report`` may replace it (and nothing else)."""
NOT_LIFTED = "not lift-tested"
"""The outcome shown for a record without a lift test (the pre-training ablation's)."""
THUMB_WIDTH_PX = 900
"""Widest thumbnail of a picture copied into the report (px); larger pictures are shrunk."""
HAND_POINTS_DRAWN = 180
"""Query points drawn of the hand (a subset keeps each trial page small)."""


@dataclass(frozen=True)
class ReportSummary:
    """What :func:`write_report` wrote."""

    out: Path
    trials: int
    """Trial pages written."""
    files: int
    bytes: int
    """Total size of the report (bytes)."""
    mcaps: int
    """MCAP recordings found and copied."""
    seconds: float
    """Wall time of the whole build (s)."""


@dataclass(frozen=True)
class Trial:
    """One record and where its page goes."""

    name: str
    """Page name: the record's path under the records folder, ``/`` as ``__``, without ``.json``."""
    source: Path
    record: dict

    @property
    def outcome(self) -> str:
        return self.record.get("outcome", NOT_LIFTED)


def load_trials(records_dir: Path) -> list[Trial]:
    """Every ``seed_*.json`` record under ``records_dir`` (any depth); an error if the folder is missing or holds none."""
    folder = Path(records_dir)
    if not folder.is_dir():
        raise NafBenchError(f"--records {str(folder)!r}: no such folder (expected <row>/<method>/seed_NNN.json records)")
    paths = sorted(folder.rglob("seed_*.json"))
    if not paths:
        raise NafBenchError(f"--records {str(folder)!r} holds no trial records (seed_*.json)")
    trials = []
    for p in paths:
        name = "__".join(p.relative_to(folder).with_suffix("").parts)
        trials.append(Trial(name=name, source=p, record=read_record(p)))
    return trials


def check_out(out: Path, records_dir: Path) -> None:
    """Refuse an ``out`` that is or holds the records, lies inside them, is a file, or is a non-empty folder that is
    not an earlier report (no :data:`MARKER`)."""
    out, records_dir = Path(out), Path(records_dir)
    res, rec = out.resolve(), records_dir.resolve()
    if res == rec or res in rec.parents:
        raise NafBenchError(f"--out {str(out)!r} would hold the records folder {str(records_dir)!r}: choose another folder")
    if rec in res.parents:
        raise NafBenchError(f"--out {str(out)!r} lies inside the records folder {str(records_dir)!r}: choose a folder outside it")
    if out.exists() and not out.is_dir():
        raise NafBenchError(f"--out {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise NafBenchError(f"--out {str(out)!r} is a folder that is not an earlier report (no {MARKER}): "
                            "refusing to overwrite it; choose an empty or new folder")


def write_report(records_dir: Path, out: Path, experiments: Experiments, mcap_dir: Path | None = None,
                 log: Callable[[str], None] = lambda _: None) -> ReportSummary:
    """Build the report of the records under ``records_dir`` into ``out`` (built in a temporary sibling folder,
    then swapped in, so an interrupted build leaves the earlier report whole). ``mcap_dir``: a folder of
    recordings (``naf-bench run --record``) to link, besides any ``seed_NNN.mcap`` beside a record."""
    start = time.perf_counter()
    records_dir, out = Path(records_dir), Path(out)
    if mcap_dir is not None and not Path(mcap_dir).is_dir():
        raise NafBenchError(f"--mcap {str(mcap_dir)!r}: no such folder")
    trials = load_trials(records_dir)
    check_out(out, records_dir)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NafBenchError(f"cannot create {str(out.parent)!r}: {exc.strerror}") from None
    tmp = out.parent / f".{out.name}.building-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        mcaps = _build(trials, records_dir, tmp, experiments, mcap_dir, log)
        _swap_in(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    files = [p for p in out.rglob("*") if p.is_file()]
    return ReportSummary(out=out, trials=len(trials), files=len(files), bytes=sum(p.stat().st_size for p in files),
                         mcaps=mcaps, seconds=time.perf_counter() - start)


def _swap_in(tmp: Path, out: Path) -> None:
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)


# -- building ---------------------------------------------------------------------------------------------


def _order_key(experiments: Experiments):
    index = {row.name: i for i, row in enumerate(experiments.rows)}
    methods = {m: i for i, m in enumerate(METHOD_ORDER)}

    def key(t: Trial):
        r = t.record
        return (index.get(r.get("row"), len(index)), r.get("row", ""), methods.get(r.get("method"), len(methods)),
                r.get("method", ""), r.get("seed", 0), t.name)
    return key


def _build(trials: list[Trial], records_dir: Path, folder: Path, experiments: Experiments, mcap_dir, log) -> int:
    (folder / "trials").mkdir(parents=True)
    (folder / "assets").mkdir()
    (folder / MARKER).write_text("naf-bench report: `naf-bench report` may replace this folder\n", encoding="utf-8")
    (folder / "style.css").write_text(H.STYLE.lstrip(), encoding="utf-8")
    trials = sorted(trials, key=_order_key(experiments))
    records = [t.record for t in trials]
    (folder / "outcomes.png").write_bytes(outcomes_figure(experiments, records))
    pictures = _Pictures(records_dir.parent, folder / "assets", experiments)
    mcaps = _find_mcaps(trials, mcap_dir)
    hand = _HandDrawer()
    log(f"report: {len(trials)} records from {records_dir}")
    neighbours = _neighbours(trials)
    for t in trials:
        rel_mcap = None
        if t.name in mcaps:
            (folder / "mcap").mkdir(exist_ok=True)
            rel_mcap = f"mcap/{t.name}.mcap"
            _copy(mcaps[t.name], folder / rel_mcap)
        shutil.copyfile(t.source, folder / "trials" / f"{t.name}.json")
        html = _trial_page(t, experiments, pictures, hand, rel_mcap, neighbours[t.name])
        (folder / "trials" / f"{t.name}.html").write_text(html, encoding="utf-8")
    (folder / "index.html").write_text(_index_page(trials, records_dir, experiments), encoding="utf-8")
    return len(mcaps)


def _copy(src: Path, dst: Path) -> None:
    try:  # a recording can be large: a hard link where the file system allows
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def _find_mcaps(trials: list[Trial], mcap_dir: Path | None) -> dict[str, Path]:
    """Recordings by page name: ``seed_NNN.mcap`` beside the record, or in ``mcap_dir`` under the same
    ``<row>/<method>/`` path, or directly in ``mcap_dir`` when all records are of one row and method
    (``naf-bench run --record DIR`` writes them flat)."""
    one_group = len({(t.record.get("row"), t.record.get("method")) for t in trials}) == 1
    found = {}
    for t in trials:
        r = t.record
        stem = f"seed_{int(r.get('seed', 0)):03d}.mcap"
        candidates = [t.source.with_suffix(".mcap")]
        if mcap_dir is not None:
            candidates.append(Path(mcap_dir) / slug(str(r.get("row", ""))) / str(r.get("method", "")) / stem)
            if one_group:
                candidates.append(Path(mcap_dir) / stem)
        for c in candidates:
            if c.is_file():
                found[t.name] = c
                break
    return found


def _neighbours(trials: list[Trial]) -> dict[str, tuple[str | None, str | None]]:
    """Previous and next page of the same row and method (in seed order)."""
    groups: dict[tuple, list[str]] = {}
    for t in trials:
        groups.setdefault((t.record.get("row"), t.record.get("method")), []).append(t.name)
    out = {}
    for names in groups.values():
        for i, n in enumerate(names):
            out[n] = (names[i - 1] if i else None, names[i + 1] if i + 1 < len(names) else None)
    return out


class _Pictures:
    """Thumbnails of the pictures already on disk, each made once: a demo's picture (beside its JSON), a row's
    transfer picture (``figures/rows/<row>__<method>.png``, its first seed) and its scenes
    (``figures/scenes/rowNN_<table>_*.png``), looked for in the results folder above the records."""

    def __init__(self, results: Path, assets: Path, experiments: Experiments):
        self.results, self.assets = results, assets
        self.index = {row.name: i for i, row in enumerate(experiments.rows)}
        self.rows = {row.name: row for row in experiments.rows}
        self.made: dict[Path, str | None] = {}

    def _thumb(self, src: Path, name: str) -> str | None:
        """The thumbnail's path relative to the report folder (None if ``src`` is not a readable picture)."""
        if src in self.made:
            return self.made[src]
        from PIL import Image

        rel = None
        try:
            with Image.open(src) as im:
                im = im.convert("RGB")
                if im.width > THUMB_WIDTH_PX:
                    im = im.resize((THUMB_WIDTH_PX, round(im.height * THUMB_WIDTH_PX / im.width)), Image.LANCZOS)
                rel = f"assets/{name}.jpg"
                im.save(self.assets.parent / rel, "JPEG", quality=85, optimize=True)
        except OSError:
            rel = None
        self.made[src] = rel
        return rel

    def demo(self, name: str) -> str | None:
        from naf_bench.eval.demos import demo_path

        try:
            src = demo_path(name).with_suffix(".png")
        except NafBenchError:
            return None
        return self._thumb(src, f"demo_{slug(name)}") if src.is_file() else None

    def transfer(self, record: dict) -> str | None:
        row = self.rows.get(record.get("row"))
        if row is None or not row.seeds or record.get("seed") != row.seeds[0]:
            return None  # the tables draw each row's first seed only
        src = self.results / "figures" / "rows" / f"{slug(row.name)}__{record.get('method')}.png"
        return self._thumb(src, f"transfer_{slug(row.name)}__{record.get('method')}") if src.is_file() else None

    def scenes(self, record: dict) -> str | None:
        row = self.rows.get(record.get("row"))
        if row is None:
            return None
        folder = self.results / "figures" / "scenes"
        found = sorted(folder.glob(f"row{self.index[row.name] + 1:02d}_{row.table}_*.png")) if folder.is_dir() else []
        return self._thumb(found[0], f"scenes_{slug(row.name)}") if found else None


class _HandDrawer:
    """The hand model's query points at a recorded pose (world frame, m), the model built on first use."""

    def __init__(self):
        self.hand = None

    def points(self, grasp: dict) -> np.ndarray | None:
        try:
            position, rotation, joints = (np.asarray(grasp[k], dtype=float) for k in ("position", "rotation", "joints"))
        except (KeyError, TypeError, ValueError):
            return None
        if self.hand is None:
            from naf_bench.config import BenchConfig
            from naf_bench.hand.model import hand_model_for

            self.hand = hand_model_for(BenchConfig())
        from naf_bench.eval.pictures import hand_points

        pts = hand_points(self.hand, position, rotation, joints)
        step = max(1, int(np.ceil(len(pts) / HAND_POINTS_DRAWN)))
        return pts[::step]


# -- pages ------------------------------------------------------------------------------------------------


def _label(method: str) -> str:
    return METHOD_LABEL.get(method, method).split(" (")[0]


def _short_row(row_name: str) -> str:
    return row_name.split("/", 1)[-1].replace("->", " → ")


def _trials_href(row: str | None = None, method: str | None = None, outcome: str | None = None) -> str:
    parts = [f"{k}={quote(v, safe='')}" for k, v in (("row", row), ("method", method), ("outcome", outcome)) if v]
    return "#" + "&".join(parts)


def _rate_cell(row_name: str, method: str, cell, paper: int | None, paper_text: str | None, gap: str | None) -> str:
    """A method's cell: Wilson bar and count (linked to its trials), and below, the paper's count and the gap to the ceiling."""
    k, n, text = cell
    if n == 0:
        return '<td class="rate note">not run</td>'
    bar = H.wilson_bar(k, n, H.METHOD_COLOURS.get(method, "#888888"), paper=paper)
    sub = " · ".join(x for x in (f"paper {paper_text}" if paper is not None else "", gap or "") if x)
    return (f'<td class="rate" title="{escape(text)}"><a href="{_trials_href(row_name, method)}">{bar} '
            f'<span class="txt">{k}/{n}</span></a>' + (f'<span class="sub">{escape(sub)}</span>' if sub else "") + "</td>")


def _paper_table(experiments: Experiments, table: str, groups) -> str:
    """One of the paper's tables: per row, each method's bar and count with the paper's count and the gap to the
    oracle, the oracle, and whether the counts show the paper's order."""
    entries = table_rows(experiments, table, groups)
    if not any(n for e in entries for _, n, _ in e["cells"].values()):
        return ""
    head = ["row: demo → test", *(f"{_label(m)}" for m in PAPER_ORDER), "Oracle (ceiling)", "paper's order"]
    cols = '<colgroup><col style="width:23%">' + '<col style="width:15%">' * 3 + '<col style="width:15%"><col></colgroup>'
    lines = ['<div class="scroll"><table class="paper">', cols, "<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"]
    for e in entries:
        row, cells = e["row"], e["cells"]
        tds = [f'<td class="nowrap">{escape(row.demo)} → {escape(row.test)}'
               f'<span class="pre">pre-training {escape(scenes_text(row))}</span></td>']
        for m in PAPER_ORDER:
            tds.append(_rate_cell(row.name, m, cells[m], row.paper.get(m), paper_cell(row, m),
                                  gap_to_ceiling(cells[m][:2], cells["oracle"][:2])))
        tds.append(_rate_cell(row.name, "oracle", cells["oracle"], None, None, None))
        tds.append(f'<td class="note wrap">{escape(order_verdict(tuple(cells[m][:2] for m in PAPER_ORDER)))}</td>')
        lines.append("<tr>" + "".join(tds) + "</tr>")
    lines.append("</table></div>")
    return "\n".join(lines)


def _chart(trials: list[Trial]) -> str:
    """The outcome chart as inline SVG (segments link to the filter), the tables' order of (table, method)."""
    from naf_bench.lift.protocol import OUTCOMES

    counts: dict[tuple[str, str], Counter] = {}
    for t in trials:
        counts.setdefault((str(t.record.get("table", "")), str(t.record.get("method", ""))), Counter())[t.outcome] += 1
    tables = [*TABLES, *sorted({tb for tb, _ in counts} - set(TABLES))]
    methods = [*METHOD_ORDER, *sorted({m for _, m in counts} - set(METHOD_ORDER))]
    bars = [(tb, m, f"{tb} · {_label(m)}", dict(counts[(tb, m)])) for tb in tables for m in methods if (tb, m) in counts]
    colours = {**OUTCOME_COLOURS, NOT_LIFTED: "#e1e4e8"}
    return H.outcome_chart(bars, [*OUTCOMES, NOT_LIFTED], colours)


def _measure(record: dict, key: str):
    return (record.get("measures") or {}).get(key)


def _trial_row(t: Trial) -> str:
    r = t.record
    gain = _measure(r, "peak_height_gain_m")
    energy = (r.get("optimisation") or {}).get("energy")
    q = r.get("query_to_target_part_m")
    on, total = _measure(r, "contacts_on_target_parts"), _measure(r, "contacts_total")
    cells = [f'<td>{escape(_short_row(str(r.get("row", ""))))}</td>', f"<td>{escape(_label(str(r.get('method', ''))))}</td>",
             f'<td class="num">{r.get("seed", "-")}</td>', f"<td>{H.badge(t.outcome, OUTCOME_COLOURS)}</td>",
             f'<td class="num">{f"{100 * gain:.1f}" if isinstance(gain, (int, float)) else "-"}</td>',
             f'<td class="num">{on if on is not None else "-"} / {total if total is not None else "-"}</td>',
             f'<td class="num">{f"{100 * q:.1f}" if isinstance(q, (int, float)) else "-"}</td>',
             f'<td class="num">{f"{energy:.4g}" if isinstance(energy, (int, float)) else "-"}</td>',
             f'<td class="note">{escape(str(r.get("reason", "")))}</td>',
             f'<td><a href="trials/{quote(t.name)}.html">page</a></td>']
    attrs = " ".join(f'data-{k}="{escape(str(v))}"' for k, v in (("table", r.get("table", "")), ("row", r.get("row", "")),
                                                                  ("method", r.get("method", "")), ("outcome", t.outcome),
                                                                  ("seed", r.get("seed", ""))))
    return f"<tr {attrs}>" + "".join(cells) + "</tr>"


def _select(key: str, label: str, values: list[tuple[str, str]]) -> str:
    opts = "".join(f'<option value="{escape(v)}">{escape(text)}</option>' for v, text in values)
    return f'<label>{escape(label)}<select id="f-{key}"><option value="">all</option>{opts}</select></label>'


def _index_page(trials: list[Trial], records_dir: Path, experiments: Experiments) -> str:
    records = [t.record for t in trials]
    groups = group_records(records)
    lifted = [r for r in records if "outcome" in r]
    k_all = sum(1 for r in lifted if r.get("success"))
    body = []
    outcomes = Counter(t.outcome for t in trials)
    subtitle = (f"{len(trials)} trial records from <code>{escape(str(records_dir))}</code>, "
                f"{len(lifted)} lift-tested ({k_all} successes). Simulated lift tests in MuJoCo; the paper's numbers "
                "are its real-robot counts out of 10. Built by <code>naf-bench report</code>.")
    chart = H.card("Outcomes of every trial", _chart(trials)
                   + '<p class="note">The same counts as a picture: <a href="outcomes.png">outcomes.png</a> '
                     "(<code>naf-bench tables</code>' chart).</p>",
                   note="Each bar: the trials of one table and method, split by how the lift test ended; click a "
                        "segment to list those trials.")
    body.append(chart)
    tables = [(table, _paper_table(experiments, table, groups)) for table in TABLES]
    tables = "".join(f"<h3>{table.capitalize()} table</h3>{html}" for table, html in tables if html)
    if tables:
        body.append(H.card("The paper's tables: simulated successes beside the paper and the ceiling", H.bar_legend() + tables,
                           note="Each cell: a method's simulated successes / trials; below it the paper's real-robot "
                                "count and the gap to the row's ceiling in percentage points (the oracle, which uses "
                                "ground truth and physics). Paper's order: whether the counts show NAF ≥ SparseDFF ≥ "
                                "DFF with at least one pair of intervals apart (results/tables/comparison.md)."))
    summary = H.markdown_table_html(summary_markdown(experiments, records)).replace("<table>", '<table class="summary">', 1)
    body.append(H.card("Summary by table and method", f'<div class="scroll">{summary}</div>',
                       note="success = lifted and on the demo's part [Wilson 95% interval]; lifted = the target rose, "
                            "was held and left the table, on any part; paper = its real-robot successes over the same "
                            "rows; the oracle is each row's ceiling from ground truth. The other columns count the "
                            "failures by outcome."))
    rows_seen = list(dict.fromkeys(str(t.record.get("row", "")) for t in trials))
    methods_seen = list(dict.fromkeys(str(t.record.get("method", "")) for t in trials))
    tables_seen = list(dict.fromkeys(str(t.record.get("table", "")) for t in trials))
    filters = ('<div class="filters">'
               + _select("table", "table", [(tb, tb) for tb in tables_seen])
               + _select("row", "row", [(r, _short_row(r) + f" ({r.split('/')[0]})") for r in rows_seen])
               + _select("method", "method", [(m, _label(m)) for m in methods_seen])
               + _select("outcome", "outcome", [(o, f"{o} ({c})") for o, c in sorted(outcomes.items())])
               + '<span class="note"><span id="shown">' + str(len(trials)) + f"</span> of {len(trials)} trials shown</span></div>")
    head = ["row", "method", "seed", "outcome", "peak rise (cm)", "contacts on target / all", "query to target (cm)",
            "energy", "reason", ""]
    table = ('<table id="trials"><thead><tr>' + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr></thead><tbody>\n"
             + "\n".join(_trial_row(t) for t in trials) + "\n</tbody></table>")
    body.append(H.card("Every trial", filters + table,
                       note="Filter by table, row, method and outcome (the address keeps the choice: "
                            "<code>index.html#method=naf&amp;outcome=dropped</code>). peak rise: the target's highest "
                            "rise during the lift; query to target: mean distance from the hand's query points to the "
                            "demo's part in the test cloud.", attrs=' id="every-trial"'))
    prov = "".join(f"<li>{escape(p)}</li>" for p in provenance(records))
    body.append(H.card("Provenance", f'<ul class="note">{prov}</ul>'))
    return H.page("naf-bench report: one-shot grasp transfer, simulated", "\n".join(body), subtitle=subtitle,
                  script=H.FILTER_SCRIPT)


def _flat(d: dict, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict) and v and not all(isinstance(x, (int, float, str, bool)) or x is None for x in v.values()):
            out += _flat(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def _trial_page(t: Trial, experiments: Experiments, pictures: _Pictures, hand: _HandDrawer, mcap: str | None,
                neighbours: tuple[str | None, str | None]) -> str:
    r = t.record
    row_name, method, seed = str(r.get("row", "")), str(r.get("method", "")), r.get("seed", "-")
    prev, nxt = neighbours
    nav = ['<a href="../index.html">← index</a>',
           f'<a href="../index.html{_trials_href(row_name, method)}">trials of this row and method</a>']
    nav += [f'<a href="{quote(prev)}.html">← previous seed</a>'] if prev else []
    nav += [f'<a href="{quote(nxt)}.html">next seed →</a>'] if nxt else []
    nav.append(f'<a href="{quote(t.name)}.json">record (JSON)</a>')
    nav.append(f'<a href="../{quote(mcap)}">recording (MCAP, for Foxglove)</a>' if mcap else '<span class="note">no MCAP recorded</span>')
    body = [f'<nav class="trial">{" ".join(nav)}</nav>']

    verdict = [("outcome", H.badge(t.outcome, OUTCOME_COLOURS)), ("reason", escape(str(r.get("reason", "-"))))]
    if "outcome" in r:
        verdict += [(k, escape(H.fmt(r.get(k)))) for k in ("success", "lift_success", "semantic_success")]
    verdict += [("target", escape(f"{r.get('target')} (parts: {', '.join(r.get('target_parts', []))})")),
                ("query points to target part", escape(f"{100 * r['query_to_target_part_m']:.2f} cm")
                 if isinstance(r.get("query_to_target_part_m"), (int, float)) else "-"),
                ("scene cloud", escape(f"{r.get('scene_points', '-')} points")),
                ("pre-training", escape(", ".join(r.get("pretrain", [])) or "none"))]
    if r.get("ablation"):
        verdict.append(("ablation", escape(H.fmt(r["ablation"]))))
    body.append(H.card("Outcome", H.kv_list(verdict)))

    pics = []
    demo_thumb = pictures.demo(str(r.get("demo", "")))
    demo_caption = f"demo {escape(str(r.get('demo')))}: its grasp in its own scene and after its lift test"
    pics.append(f'<figure><img src="../{demo_thumb}" width="480" alt="demo"><figcaption>{demo_caption}</figcaption></figure>'
                if demo_thumb else f'<p class="note">demo {escape(str(r.get("demo")))}: no picture found</p>')
    pts = hand.points(r.get("grasp") or {}) if r.get("grasp") else None
    if pts is not None:
        traj = (r.get("optimisation") or {}).get("palm_trajectory")
        svg = H.grasp_views(pts, np.asarray(traj, dtype=float) if traj else None, np.asarray(r["grasp"]["position"], dtype=float))
        pics.append(f"<figure>{svg}<figcaption>executed grasp in {escape(str(r.get('test_task')))} seed {seed}: the hand's "
                    "query points (blue, shaded by depth), the palm's path during the optimisation (green, light to "
                    "dark) and the executed palm position (red cross); world frame, drawn from the record.</figcaption></figure>")
    else:
        pics.append('<p class="note">no grasp in this record</p>')
    body.append(H.card("Demo and transferred grasp", f'<div class="pics">{"".join(pics)}</div>'))

    extra = []
    transfer = pictures.transfer(r)
    if transfer:
        extra.append(f'<figure><img src="../{transfer}" width="760" alt="transfer"><figcaption>demo and transferred grasp '
                     "in the sensed clouds (naf-bench tables, the row's first seed)</figcaption></figure>")
    scenes = pictures.scenes(r)
    if scenes:
        extra.append(f'<figure><img src="../{scenes}" width="900" alt="scenes"><figcaption>the row\'s scenes at their '
                     "listed seeds: pre-training, demo, and the test task at seed 0 (parts in vocabulary colours)</figcaption></figure>")
    if extra:
        body.append(H.card("Row pictures", f'<div class="pics">{"".join(extra)}</div>'))

    measures = r.get("measures") or {}
    if measures:
        shown = [(k, v) for k, v in _flat({k: v for k, v in measures.items() if k != "physics"})]
        items = [(k, escape(H.fmt(v))) for k, v in shown]
        half = (len(items) + 1) // 2
        columns = f'<div class="pics"><div>{H.kv_list(items[:half])}</div><div>{H.kv_list(items[half:])}</div></div>'
        body.append(H.card("Lift-test measures", columns
                           + (f"<details><summary>physics settings of the test</summary>"
                              f"{H.kv_list([(k, escape(H.fmt(v))) for k, v in _flat(measures['physics'])])}</details>"
                              if isinstance(measures.get("physics"), dict) else ""),
                           note="Lengths in m, angles in deg or rad as named, times in s (docs/lift_test.md)."))

    opt = r.get("optimisation") or {}
    if opt:
        items = [("energy", escape(H.fmt(opt.get("energy")))), ("terms", escape(H.fmt(opt.get("terms")))),
                 ("executed restart", escape(H.fmt(opt.get("best_restart")))),
                 ("lowest-energy restart", escape(H.fmt(opt.get("lowest_energy_restart")))),
                 ("feature term divided by", escape(H.fmt(opt.get("feature_scale"))))]
        reach = opt.get("reachability_by_restart")
        if reach:
            items.append(("reach checked", escape("; ".join(f"restart {x.get('restart')}: {H.fmt(x.get('reachability'))}" for x in reach))))
        chart = H.restart_chart(opt.get("restart_energies") or [], int(opt.get("best_restart", -1)), int(opt.get("lowest_energy_restart", -1)))
        body.append(H.card("Grasp optimisation", f'<div class="pics"><div>{H.kv_list(items)}</div><figure>{chart}'
                           "<figcaption>final energy of each restart: executed (dark), lowest energy (red outline)"
                           "</figcaption></figure></div>"))

    timings = r.get("timings_s") or {}
    prov = [("backbone", escape(str(r.get("backbone")))), ("config hash", escape(str(r.get("config_hash")))),
            ("versions", escape(H.fmt(r.get("versions") or {}))), ("torch threads", escape(str(r.get("torch_threads")))),
            ("wall time by stage (s)", escape(H.fmt({k: v for k, v in timings.items() if not isinstance(v, dict)}, 3))),
            ("record", escape(str(t.source)))]
    body.append(H.card("Provenance", H.kv_list(prov)))
    title = f"{_label(method)} · {row_name} · seed {seed}"
    subtitle = f"{escape(str(r.get('table', '')))} table · demo {escape(str(r.get('demo')))} → test {escape(str(r.get('test_task')))}"
    return H.page(title, "\n".join(body), subtitle=subtitle, css_href="../style.css")
