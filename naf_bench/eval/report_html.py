"""HTML and inline-SVG pieces of the static report (:mod:`naf_bench.eval.report`): page frame, style, Wilson bars,
small charts and the two orthographic views of a grasp. Pure string building: nothing here reads records or files."""

from __future__ import annotations

from html import escape

import numpy as np

from naf_bench.eval.metrics import wilson_interval

METHOD_COLOURS = {"naf": "#3b6fd1", "sparsedff": "#d9822b", "dff": "#7a52b3", "oracle": "#2e9e57"}
"""Bar colour of each method; others get grey."""

STYLE = """
:root { --ink: #1f2328; --muted: #656d76; --line: #d8dee4; --card: #ffffff; --page: #f4f6f8; --accent: #3b6fd1; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       color: var(--ink); background: var(--page); }
header.top { background: #1f2a3a; color: #fff; padding: 14px 28px; }
header.top h1 { margin: 0; font-size: 21px; font-weight: 600; }
header.top p { margin: 3px 0 0; color: #c7d0db; font-size: 13px; }
header.top a { color: #9cc0ff; }
main { padding: 16px 28px 40px; max-width: 1500px; }
section.card { background: var(--card); border: 1px solid var(--line); border-radius: 8px; padding: 12px 16px;
               margin: 0 0 16px; }
h2 { font-size: 16px; margin: 0 0 8px; }
h3 { font-size: 14px; margin: 14px 0 4px; }
p.note, .note { color: var(--muted); font-size: 12px; margin: 4px 0 8px; }
table { border-collapse: collapse; font-size: 12.5px; }
th, td { padding: 3px 7px; border-bottom: 1px solid #eaeef2; text-align: left; vertical-align: middle; }
th { background: #f6f8fa; font-weight: 600; white-space: nowrap; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
td.rate { white-space: nowrap; }
td.rate .sub { display: block; color: var(--muted); font-size: 11px; margin-left: 2px; }
.scroll { overflow-x: auto; }
td.nowrap, table.summary td { white-space: nowrap; }
td.wrap { min-width: 110px; }
table.paper { width: 100%; min-width: 1040px; table-layout: fixed; }
table.paper td.nowrap { white-space: normal; }
table.summary th { white-space: normal; }
table.summary td, table.summary th { padding: 3px 5px; font-size: 12px; }
svg.outcomes { max-width: 100%; height: auto; display: block; }
td .pre { display: block; color: var(--muted); font-size: 11px; }
td.rate a { color: inherit; text-decoration: none; }
td.rate a:hover .txt { text-decoration: underline; }
.txt { font-variant-numeric: tabular-nums; font-size: 12px; }
.paper { color: var(--muted); font-variant-numeric: tabular-nums; }
tr.total td { font-weight: 600; border-top: 2px solid var(--line); }
.grid2 { display: grid; grid-template-columns: minmax(0, 1.35fr) minmax(0, 1fr); gap: 16px; }
.grid2 > section.card { margin: 0; }
img.chart { max-width: 100%; height: auto; display: block; }
.badge { display: inline-block; padding: 1px 7px; border-radius: 10px; font-size: 11.5px; color: #fff;
         white-space: nowrap; }
.filters { display: flex; gap: 14px; align-items: center; flex-wrap: wrap; margin: 4px 0 10px; }
.filters label { font-size: 12.5px; color: var(--muted); }
.filters select { font: inherit; padding: 2px 4px; margin-left: 4px; }
#shown { font-weight: 600; }
a { color: var(--accent); }
.legend span { margin-right: 14px; white-space: nowrap; }
dl.kv { display: grid; grid-template-columns: max-content 1fr; gap: 2px 14px; margin: 0; font-size: 12.5px; }
dl.kv dt { color: var(--muted); }
dl.kv dd { margin: 0; font-variant-numeric: tabular-nums; word-break: break-word; }
.pics { display: flex; flex-wrap: wrap; gap: 16px; align-items: flex-start; }
figure { margin: 0; }
figcaption { color: var(--muted); font-size: 12px; margin-top: 3px; max-width: 640px; }
nav.trial { font-size: 13px; margin-bottom: 10px; }
nav.trial a { margin-right: 14px; }
details summary { cursor: pointer; color: var(--accent); font-size: 12.5px; }
pre { font-size: 11.5px; background: #f6f8fa; padding: 8px; overflow-x: auto; }
"""


def page(title: str, body: str, subtitle: str = "", css_href: str = "style.css", script: str = "") -> str:
    """A whole HTML page: the shared style sheet by relative link, an optional inline script at the end."""
    sub = f"<p>{subtitle}</p>" if subtitle else ""
    tail = f"<script>\n{script}\n</script>\n" if script else ""
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n<title>{escape(title)}</title>\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f'<link rel="stylesheet" href="{escape(css_href)}">\n</head>\n<body>\n'
            f'<header class="top"><h1>{escape(title)}</h1>{sub}</header>\n<main>\n{body}\n</main>\n{tail}</body>\n</html>\n')


def card(title: str, inner: str, note: str = "", attrs: str = "") -> str:
    note_html = f'<p class="note">{note}</p>' if note else ""
    return f'<section class="card"{attrs}>\n<h2>{escape(title)}</h2>{note_html}\n{inner}\n</section>\n'


def badge(outcome: str, colours: dict[str, str]) -> str:
    """A coloured label for an outcome (dark text on the light colours)."""
    colour = colours.get(outcome, "#888888")
    light = _luminance(colour) > 0.6
    style = f"background:{colour}" + (";color:#1f2328" if light else "")
    return f'<span class="badge" style="{style}">{escape(outcome)}</span>'


def _luminance(hex_colour: str) -> float:
    r, g, b = (int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5))
    return 0.299 * r + 0.587 * g + 0.114 * b


def wilson_bar(successes: int, trials: int, colour: str, paper: int | None = None, paper_trials: int = 10,
               width: int = 120, height: int = 16) -> str:
    """Inline SVG on a 0..1 success-rate axis: the Wilson 95% interval as a bar, the observed rate as a dot and,
    given ``paper``, the paper's rate (``paper / paper_trials``) as a hollow diamond. Empty for zero trials."""
    if trials <= 0:
        return ""
    lo, hi = wilson_interval(successes, trials)
    pad = 4
    span = width - 2 * pad

    def x(v: float) -> float:
        return pad + span * v

    mid = height / 2
    parts = [f'<svg class="wb" width="{width}" height="{height}" viewBox="0 0 {width} {height}" role="img">',
             f"<title>{successes}/{trials}, Wilson 95% [{lo:.2f}, {hi:.2f}]"
             + (f"; paper {paper}/{paper_trials}" if paper is not None else "") + "</title>",
             f'<line x1="{x(0):.1f}" y1="{mid}" x2="{x(1):.1f}" y2="{mid}" stroke="#d0d7de" stroke-width="1"/>']
    parts += [f'<line x1="{x(t):.1f}" y1="{mid - 3}" x2="{x(t):.1f}" y2="{mid + 3}" stroke="#d0d7de"/>' for t in (0, 0.5, 1)]
    parts.append(f'<rect x="{x(lo):.1f}" y="{mid - 4}" width="{max(1.5, x(hi) - x(lo)):.1f}" height="8" rx="2" '
                 f'fill="{colour}" fill-opacity="0.35" stroke="{colour}" stroke-width="0.8"/>')
    parts.append(f'<circle cx="{x(successes / trials):.1f}" cy="{mid}" r="3.2" fill="{colour}"/>')
    if paper is not None:
        px, s = x(paper / paper_trials), 4.2
        parts.append(f'<path d="M{px:.1f} {mid - s} L{px + s:.1f} {mid} L{px:.1f} {mid + s} L{px - s:.1f} {mid} Z" '
                     'fill="none" stroke="#1f2328" stroke-width="1.2"/>')
    parts.append("</svg>")
    return "".join(parts)


def bar_legend(colour: str = "#3b6fd1") -> str:
    """What the Wilson bars show, drawn with the same marks."""
    demo = wilson_bar(3, 10, colour, paper=8)
    return (f'<div class="legend note">{demo} bar: Wilson 95% interval of the simulated success rate (axis 0 to 1, '
            "ticks at 0, 0.5, 1); dot: the observed rate; hollow diamond: the paper's real-robot rate (k/10). "
            "Click a cell to list its trials.</div>")


def markdown_table_html(markdown: str) -> str:
    """The first pipe table of a Markdown text as an HTML table (cells as text; *x* as emphasis)."""
    rows = [line.strip() for line in markdown.splitlines() if line.strip().startswith("|")]
    if len(rows) < 2:
        return ""

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip().strip("|").split("|")]

    head, body = cells(rows[0]), [cells(r) for r in rows[2:]]
    out = ["<table>", "<tr>" + "".join(f"<th>{_md_inline(h)}</th>" for h in head) + "</tr>"]
    for r in body:
        cls = ' class="total"' if r and r[0] == "all" else ""
        out.append(f"<tr{cls}>" + "".join(f'<td class="{"num" if _numeric(c) else ""}">{_md_inline(c)}</td>' for c in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _numeric(text: str) -> bool:
    return bool(text) and text[0].isdigit()


def _md_inline(text: str) -> str:
    """Escape, then Markdown's *emphasis* and `code`."""
    import re

    t = escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", t)


def kv_list(items: list[tuple[str, str]]) -> str:
    """A definition list of (name, value-as-HTML) pairs."""
    return '<dl class="kv">' + "".join(f"<dt>{escape(k)}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


def fmt(value, digits: int = 4) -> str:
    """A measure as short text: floats to ``digits`` significant digits, lists shortened, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "0" if value == 0 else f"{value:.{digits}g}"
    if isinstance(value, (list, tuple)):
        if not value:
            return "none"
        shown = ", ".join(fmt(v, digits) for v in value[:8])
        return shown + (f", ... ({len(value)} in all)" if len(value) > 8 else "")
    if isinstance(value, dict):
        return ", ".join(f"{k}: {fmt(v, digits)}" for k, v in value.items()) or "none"
    return str(value)


def restart_chart(energies: list[float], executed: int, lowest: int, width: int = 340, height: int = 110) -> str:
    """Inline SVG bars of every restart's final energy; the executed restart filled dark, the lowest-energy one outlined."""
    if not energies:
        return ""
    e = np.asarray(energies, dtype=float)
    top = float(np.nanmax(e)) if np.isfinite(e).any() else 1.0
    top = top if top > 0 else 1.0
    left, bottom, pad = 34, 16, 4
    bw = (width - left - pad) / len(e)
    parts = [f'<svg width="{width}" height="{height}" viewBox="0 0 {width} {height}" role="img">',
             "<title>final energy of each restart</title>",
             f'<line x1="{left}" y1="{height - bottom}" x2="{width - pad}" y2="{height - bottom}" stroke="#8c959f"/>',
             f'<text x="{left - 4}" y="{pad + 8}" font-size="9" text-anchor="end" fill="#656d76">{top:.3g}</text>',
             f'<text x="{left - 4}" y="{height - bottom}" font-size="9" text-anchor="end" fill="#656d76">0</text>']
    for i, v in enumerate(e):
        h = 0.0 if not np.isfinite(v) else max(0.0, v) / top * (height - bottom - pad)
        fill = "#1f2a3a" if i == executed else "#9fb7e3"
        stroke = ' stroke="#c44e52" stroke-width="1.5"' if i == lowest else ""
        x = left + i * bw + 0.12 * bw
        parts.append(f'<rect x="{x:.1f}" y="{height - bottom - h:.1f}" width="{0.76 * bw:.1f}" height="{h:.1f}" fill="{fill}"{stroke}>'
                     f"<title>restart {i}: {v:.4g}</title></rect>")
        if len(e) <= 24:
            parts.append(f'<text x="{x + 0.38 * bw:.1f}" y="{height - 4}" font-size="8.5" text-anchor="middle" fill="#656d76">{i}</text>')
    parts.append("</svg>")
    return "".join(parts)


def grasp_views(hand: np.ndarray, trajectory: np.ndarray | None, palm: np.ndarray, size: int = 300) -> str:
    """Inline SVG: the hand's query points at the executed grasp (world frame, m) seen from above (x right, y up) and
    from the arm's side (y right, z up, the table at z = 0), with the palm's optimisation path (green, light to dark)
    and the executed palm position (red cross). Both panels share one scale."""
    hand = np.asarray(hand, dtype=float).reshape(-1, 3)
    traj = np.asarray(trajectory, dtype=float).reshape(-1, 3) if trajectory is not None and len(trajectory) else np.zeros((0, 3))
    palm = np.asarray(palm, dtype=float).reshape(3)
    every = np.concatenate([hand, traj, palm[None]])
    lo, hi = every.min(axis=0), every.max(axis=0)
    lo[2] = min(lo[2], 0.0)  # keep the table in the side view
    extent = float(max(hi - lo)) * 1.12 + 1e-3
    centre = (lo + hi) / 2
    views = (("top view (x right, y up)", 0, 1), ("side view from +x, facing the arm (y right, z up)", 1, 2))
    panels = []
    for title, a, b in views:
        def px(p, a=a, b=b):
            u = (p[..., a] - centre[a]) / extent + 0.5
            v = 0.5 - (p[..., b] - centre[b]) / extent
            return u * size, v * size + 18

        g = [f'<g><text x="{size / 2}" y="12" font-size="11" text-anchor="middle" fill="#1f2328">{escape(title)}</text>',
             f'<rect x="0.5" y="18.5" width="{size - 1}" height="{size - 1}" fill="#fbfcfd" stroke="#d8dee4"/>']
        if b == 2:  # the table's surface
            _, ty = px(np.array([0.0, 0.0, 0.0]))
            if 18 <= ty <= size + 18:
                g.append(f'<line x1="1" y1="{ty:.1f}" x2="{size - 1}" y2="{ty:.1f}" stroke="#b08a5a" stroke-width="2"/>'
                         f'<text x="{size - 4}" y="{ty - 3:.1f}" font-size="9" text-anchor="end" fill="#8c6a3e">table z = 0</text>')
        depth_axis = ({0, 1, 2} - {a, b}).pop()
        d = hand[:, depth_axis]
        near = (d - d.min()) / (np.ptp(d) + 1e-9)
        u, v = px(hand)
        bins = np.minimum((near * 5).astype(int), 4)
        for level in range(5):  # far to near; each shade one path of dots (zero-length round-capped segments)
            sel = bins == level
            if sel.any():
                dots = "".join(f"M{x:.1f} {y:.1f}h0" for x, y in zip(u[sel], v[sel]))
                light = 175 - 30 * level
                g.append(f'<path d="{dots}" stroke="rgb({light // 3},{light // 2 + 40},{light + 60})" '
                         'stroke-width="3.6" stroke-linecap="round"/>')
        if len(traj):
            tu, tv = px(traj)
            pts = " ".join(f"{x:.1f},{y:.1f}" for x, y in zip(tu, tv))
            g.append(f'<polyline points="{pts}" fill="none" stroke="#2e9e57" stroke-width="1.4" stroke-opacity="0.8"/>')
            n = len(traj)
            for i, (x, y) in enumerate(zip(tu, tv)):
                green = int(200 - 130 * i / max(1, n - 1))
                g.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2.2" fill="rgb(30,{green},70)"/>')
        cu, cv = px(palm)
        g.append(f'<path d="M{cu - 5:.1f} {cv - 5:.1f} L{cu + 5:.1f} {cv + 5:.1f} M{cu - 5:.1f} {cv + 5:.1f} L{cu + 5:.1f} {cv - 5:.1f}" '
                 'stroke="#c44e52" stroke-width="2"/>')
        scale_px = 0.05 / extent * size  # a 5 cm scale bar
        g.append(f'<line x1="8" y1="{size + 10}" x2="{8 + scale_px:.1f}" y2="{size + 10}" stroke="#1f2328" stroke-width="2"/>'
                 f'<text x="{12 + scale_px:.1f}" y="{size + 13}" font-size="9" fill="#1f2328">5 cm</text></g>')
        panels.append("".join(g))
    width = 2 * size + 20
    return (f'<svg width="{width}" height="{size + 22}" viewBox="0 0 {width} {size + 22}" role="img">'
            "<title>executed grasp and palm path</title>"
            f'{panels[0]}<g transform="translate({size + 20},0)">{panels[1]}</g></svg>')


def outcome_chart(bars: list[tuple[str, str, str, dict[str, int]]], outcomes: list[str], colours: dict[str, str],
                  width: int = 1160) -> str:
    """Inline SVG of stacked horizontal bars, one per (table, method, label, {outcome: trials}), segments in
    ``outcomes`` order and linked to the index's filter (``#table=..&method=..&outcome=..``); a legend below."""
    from urllib.parse import quote

    left, right, bar_h, gap, top = 150, 40, 16, 5, 6
    most = max((sum(c.values()) for *_, c in bars), default=1) or 1
    span = width - left - right
    used = [o for o in outcomes if any(c.get(o) for *_, c in bars)]
    per_line = max(1, (width - left) // 110)
    legend_rows = (len(used) + per_line - 1) // per_line
    height = top + len(bars) * (bar_h + gap) + 26 + 16 * legend_rows
    parts = [f'<svg width="{width}" height="{height}" viewBox="0 0 {width} {height}" role="img" class="outcomes">',
             "<title>lift-test outcome of every trial, by table and method</title>"]
    previous_table = None
    for i, (table, method, label, counts) in enumerate(bars):
        y = top + i * (bar_h + gap)
        if previous_table is not None and table != previous_table:
            parts.append(f'<line x1="4" y1="{y - gap / 2 - 0.5}" x2="{width - 4}" y2="{y - gap / 2 - 0.5}" stroke="#eaeef2"/>')
        previous_table = table
        parts.append(f'<text x="{left - 8}" y="{y + bar_h - 3.5}" font-size="11.5" text-anchor="end" fill="#1f2328">'
                     f"{escape(label)}</text>")
        x = float(left)
        for o in used:
            n = counts.get(o, 0)
            if not n:
                continue
            w = span * n / most
            href = f"#table={quote(table)}&method={quote(method)}&outcome={quote(o)}"
            parts.append(f'<a href="{escape(href)}"><rect x="{x:.1f}" y="{y}" width="{w:.1f}" height="{bar_h}" '
                         f'fill="{colours.get(o, "#bbbbbb")}"><title>{escape(label)}: {n} {escape(o)}</title></rect></a>')
            if w > 16:
                ink = "#1f2328" if _luminance(colours.get(o, "#bbbbbb")) > 0.6 else "#ffffff"
                parts.append(f'<text x="{x + w / 2:.1f}" y="{y + bar_h - 3.5}" font-size="10" text-anchor="middle" '
                             f'fill="{ink}" pointer-events="none">{n}</text>')
            x += w
        parts.append(f'<text x="{x + 5:.1f}" y="{y + bar_h - 3.5}" font-size="10.5" fill="#656d76">{sum(counts.values())}</text>')
    y = top + len(bars) * (bar_h + gap) + 10
    for j, o in enumerate(used):
        lx, ly = left + (j % per_line) * 110, y + (j // per_line) * 16
        parts.append(f'<rect x="{lx}" y="{ly}" width="11" height="11" fill="{colours.get(o, "#bbbbbb")}"/>'
                     f'<text x="{lx + 15}" y="{ly + 9.5}" font-size="10.5" fill="#1f2328">{escape(o)}</text>')
    parts.append("</svg>")
    return "".join(parts)


FILTER_SCRIPT = """
(function () {
  var keys = ["table", "row", "method", "outcome"];
  var rows = Array.prototype.slice.call(document.querySelectorAll("#trials tbody tr"));
  function sel(k) { return document.getElementById("f-" + k); }
  function apply() {
    var want = {}, shown = 0;
    keys.forEach(function (k) { want[k] = sel(k).value; });
    rows.forEach(function (tr) {
      var ok = keys.every(function (k) { return !want[k] || tr.getAttribute("data-" + k) === want[k]; });
      tr.style.display = ok ? "" : "none";
      if (ok) { shown += 1; }
    });
    document.getElementById("shown").textContent = shown;
  }
  function fromHash() {
    var params = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (p) {
      var kv = p.split("=");
      if (kv.length === 2) { params[decodeURIComponent(kv[0])] = decodeURIComponent(kv[1]); }
    });
    var any = false;
    keys.forEach(function (k) {
      if (k in params) { sel(k).value = params[k]; any = true; }
      else if (Object.keys(params).length) { sel(k).value = ""; }
    });
    apply();
    return any;
  }
  keys.forEach(function (k) {
    sel(k).addEventListener("change", function () {
      var parts = [];
      keys.forEach(function (j) { if (sel(j).value) { parts.push(j + "=" + encodeURIComponent(sel(j).value)); } });
      history.replaceState(null, "", parts.length ? "#" + parts.join("&") : location.pathname);
      apply();
    });
  });
  window.addEventListener("hashchange", function () {
    if (fromHash()) { document.getElementById("trials").scrollIntoView(); }
  });
  if (fromHash()) { document.getElementById("trials").scrollIntoView(); }
})();
"""
"""The index's filter: four selects (table, row, method, outcome) hide trial rows; ``#row=..&method=..`` in the address
sets them, so table cells link to their trials (works from file://, no library)."""
