"""The static HTML report (naf-bench report): every page and link there, the tables' numbers, bad input refused,
and the index opened in headless Chromium."""

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.metrics import wilson_interval
from naf_bench.eval.report import MARKER, NOT_LIFTED, write_report

REPO = Path(__file__).resolve().parents[1]
COMMITTED = REPO / "results" / "records"
PICKED = [  # a few committed records: two rows, every method on one, an oracle success and method failures
    *(f"scene__monkey_back-to-horse_in_context/{m}/seed_00{s}.json" for m in ("naf", "sparsedff", "dff", "oracle") for s in (0, 1)),
    "functional__nail_hammer-to-thor_hammer/sparsedff/seed_000.json",
    "functional__nail_hammer-to-thor_hammer/oracle/seed_000.json",
]
ABLATION_RECORDS = REPO / "results" / "ablation" / "records"
ABLATION = min(ABLATION_RECORDS.rglob("seed_*.json"))  # a committed ablation record: the first, whatever cells are recorded
CHROMIUM = Path("/usr/bin/chromium")


def _copy_records(dest: Path) -> Path:
    records = dest / "records"
    for rel in PICKED:
        target = records / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(COMMITTED / rel, target)
    target = records / ABLATION.relative_to(ABLATION_RECORDS)  # a record without a lift test
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ABLATION, target)
    (records / PICKED[0]).with_suffix(".mcap").write_bytes(b"\x89MCAP0\r\n stand-in")  # a recording beside one record
    return records


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    records = _copy_records(base / "results")
    summary = write_report(records, base / "site", load_experiments())
    return records, base / "site", summary


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.rows = [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("href", "src"):
            if a.get(key) is not None:
                self.links.append(a[key])
        if tag == "tr" and "data-method" in a:
            self.rows.append(a)


def _parse(path: Path) -> _Links:
    p = _Links()
    p.feed(path.read_text())
    return p


def test_every_local_href_and_src_resolves_and_nothing_is_remote(built):
    _, site, _ = built
    pages = sorted(site.rglob("*.html"))
    assert len(pages) > 5
    checked = 0
    for page in pages:
        for link in _parse(page).links:
            parts = urlsplit(link)
            assert not parts.scheme and not parts.netloc, f"{page.name}: non-local link {link!r}"
            assert not link.startswith("/"), f"{page.name}: absolute link {link!r}"
            if not parts.path:  # a fragment of the same page (the index's filter)
                continue
            target = (page.parent / unquote(parts.path)).resolve()
            assert target.is_file(), f"{page.name}: {link!r} does not resolve"
            assert site.resolve() in target.parents, f"{page.name}: {link!r} leaves the report folder"
            checked += 1
    assert checked > 50


def test_each_trial_has_a_page_and_a_row_in_the_index(built):
    records, site, summary = built
    sources = sorted(records.rglob("seed_*.json"))
    assert summary.trials == len(sources) == len(PICKED) + 1
    index = _parse(site / "index.html")
    linked = {unquote(link) for link in index.links if link.startswith("trials/")}
    for src in sources:
        name = "__".join(src.relative_to(records).with_suffix("").parts)
        assert (site / "trials" / f"{name}.html").is_file()
        assert json.loads((site / "trials" / f"{name}.json").read_text()) == json.loads(src.read_text())
        assert f"trials/{name}.html" in linked
    # the filter's data attributes say what each record says
    shown = {(r["data-row"], r["data-method"], r["data-seed"]): r["data-outcome"] for r in index.rows}
    assert len(shown) == len(sources)
    for src in sources:
        rec = json.loads(src.read_text())
        assert shown[(rec["row"], rec["method"], str(rec["seed"]))] == rec.get("outcome", NOT_LIFTED)
    assert any(r["data-outcome"] == NOT_LIFTED for r in index.rows)


def test_tables_show_the_paper_the_oracle_and_wilson_bars_of_the_records(built):
    records, site, _ = built
    html = (site / "index.html").read_text()
    row = load_experiments().row("scene/monkey_back->horse_in_context")
    for method in ("naf", "sparsedff", "dff", "oracle"):
        recs = [json.loads(p.read_text()) for p in (records / "scene__monkey_back-to-horse_in_context" / method).glob("seed_*.json")]
        k, n = sum(r["success"] for r in recs), len(recs)
        lo, hi = wilson_interval(k, n)
        paper = f"; paper {row.paper[method]}/10" if method in row.paper else ""
        assert f"<title>{k}/{n}, Wilson 95% [{lo:.2f}, {hi:.2f}]{paper}</title>" in html, method
    assert "Oracle (ceiling)" in html and "paper&#x27;s order" in html
    assert (site / "outcomes.png").stat().st_size > 1000 and 'src="outcomes.png"' not in html  # the SVG chart, PNG linked
    assert '<svg width="1160"' in html  # the outcome chart


def test_trial_page_shows_the_grasp_the_demo_and_the_mcap_when_recorded(built):
    records, site, summary = built
    name = PICKED[0].replace("/", "__").removesuffix(".json")
    page = (site / "trials" / f"{name}.html").read_text()
    assert f'href="../mcap/{name}.mcap"' in page and (site / "mcap" / f"{name}.mcap").is_file()
    assert summary.mcaps == 1
    assert "executed grasp" in page and "top view" in page and "<polyline" in page  # the palm path from the record
    assert "demo monkey_back" in page and 'src="../assets/demo_monkey_back.jpg"' in page
    other = (site / "trials" / f"{PICKED[1].replace('/', '__').removesuffix('.json')}.html").read_text()
    assert "no MCAP recorded" in other


def test_bad_records_or_out_folder_is_refused_and_an_earlier_report_is_replaced(built, tmp_path):
    records, site, _ = built
    exp = load_experiments()
    with pytest.raises(NafBenchError, match="no such folder"):
        write_report(tmp_path / "missing", tmp_path / "out", exp)
    (tmp_path / "empty").mkdir()
    with pytest.raises(NafBenchError, match="holds no trial records"):
        write_report(tmp_path / "empty", tmp_path / "out", exp)
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "notes.txt").write_text("keep me")
    with pytest.raises(NafBenchError, match="not an earlier report"):
        write_report(records, precious, exp)
    assert (precious / "notes.txt").read_text() == "keep me" and len(list(precious.iterdir())) == 1
    with pytest.raises(NafBenchError, match="inside the records"):
        write_report(records, records / "report", exp)
    with pytest.raises(NafBenchError, match="would hold the records"):
        write_report(records, records.parent, exp)
    # an earlier report is replaced whole: a stale file of it goes
    (site / "trials" / "stale.html").write_text("old")
    assert (site / MARKER).is_file()
    write_report(records, site, exp)
    assert not (site / "trials" / "stale.html").exists() and (site / "index.html").is_file()
    assert not list(site.parent.glob(f".{site.name}.*"))  # no building or old folder left behind


def test_cli_report_exits_2_on_bad_input(tmp_path):
    from naf_bench.cli import main

    assert main(["report", "--records", str(tmp_path / "missing"), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def _chromium(args: list[str], user_dir: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={user_dir}",
                           *args], capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(not CHROMIUM.is_file(), reason="no /usr/bin/chromium (Debian package chromium) to open the report")
def test_index_in_headless_chromium_draws_a_picture_and_the_filter_hides_rows(built, tmp_path):
    from PIL import Image

    _, site, _ = built
    index = (site / "index.html").resolve()
    shot = tmp_path / "index.png"
    run = _chromium([f"--screenshot={shot}", "--window-size=1280,1600", index.as_uri()], tmp_path / "profile")
    assert shot.is_file(), run.stderr[-2000:]
    image = np.asarray(Image.open(shot).convert("RGB"))
    assert image.shape[:2] == (1600, 1280)
    colours = np.unique(image.reshape(-1, 3)[::7], axis=0)
    assert len(colours) > 50  # text, bars, chart segments: not a blank or one-colour page
    assert (image.reshape(-1, 3).std(axis=0) > 10).all()
    # the inline filter, preset from the address: only the oracle's trials stay shown
    dom = _chromium(["--dump-dom", index.as_uri() + "#method=oracle"], tmp_path / "profile2").stdout
    rows = _Links()
    rows.feed(dom)
    assert rows.rows
    for r in rows.rows:
        hidden = "display: none" in (r.get("style") or "")
        assert hidden == (r["data-method"] != "oracle"), r
