"""Task files: the TOML format of ``tasks/*.toml`` (tasks/README.md), parsed and validated into :class:`SceneTask`.

Every problem raises :class:`~naf_bench.errors.NafBenchError` naming the file and the field.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from naf_bench.coerce import Source, read_section
from naf_bench.errors import NafBenchError
from naf_bench.objects.generator import CATEGORIES
from naf_bench.objects.library import instances_of, part_labels_of
from naf_bench.paths import TASKS_DIR
from naf_bench.scene.placement import (
    LAYOUTS,
    ORIENTATIONS,
    PLACEMENTS,
    InContextPlacement,
    SceneTask,
    SinglePlacement,
    SupportPlacement,
)


def _source(path: Path) -> Source:
    return Source(lambda where: f"task file {path}: field {where!r}")


def _fail(path: Path, where: str, message: str) -> NafBenchError:
    return _source(path).error(where, message)


@dataclass(frozen=True)
class _Target:
    """``[target]``: the object to grasp."""

    category: str
    instances: tuple[int, ...] = (0,)


@dataclass(frozen=True)
class _Success:
    """``[success]``: the parts the grasp must touch."""

    target_parts: tuple[str, ...]
    description: str = ""


@dataclass(frozen=True)
class _TaskDocument:
    """The top level of a task file; ``randomisation`` is read by its layout's placement class."""

    description: str
    layout: str
    target: _Target
    success: _Success
    settle_time_s: float = 1.5
    randomisation: dict = field(default_factory=dict)


def _check_within(path: Path, where: str, value: float, low: float, high: float, unit: str = "") -> None:
    if not low <= value <= high:
        raise _fail(path, where, f"expected {low}..{high}{unit}, got {value}")


def _check_range(path: Path, where: str, pair, low: float = 0.0, high: float | None = None) -> None:
    """``pair`` is [min, max] with low <= min <= max (<= high)."""
    if pair[0] < low or pair[1] < pair[0] or (high is not None and pair[1] > high):
        bound = "" if high is None else f" <= {high}"
        raise _fail(path, where, f"expected [min, max] with {low} <= min <= max{bound}, got {list(pair)}")


def _check_placement(path: Path, p) -> None:
    sec = "randomisation"
    _check_within(path, f"{sec}.yaw_range_deg", p.yaw_range_deg, 0, 180, " degrees")
    _check_within(path, f"{sec}.position_jitter_m", p.position_jitter_m, 0, 0.15, " m")
    if isinstance(p, SupportPlacement):
        if min(p.support_size_m) <= 0.02 or max(p.support_size_m) > 0.6:
            raise _fail(path, f"{sec}.support_size_m", f"expected extents in (0.02, 0.6] m, got {list(p.support_size_m)}")
        _check_range(path, f"{sec}.handle_overhang_m", p.handle_overhang_m)
    if isinstance(p, InContextPlacement):
        for name in ("target_orientation", "distractor_orientation"):
            if getattr(p, name) not in ORIENTATIONS:
                expected = " or ".join(repr(o) for o in ORIENTATIONS)
                raise _fail(path, f"{sec}.{name}", f"expected {expected}, got {getattr(p, name)!r}")
        for cat in p.distractor_categories:
            if cat not in CATEGORIES or CATEGORIES.get(cat).kind != "distractor":
                valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind == "distractor"]
                raise _fail(path, f"{sec}.distractor_categories", f"{cat!r} is not a distractor; valid: {', '.join(valid)}")
        if not p.distractor_categories:
            raise _fail(path, f"{sec}.distractor_categories", "needs at least one category")
        _check_range(path, f"{sec}.distractor_count", p.distractor_count, low=0, high=10)
        _check_range(path, f"{sec}.distractor_distance_m", p.distractor_distance_m)
        _check_range(path, f"{sec}.drop_height_m", p.drop_height_m)
        _check_within(path, f"{sec}.min_exposed_fraction", p.min_exposed_fraction, 0, 1)
        _check_within(path, f"{sec}.target_clearance_m", p.target_clearance_m, 0, 0.2)
        _check_within(path, f"{sec}.arm_side_clear_deg", p.arm_side_clear_deg, 0, 150)
        _check_within(path, f"{sec}.hand_clearance_m", p.hand_clearance_m, 0, 0.3)
        if p.max_attempts < 1:
            raise _fail(path, f"{sec}.max_attempts", f"expected >= 1, got {p.max_attempts}")


def _describe_randomisation(layout: str, p) -> str:
    if isinstance(p, SinglePlacement):
        return (f"Yaw uniform in {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg; x, y uniform within "
                f"+- {p.position_jitter_m * 100:g} cm of the table centre; dropped 2 mm and settled.")
    if isinstance(p, SupportPlacement):
        return (f"Tool on a fixed {p.support_size_m[0] * 100:g} x {p.support_size_m[1] * 100:g} x {p.support_size_m[2] * 100:g} cm box; "
                f"yaw {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg (0 = handle to -x); handle overhanging the box's -x edge by "
                f"{p.handle_overhang_m[0] * 100:g}-{p.handle_overhang_m[1] * 100:g} cm (COM >= {p.com_margin_m * 100:g} cm inside); "
                f"y within +- {p.position_jitter_m * 100:g} cm.")

    def orientation(kind: str, heading: str) -> str:
        return "upright (object frame z up), " + heading if kind == "upright" else "toppled (uniform on SO(3))"

    target = orientation(p.target_orientation, f"heading {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg")
    distractors = orientation(p.distractor_orientation, "any heading")
    return (f"Target within +- {p.position_jitter_m * 100:g} cm of the centre, {target}; "
            f"{p.distractor_count[0]}-{p.distractor_count[1]} distractors ({', '.join(p.distractor_categories)}) "
            f"{p.distractor_distance_m[0] * 100:g}-{p.distractor_distance_m[1] * 100:g} cm away, {distractors}, footprints "
            f"not overlapping and >= {p.target_clearance_m * 100:g} cm from the target's"
            + (f", none within {p.arm_side_clear_deg:g} deg of the arm's side (-x)" if p.arm_side_clear_deg else "")
            + (f", none within {p.hand_clearance_m * 100:g} cm of the hand and forearm of {', '.join(p.clear_of_demo_grasps)} "
               "(the demo grasp moved with the target)" if p.clear_of_demo_grasps else "")
            + f"; all released {p.drop_height_m[0] * 100:g}-{p.drop_height_m[1] * 100:g} cm above the table and "
            f"settled; redrawn unless >= {p.min_exposed_fraction * 100:g}% of each grasp part is visible from above or the "
            f"arm's side.")


def load_task_file(path: str | Path) -> SceneTask:
    """Parse and validate one task file; any problem raises :class:`NafBenchError` naming the file and field."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as exc:
        raise NafBenchError(f"task file {path}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise NafBenchError(f"task file {path}: not valid TOML ({exc})") from None
    source = _source(path)
    doc = read_section(_TaskDocument, doc, "", source)
    layout, target, success = doc.layout, doc.target, doc.success
    if layout not in LAYOUTS:
        raise _fail(path, "layout", f"expected one of {', '.join(LAYOUTS)}, got {layout!r}")
    _check_within(path, "settle_time_s", doc.settle_time_s, 0.2, 2.0, " s")

    category = target.category
    if category not in CATEGORIES or CATEGORIES.get(category).kind == "distractor":
        valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind != "distractor"]
        raise _fail(path, "target.category", f"unknown target category {category!r}; valid: {', '.join(valid)}")
    instances = target.instances
    available = instances_of(category)
    if not instances or any(i not in available for i in instances):
        raise _fail(path, "target.instances", f"expected a non-empty list from {available}, got {list(instances)}")
    if layout == "on_support" and CATEGORIES.get(category).kind != "tool":
        raise _fail(path, "layout", f"'on_support' is for tools; {category!r} is a {CATEGORIES.get(category).kind}")

    placement = read_section(PLACEMENTS[layout], doc.randomisation, "randomisation", source)

    parts = success.target_parts
    if not parts:
        raise _fail(path, "success.target_parts", "needs at least one part")
    for inst in instances:
        have = part_labels_of(category, inst)
        for label in parts:
            if label not in have:
                raise _fail(path, "success.target_parts", f"{category} instance {inst} has no part {label!r}; its parts: {', '.join(have)}")
    _check_placement(path, placement)
    success_text = success.description or (
        f"Lift test (DESIGN.md section 4): the {category} lifted and held, and most hand contact on the demo's part "
        f"(one of: {', '.join(parts)}).")
    return SceneTask(
        name=path.stem,
        description=doc.description,
        randomisation=_describe_randomisation(layout, placement),
        success=success_text,
        target_parts=parts,
        layout=layout,
        target_category=category,
        instances=instances,
        placement=placement,
        settle_time_s=doc.settle_time_s,
        max_attempts=placement.max_attempts if isinstance(placement, InContextPlacement) else 10,
        source=str(path),
    )


def load_task_folder(folder: str | Path) -> list[SceneTask]:
    """Every ``*.toml`` of ``folder`` (sorted), parsed; task names are the file stems."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NafBenchError(f"task folder {folder} does not exist")
    return [load_task_file(p) for p in sorted(folder.glob("*.toml"))]


def register_package_tasks(registry) -> None:
    """Register the package's own task files into ``registry`` (called by TASKS on first use)."""
    for task in load_task_folder(TASKS_DIR):
        registry.register(task)
