"""The paper's experiments as named rows, read from ``experiments/paper.toml``."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from naf_bench.coerce import Source, coerce, read_section
from naf_bench.errors import NafBenchError
from naf_bench.optim.config import SynthesisConfig
from naf_bench.paths import EXPERIMENTS_FILE

TABLES = ("scene", "object", "functional")
"""The paper's three success tables."""


@dataclass(frozen=True)
class SceneRef:
    """A task and the seed of one of its scenes (written ``task:seed``)."""

    task: str
    seed: int

    @classmethod
    def from_text(cls, text: str) -> SceneRef:
        """``task:seed`` parsed; any other text raises ValueError."""
        task, sep, seed = text.partition(":")
        if not sep or not task or not seed.lstrip("-").isdigit():
            raise ValueError(f"scene {text!r} is not of the form task:seed")
        return cls(task, int(seed))

    def __str__(self) -> str:
        return f"{self.task}:{self.seed}"


@dataclass(frozen=True)
class Row:
    """One row of a success table: pre-training scenes, demo, test task, trial seeds, paper reference."""

    name: str
    table: str
    pretrain: tuple[SceneRef, ...]
    demo: str
    test: str
    seeds: tuple[int, ...]
    paper: dict[str, int]


@dataclass(frozen=True)
class Ablation:
    """The pre-training-scene ablation (paper Fig. 6)."""

    demo: str
    evaluate: str
    seeds: tuple[int, ...]
    pretrain_pool: tuple[SceneRef, ...]
    scene_counts: tuple[int, ...]


@dataclass(frozen=True)
class FeatureAblation:
    """The feature-quality ablation (issue 14): each synthetic-backbone flaw swept alone, in multiples of its default."""

    rows: tuple[str, ...]
    """Names of the table rows it runs (their pre-training scenes, demo and test task)."""
    methods: tuple[str, ...]
    """Methods compared (registered names)."""
    seeds: tuple[int, ...]
    """Trial seeds of every cell."""
    flaws: tuple[str, ...]
    """Flaw settings of ``features.synthetic`` swept, one at a time (the others at their defaults)."""
    levels: tuple[float, ...]
    """Multiples of each flaw's default evaluated lift-free (0 = flaw off; clipped to the setting's range)."""
    lift_levels: tuple[float, ...] = ()
    """Multiples at which full trials with the lift test run as well."""


@dataclass(frozen=True)
class Sanity:
    """The sanity experiment: perfect features, the target alone; every method should transfer every demo."""

    demos: tuple[str, ...]
    """Demos transferred (names of ``[[demo]]`` tables)."""
    test: str
    """Test task: the demos' object alone on the table."""
    pretrain: tuple[SceneRef, ...]
    """Pre-training scenes of the methods that pre-train."""
    seeds: tuple[int, ...]
    """Trial seeds of every demo."""
    methods: tuple[str, ...]
    """Methods run (registered names)."""

    def rows(self) -> list[Row]:
        """One pseudo-row a demo (table "sanity", no paper reference), as the runner takes them."""
        return [Row(f"sanity/{demo}->{self.test}", "sanity", self.pretrain, demo, self.test, self.seeds, {})
                for demo in self.demos]


@dataclass(frozen=True)
class DemoSpec:
    """A one-shot demo to synthesise: a task's scene, its target object and the parts the grasp must touch."""

    name: str
    task: str
    seed: int
    target_parts: tuple[str, ...]
    target: str | None = None
    """The object to grasp; None means the task scene's target."""
    synthesis: dict[str, float] = dataclasses.field(default_factory=dict)
    """This demo's synthesis settings that differ from ``synthesis.*`` (field name -> value), e.g. its palm-tilt
    limit; ``make-demos --set synthesis.FIELD=...`` wins over the same field here."""


@dataclass(frozen=True)
class Experiments:
    rows: tuple[Row, ...]
    ablation: Ablation
    demos: tuple[DemoSpec, ...] = ()
    feature_ablation: FeatureAblation | None = None
    generalisation_seeds: tuple[int, ...] = ()
    """Held-out trial seeds, the same for every row (``[generalisation]``): chosen once, never tuned on."""
    sanity: Sanity | None = None
    """The sanity experiment (``[sanity]``), if the file has one."""

    def demo(self, name: str) -> DemoSpec:
        for d in self.demos:
            if d.name == name:
                return d
        raise NafBenchError(f"unknown demo {name!r}; valid demos: {', '.join(d.name for d in self.demos)}")

    def row(self, name: str) -> Row:
        for r in self.rows:
            if r.name == name:
                return r
        raise NafBenchError(f"unknown experiment row {name!r}; valid rows: {', '.join(r.name for r in self.rows)}")

    def rows_for_test(self, test_task: str) -> list[Row]:
        return [r for r in self.rows if r.test == test_task]


@dataclass(frozen=True)
class _ExperimentsFile:
    """The top level of the experiments file: ``[[row]]`` and ``[[demo]]`` tables, one ``[ablation]``, an optional
    ``[feature_ablation]``."""

    row: tuple[dict, ...]
    ablation: dict
    demo: tuple[dict, ...] = ()
    feature_ablation: dict | None = None
    generalisation: dict | None = None
    sanity: dict | None = None


@dataclass(frozen=True)
class _Generalisation:
    """``[generalisation]``: the held-out seed set."""

    seeds: tuple[int, ...]
    """Trial seeds run on every row for the generalisation table; disjoint from every row's own seeds."""


def _source(where: str) -> Source:
    return Source(lambda field: f"{where}: field {field!r}")


def _named_section(cls, table: dict, where: str, index: int):
    """A ``cls`` from one ``[[row]]`` or ``[[demo]]`` table; errors name it "row 'x'" once its name is read."""
    numbered = _source(f"{where} {index + 1}")
    if "name" not in table:
        raise numbered.error("name", "missing (required)")
    name = coerce(table["name"], str, "name", numbered)
    return read_section(cls, table, "", _source(f"{where} {name!r}"))


def parse_experiments(data: dict, source: str) -> Experiments:
    """Validate the experiments TOML; every problem names the file, the row and the field."""
    doc = read_section(_ExperimentsFile, data, "", _source(source))
    rows = tuple(_named_section(Row, raw, f"{source}: row", i) for i, raw in enumerate(doc.row))
    for r in rows:
        where = f"{source}: row {r.name!r}"
        if r.table not in TABLES:
            raise NafBenchError(f"{where}: field 'table' is {r.table!r}; allowed: {', '.join(TABLES)}")
        if not r.seeds:
            raise _source(where).error("seeds", "needs at least one seed")
    names = [r.name for r in rows]
    if len(set(names)) != len(names):
        raise NafBenchError(f"{source}: duplicate row names")
    where = f"{source}: [ablation]"
    ablation = read_section(Ablation, doc.ablation, "", _source(where))
    if not ablation.scene_counts:
        raise _source(where).error("scene_counts", "needs at least one count")
    if max(ablation.scene_counts) > len(ablation.pretrain_pool):
        raise NafBenchError(f"{where}: scene_counts exceed the {len(ablation.pretrain_pool)} scenes of pretrain_pool")
    demos = tuple(_named_section(DemoSpec, raw, f"{source}: demo", i) for i, raw in enumerate(doc.demo))
    settable = [f.name for f in dataclasses.fields(SynthesisConfig)]
    for d in demos:
        if not d.target_parts:
            raise _source(f"{source}: demo {d.name!r}").error("target_parts", "needs at least one part")
        unknown = [k for k in d.synthesis if k not in settable]
        if unknown:
            raise _source(f"{source}: demo {d.name!r}").error(
                "synthesis", f"unknown setting {', '.join(map(repr, unknown))}; allowed: {', '.join(settable)}")
    known = {d.name for d in demos}
    for r in rows:
        if demos and r.demo not in known:
            raise NafBenchError(f"{source}: row {r.name!r} uses demo {r.demo!r}, which no [[demo]] defines")
    feature_ablation = None
    if doc.feature_ablation is not None:
        feature_ablation = _feature_ablation(doc.feature_ablation, set(names), f"{source}: [feature_ablation]")
    generalisation: tuple[int, ...] = ()
    if doc.generalisation is not None:
        where = f"{source}: [generalisation]"
        generalisation = read_section(_Generalisation, doc.generalisation, "", _source(where)).seeds
        if not generalisation:
            raise _source(where).error("seeds", "needs at least one seed")
        used = sorted(set(generalisation) & {s for r in rows for s in r.seeds})
        if used:  # held out means never run as a table seed (so never looked at while tuning)
            raise _source(where).error("seeds", f"{used} are also table seeds; held-out seeds must be new")
    sanity = None
    if doc.sanity is not None:
        where = f"{source}: [sanity]"
        sanity = read_section(Sanity, doc.sanity, "", _source(where))
        for name in ("demos", "seeds", "methods"):
            if not getattr(sanity, name):
                raise _source(where).error(name, "needs at least one entry")
        unknown = [d for d in sanity.demos if demos and d not in known]
        if unknown:
            raise _source(where).error("demos", f"{', '.join(map(repr, unknown))} defined by no [[demo]]")
    return Experiments(rows, ablation, demos, feature_ablation, generalisation, sanity)


def _feature_ablation(table: dict, row_names: set[str], where: str) -> FeatureAblation:
    """The ``[feature_ablation]`` section, its rows checked against the file's rows (flaw and method names are checked
    where they are known, :mod:`naf_bench.eval.feature_ablation`)."""
    fa = read_section(FeatureAblation, table, "", _source(where))
    for name in ("rows", "methods", "seeds", "flaws", "levels"):
        if not getattr(fa, name):
            raise _source(where).error(name, "needs at least one entry")
    for r in fa.rows:
        if r not in row_names:
            raise _source(where).error("rows", f"{r!r} is no [[row]] of the file")
    for name in ("levels", "lift_levels"):
        if any(v < 0 for v in getattr(fa, name)):
            raise _source(where).error(name, "multiples of a default must not be negative")
    return fa


def load_experiments(path: Path | None = None) -> Experiments:
    """Read and validate the experiments file (default ``experiments/paper.toml``)."""
    path = Path(path) if path is not None else EXPERIMENTS_FILE
    return _load_cached(str(path.resolve()))


@lru_cache(maxsize=8)
def _load_cached(path: str) -> Experiments:
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise NafBenchError(f"cannot read experiments file {path!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise NafBenchError(f"experiments file {path!r} is not valid TOML: {exc}") from None
    return parse_experiments(data, path)


def select_row(experiments: Experiments, test_task: str, demo: str | None = None) -> Row:
    """The first row testing ``test_task`` (with ``demo``, if given); bad names list what is allowed."""
    rows = experiments.rows_for_test(test_task)
    if not rows:
        tested = sorted({r.test for r in experiments.rows})
        raise NafBenchError(f"task {test_task!r} is the test task of no table row; test tasks: {', '.join(tested)}")
    if demo is not None:
        experiments.demo(demo)
        rows = [r for r in rows if r.demo == demo]
        if not rows:
            demos = sorted({r.demo for r in experiments.rows_for_test(test_task)})
            raise NafBenchError(f"no row tests {test_task!r} with demo {demo!r}; its demos: {', '.join(demos)}")
    return rows[0]


def trial_seeds(row: Row, first: int | None = None, count: int | None = None) -> list[int]:
    """The row's own seeds, or ``count`` consecutive seeds from ``first`` (each defaulting to the row's)."""
    if count is not None and count < 1:
        raise NafBenchError(f"--trials must be at least 1, got {count}")
    if first is None and count is None:
        return list(row.seeds)
    start = row.seeds[0] if first is None else first
    return list(range(start, start + (len(row.seeds) if count is None else count)))
