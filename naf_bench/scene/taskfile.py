"""Task files: the TOML format of ``tasks/*.toml`` (tasks/README.md), parsed and validated into :class:`SceneTask`.

Every problem raises :class:`~naf_bench.errors.NafBenchError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from pathlib import Path

import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.objects.generator import CATEGORIES
from naf_bench.objects.library import instances_of, part_labels_of
from naf_bench.paths import TASKS_DIR
from naf_bench.scene.placement import (
    LAYOUTS,
    PLACEMENTS,
    InContextPlacement,
    SceneTask,
    SinglePlacement,
    SupportPlacement,
)


def _fail(path: Path, where: str, message: str) -> NafBenchError:
    return NafBenchError(f"task file {path}: field {where!r}: {message}")


def _coerce(value, kind, path: Path, where: str):
    """``value`` from TOML as the annotated ``kind`` (float, int, str, tuple[...]), or a NafBenchError naming the field."""
    origin = typing.get_origin(kind)
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, list):
            raise _fail(path, where, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], path, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _fail(path, where, f"expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, path, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise _fail(path, where, f"expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, where, f"expected an integer, got {value!r}")
        return int(value)
    if kind is str:
        if not isinstance(value, str):
            raise _fail(path, where, f"expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported field type {kind}")  # a bug in this module, not in the file


def _section(cls, table, path: Path, section: str):
    """A dataclass of type ``cls`` from a TOML table; unknown keys and bad values name the field."""
    if not isinstance(table, dict):
        raise _fail(path, section, "expected a table")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            raise _fail(path, f"{section}.{key}", f"unknown field; allowed: {', '.join(names)}")
    return cls(**{k: _coerce(v, hints[k], path, f"{section}.{k}") for k, v in table.items()})


def _check_range(path, where, pair, low=0.0):
    if pair[0] < low or pair[1] < pair[0]:
        raise _fail(path, where, f"expected [min, max] with {low} <= min <= max, got {list(pair)}")


def _check_placement(path: Path, p) -> None:
    sec = "randomisation"
    if getattr(p, "yaw_range_deg", 0.0) < 0 or getattr(p, "yaw_range_deg", 0.0) > 180:
        raise _fail(path, f"{sec}.yaw_range_deg", f"expected 0..180 degrees, got {p.yaw_range_deg}")
    if not 0 <= p.position_jitter_m <= 0.15:
        raise _fail(path, f"{sec}.position_jitter_m", f"expected 0..0.15 m, got {p.position_jitter_m}")
    if isinstance(p, SupportPlacement):
        if min(p.support_size_m) <= 0.02 or max(p.support_size_m) > 0.6:
            raise _fail(path, f"{sec}.support_size_m", f"expected extents in (0.02, 0.6] m, got {list(p.support_size_m)}")
        _check_range(path, f"{sec}.handle_overhang_m", p.handle_overhang_m)
    if isinstance(p, InContextPlacement):
        if p.target_orientation not in ("so3", "yaw"):
            raise _fail(path, f"{sec}.target_orientation", f"expected 'so3' or 'yaw', got {p.target_orientation!r}")
        for cat in p.distractor_categories:
            if cat not in CATEGORIES or CATEGORIES.get(cat).kind != "distractor":
                valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind == "distractor"]
                raise _fail(path, f"{sec}.distractor_categories", f"{cat!r} is not a distractor; valid: {', '.join(valid)}")
        if not p.distractor_categories:
            raise _fail(path, f"{sec}.distractor_categories", "needs at least one category")
        if p.distractor_count[0] < 0 or p.distractor_count[1] < p.distractor_count[0] or p.distractor_count[1] > 10:
            raise _fail(path, f"{sec}.distractor_count", f"expected [min, max] with 0 <= min <= max <= 10, got {list(p.distractor_count)}")
        _check_range(path, f"{sec}.distractor_distance_m", p.distractor_distance_m, low=0.0)
        _check_range(path, f"{sec}.drop_height_m", p.drop_height_m, low=0.0)
        if not 0 <= p.min_exposed_fraction <= 1:
            raise _fail(path, f"{sec}.min_exposed_fraction", f"expected 0..1, got {p.min_exposed_fraction}")
        if p.max_attempts < 1:
            raise _fail(path, f"{sec}.max_attempts", f"expected >= 1, got {p.max_attempts}")


TOP_LEVEL_KEYS = ("description", "layout", "settle_time_s", "target", "randomisation", "success")


def _describe_randomisation(layout: str, p) -> str:
    if isinstance(p, SinglePlacement):
        return (f"Yaw uniform in {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg; x, y uniform within "
                f"+- {p.position_jitter_m * 100:g} cm of the table centre; dropped 2 mm and settled.")
    if isinstance(p, SupportPlacement):
        return (f"Tool on a fixed {p.support_size_m[0] * 100:g} x {p.support_size_m[1] * 100:g} x {p.support_size_m[2] * 100:g} cm box; "
                f"yaw {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg (0 = handle to -x); handle overhanging the box's -x edge by "
                f"{p.handle_overhang_m[0] * 100:g}-{p.handle_overhang_m[1] * 100:g} cm (COM >= {p.com_margin_m * 100:g} cm inside); "
                f"y within +- {p.position_jitter_m * 100:g} cm.")
    orient = "uniform on SO(3)" if p.target_orientation == "so3" else f"yaw {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg"
    return (f"Target within +- {p.position_jitter_m * 100:g} cm of the centre, orientation {orient}; "
            f"{p.distractor_count[0]}-{p.distractor_count[1]} distractors ({', '.join(p.distractor_categories)}) "
            f"{p.distractor_distance_m[0] * 100:g}-{p.distractor_distance_m[1] * 100:g} cm away, uniform on SO(3); all dropped "
            f"from {p.drop_height_m[0] * 100:g}-{p.drop_height_m[1] * 100:g} cm and settled; redrawn unless >= "
            f"{p.min_exposed_fraction * 100:g}% of each grasp part is visible from above or the arm's side.")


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
    for key in doc:
        if key not in TOP_LEVEL_KEYS:
            raise _fail(path, key, f"unknown field; allowed: {', '.join(TOP_LEVEL_KEYS)}")
    for key in ("description", "layout", "target", "success"):
        if key not in doc:
            raise _fail(path, key, "missing (required)")
    description = _coerce(doc["description"], str, path, "description")
    layout = _coerce(doc["layout"], str, path, "layout")
    if layout not in LAYOUTS:
        raise _fail(path, "layout", f"expected one of {', '.join(LAYOUTS)}, got {layout!r}")
    settle = _coerce(doc.get("settle_time_s", 1.5), float, path, "settle_time_s")
    if not 0.2 <= settle <= 2.0:
        raise _fail(path, "settle_time_s", f"expected 0.2..2.0 s, got {settle}")

    target = doc["target"]
    if not isinstance(target, dict):
        raise _fail(path, "target", "expected a table")
    for key in target:
        if key not in ("category", "instances"):
            raise _fail(path, f"target.{key}", "unknown field; allowed: category, instances")
    if "category" not in target:
        raise _fail(path, "target.category", "missing (required)")
    category = _coerce(target["category"], str, path, "target.category")
    if category not in CATEGORIES or CATEGORIES.get(category).kind == "distractor":
        valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind != "distractor"]
        raise _fail(path, "target.category", f"unknown target category {category!r}; valid: {', '.join(valid)}")
    instances = _coerce(target.get("instances", [0]), tuple[int, ...], path, "target.instances")
    available = instances_of(category)
    if not instances or any(i not in available for i in instances):
        raise _fail(path, "target.instances", f"expected a non-empty list from {available}, got {list(instances)}")
    if layout == "on_support" and CATEGORIES.get(category).kind != "tool":
        raise _fail(path, "layout", f"'on_support' is for tools; {category!r} is a {CATEGORIES.get(category).kind}")

    placement = _section(PLACEMENTS[layout], doc.get("randomisation", {}), path, "randomisation")

    success = doc["success"]
    if not isinstance(success, dict):
        raise _fail(path, "success", "expected a table")
    for key in success:
        if key not in ("target_parts", "description"):
            raise _fail(path, f"success.{key}", "unknown field; allowed: target_parts, description")
    if "target_parts" not in success:
        raise _fail(path, "success.target_parts", "missing (required)")
    parts = _coerce(success["target_parts"], tuple[str, ...], path, "success.target_parts")
    if not parts:
        raise _fail(path, "success.target_parts", "needs at least one part")
    for inst in instances:
        have = part_labels_of(category, inst)
        for label in parts:
            if label not in have:
                raise _fail(path, "success.target_parts", f"{category} instance {inst} has no part {label!r}; its parts: {', '.join(have)}")
    _check_placement(path, placement)
    success_text = _coerce(success.get("description", ""), str, path, "success.description") or (
        f"Lift test (DESIGN.md section 4): the {category} lifted and held, and most hand contact on the demo's part "
        f"(one of: {', '.join(parts)}).")
    return SceneTask(
        name=path.stem,
        description=description,
        randomisation=_describe_randomisation(layout, placement),
        success=success_text,
        target_parts=parts,
        layout=layout,
        target_category=category,
        instances=instances,
        placement=placement,
        settle_time_s=settle,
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
        registry.add(task.name, task)
