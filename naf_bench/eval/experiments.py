"""The paper's experiments as named rows, read from ``experiments/paper.toml``."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from naf_bench.errors import NafBenchError
from naf_bench.paths import EXPERIMENTS_FILE

TABLES = ("scene", "object", "functional")
"""The paper's three success tables."""


@dataclass(frozen=True)
class SceneRef:
    """A task and the seed of one of its scenes (written ``task:seed``)."""

    task: str
    seed: int

    @staticmethod
    def parse(text: str, where: str) -> "SceneRef":
        task, sep, seed = text.partition(":")
        if not sep or not task or not seed.lstrip("-").isdigit():
            raise NafBenchError(f"{where}: scene {text!r} is not of the form task:seed")
        return SceneRef(task, int(seed))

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
class DemoSpec:
    """A one-shot demo to synthesise: a task's scene, its target object and the parts the grasp must touch."""

    name: str
    task: str
    seed: int
    target_parts: tuple[str, ...]
    target: str | None = None
    """The object to grasp; None means the task scene's target."""


@dataclass(frozen=True)
class Experiments:
    rows: tuple[Row, ...]
    ablation: Ablation
    demos: tuple[DemoSpec, ...] = ()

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


def _field(table: dict, key: str, kind, where: str):
    if key not in table:
        raise NafBenchError(f"{where}: missing field {key!r}")
    value = table[key]
    if not isinstance(value, kind):
        raise NafBenchError(f"{where}: field {key!r} must be {getattr(kind, '__name__', kind)}, got {type(value).__name__}")
    return value


def parse_experiments(data: dict, source: str) -> Experiments:
    """Validate the experiments TOML; every problem names the file, the row and the field."""
    rows = []
    for i, raw in enumerate(_field(data, "row", list, source)):
        where = f"{source}: row {i + 1}"
        name = _field(raw, "name", str, where)
        where = f"{source}: row {name!r}"
        table = _field(raw, "table", str, where)
        if table not in TABLES:
            raise NafBenchError(f"{where}: field 'table' is {table!r}; allowed: {', '.join(TABLES)}")
        seeds = _field(raw, "seeds", list, where)
        if not seeds or not all(isinstance(s, int) for s in seeds):
            raise NafBenchError(f"{where}: field 'seeds' must be a non-empty list of integers")
        paper = _field(raw, "paper", dict, where)
        rows.append(
            Row(
                name=name,
                table=table,
                pretrain=tuple(SceneRef.parse(s, where) for s in _field(raw, "pretrain", list, where)),
                demo=_field(raw, "demo", str, where),
                test=_field(raw, "test", str, where),
                seeds=tuple(seeds),
                paper={str(k): int(v) for k, v in paper.items()},
            )
        )
    names = [r.name for r in rows]
    if len(set(names)) != len(names):
        raise NafBenchError(f"{source}: duplicate row names")
    raw = _field(data, "ablation", dict, source)
    where = f"{source}: [ablation]"
    ablation = Ablation(
        demo=_field(raw, "demo", str, where),
        evaluate=_field(raw, "evaluate", str, where),
        seeds=tuple(_field(raw, "seeds", list, where)),
        pretrain_pool=tuple(SceneRef.parse(s, where) for s in _field(raw, "pretrain_pool", list, where)),
        scene_counts=tuple(_field(raw, "scene_counts", list, where)),
    )
    if max(ablation.scene_counts) > len(ablation.pretrain_pool):
        raise NafBenchError(f"{where}: scene_counts exceed the {len(ablation.pretrain_pool)} scenes of pretrain_pool")
    demos = []
    for i, raw in enumerate(data.get("demo", [])):
        where = f"{source}: demo {i + 1}"
        name = _field(raw, "name", str, where)
        where = f"{source}: demo {name!r}"
        parts = _field(raw, "target_parts", list, where)
        if not parts or not all(isinstance(p, str) for p in parts):
            raise NafBenchError(f"{where}: field 'target_parts' must be a non-empty list of part names")
        target = raw.get("target")
        if target is not None and not isinstance(target, str):
            raise NafBenchError(f"{where}: field 'target' must be str")
        demos.append(DemoSpec(name, _field(raw, "task", str, where), _field(raw, "seed", int, where), tuple(parts), target))
    known = {d.name for d in demos}
    for r in rows:
        if demos and r.demo not in known:
            raise NafBenchError(f"{source}: row {r.name!r} uses demo {r.demo!r}, which no [[demo]] defines")
    return Experiments(tuple(rows), ablation, tuple(demos))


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
