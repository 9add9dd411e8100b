"""Generated blocks inside the READMEs: the numbers a reader sees there come from the tables, never by hand.

A block is delimited by two HTML comments that Markdown does not show::

    <!-- summary:begin (any note) -->
    ...replaced by `naf-bench tables` / `naf-bench ablate`...
    <!-- summary:end -->

:func:`readme_blocks` derives every block's text from the tables written under
a results folder; :func:`refresh_blocks` puts them into a file, leaving
everything outside the markers as it was. A test checks the committed READMEs
against the committed records.
"""

from __future__ import annotations

import re
from pathlib import Path

from naf_bench.io import atomic_write_bytes

BULLETS = "- "
"""A block source's marker for "copy the first bullet list" (the findings, :mod:`naf_bench.eval.findings`)."""

EVERY_TABLE = "every table"
"""A block source's marker for "copy every Markdown table, each under its ``## `` heading as a bold line" (the
feature ablation's one table a scene row)."""

GENERATED_READING = "## What it shows"
"""A block source's marker for "copy the paragraph under the heading that starts so" (the feature ablation's
reading, computed from its numbers)."""

BLOCK_SOURCES = {
    "summary": ("tables/summary.md", None),
    "summary-all": ("tables/summary.md", "| all |"),
    "comparison": ("tables/comparison.md", None),
    "paired": ("tables/paired.md", None),
    "ablation": ("tables/ablation.md", None),
    "sweeps": ("tables/sweeps.md", None),
    "regeneration": ("tables/regeneration.md", None),
    "generalisation": ("generalisation/tables/summary.md", None),
    "generalisation-paired": ("generalisation/tables/paired.md", None),
    "findings": ("tables/findings.md", BULLETS),
    "generalisation-findings": ("generalisation/tables/findings.md", BULLETS),
    "feature-ablation": ("feature_ablation/table.md", EVERY_TABLE),
    "feature-ablation-reading": ("feature_ablation/table.md", GENERATED_READING),
    "feature-ablation-seeds": ("feature_ablation/table.md", BULLETS),
    "robustness": ("figures/robustness/summary.md", None),
}
"""Block name -> (file under the results folder, what to copy: the first Markdown table, its rows filtered to those
starting with the given text (None: all rows); for :data:`BULLETS`, the file's first bullet list; for
:data:`EVERY_TABLE`, all its tables under their headings; for :data:`GENERATED_READING`, that section's paragraph). The
generalisation blocks come from the held-out seeds' own results folder (``tables --generalisation``)."""


def _markdown_table(text: str, row_prefix: str | None) -> str:
    """The first Markdown table of ``text`` (header, rule, rows), rows filtered by ``row_prefix``."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("|")), None)
    if start is None:
        return ""
    table = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        table.append(line)
    header, rule, rows = table[0], table[1], table[2:]
    if row_prefix is not None:
        rows = [r for r in rows if r.startswith(row_prefix)]
    return "\n".join([header, rule, *rows])


def _bullet_list(text: str) -> str:
    """The first bullet list of ``text``: its ``- `` lines and their indented continuations."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith(BULLETS)), None)
    if start is None:
        return ""
    items = []
    for line in lines[start:]:
        if not (line.startswith(BULLETS) or (line.startswith("  ") and line.strip())):
            break
        items.append(line)
    return "\n".join(items)


def _every_table(text: str) -> str:
    """Every Markdown table of ``text``, each after its ``## `` heading as a bold line, separated by blank lines."""
    parts, heading, lines = [], None, text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("## "):
            heading = line[3:].strip()
        elif line.startswith("|") and (i == 0 or not lines[i - 1].startswith("|")):
            table = _markdown_table("\n".join(lines[i:]), None)
            parts.append((f"**{heading}**\n\n" if heading else "") + table)
    return "\n\n".join(parts)


def _section_paragraph(text: str, heading: str) -> str:
    """The first paragraph after the line that starts with ``heading``; "" if there is none."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith(heading)), None)
    if start is None:
        return ""
    body = []
    for line in lines[start + 1:]:
        if not line.strip():
            if body:
                break
            continue
        body.append(line)
    return "\n".join(body)


def readme_blocks(results: Path) -> dict[str, str]:
    """Every block whose source table exists under ``results``, by block name."""
    blocks = {}
    for name, (file, prefix) in BLOCK_SOURCES.items():
        path = Path(results) / file
        if path.is_file():
            text = path.read_text()
            if prefix == BULLETS:
                blocks[name] = _bullet_list(text)
            elif prefix == EVERY_TABLE:
                blocks[name] = _every_table(text)
            elif prefix == GENERATED_READING:
                blocks[name] = _section_paragraph(text, prefix)
            else:
                blocks[name] = _markdown_table(text, prefix)
    return blocks


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- {re.escape(name)}:begin[^>]*-->\n)(.*?)(<!-- {re.escape(name)}:end -->)", re.DOTALL)


def replace_blocks(text: str, blocks: dict[str, str]) -> str:
    """``text`` with the body of every block it has (of ``blocks``) replaced; others untouched."""
    for name, body in blocks.items():
        text = _pattern(name).sub(lambda m, body=body: m.group(1) + body.rstrip("\n") + "\n" + m.group(3), text)
    return text


def block_bodies(text: str) -> dict[str, str]:
    """The current body of every known block in ``text``, by name."""
    found = {}
    for name in BLOCK_SOURCES:
        match = _pattern(name).search(text)
        if match:
            found[name] = match.group(2).rstrip("\n")
    return found


def refresh_blocks(path: Path, blocks: dict[str, str]) -> bool:
    """Rewrite the blocks of the file at ``path`` (atomically); True if it changed. A missing file is left alone."""
    path = Path(path)
    if not path.is_file():
        return False
    old = path.read_text()
    new = replace_blocks(old, blocks)
    if new == old:
        return False
    atomic_write_bytes(path, new.encode())
    return True


def refresh_readmes(results: Path) -> list[Path]:
    """Refresh the blocks of ``results/README.md`` and, for the project's own ``results/``, of the top README."""
    from naf_bench.paths import PROJECT_ROOT

    results = Path(results)
    blocks = readme_blocks(results)
    targets = [results / "README.md"]
    if results.resolve() == (PROJECT_ROOT / "results").resolve():
        targets.append(PROJECT_ROOT / "README.md")
    return [path for path in targets if refresh_blocks(path, blocks)]
