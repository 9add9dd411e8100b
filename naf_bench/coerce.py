"""Values read from TOML or from command-line text, converted to the types their dataclass fields annotate.

One routine for every reader (``--set``, task files, the experiments file);
a reader only says, through a :class:`Source`, how its errors name the
source and the field. Supported annotations: ``bool``, ``int``, ``float``
(finite), ``str``, ``tuple[X, ...]``, ``tuple[X, Y]``, ``dict``,
``dict[str, X]``, ``X | None``, classes with a ``from_text(text)``
classmethod that raises ValueError naming the problem, and other dataclasses
(tables, read by :func:`read_section`).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass

from naf_bench.errors import NafBenchError

_EXPECTED = {bool: "a boolean (true or false)", int: "an integer", float: "a number", str: "a string"}
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


@dataclass(frozen=True)
class Source:
    """Where values come from, as its error messages name it."""

    where: Callable[[str], str]
    """A field's dotted path -> its name in errors, e.g. "task file t.toml: field 'target.category'"."""
    text: bool = False
    """Values are command-line text to parse ("3", "true", "a,b" for a tuple), not typed TOML values."""

    def error(self, field: str, problem: str) -> NafBenchError:
        """An error naming this source and ``field``."""
        return NafBenchError(f"{self.where(field)}: {problem}")


def coerce(value: object, kind: object, field: str, source: Source) -> object:
    """``value`` as the annotated type ``kind``; a mismatch raises NafBenchError naming ``source`` and ``field``.

    An annotation this module does not support raises TypeError (a bug in the caller, not in the input).
    """
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if len(options) != 1 or len(args) != 2:
            raise TypeError(f"unsupported field type {kind} (only X | None)")
        (inner,) = options
        if value is None or (source.text and inner is not str and str(value).strip().lower() == "none"):
            return None
        return coerce(value, inner, field, source)
    if kind is tuple or origin is tuple:
        return _tuple(value, args, field, source)
    if kind is dict or origin is dict:
        return _table(value, args, field, source)
    if isinstance(kind, type) and hasattr(kind, "from_text"):
        if not isinstance(value, str):
            raise source.error(field, f"expected a string, got {value!r}")
        try:
            return kind.from_text(value)
        except ValueError as exc:
            raise source.error(field, str(exc)) from None
    if dataclasses.is_dataclass(kind):
        return read_section(kind, value, field, source)
    if kind in _EXPECTED:
        return _scalar(value, kind, field, source)
    raise TypeError(f"unsupported field type {kind}")


def read_section(cls: type, table: object, section: str, source: Source):
    """A ``cls`` dataclass from a table; unknown or missing fields and mistyped values raise NafBenchError naming the field.

    ``section`` is the table's dotted path ("" for the top level); fields without a default are required.
    """
    if not isinstance(table, dict):
        raise source.error(section, f"expected a table, got {table!r}")
    fields = [f for f in dataclasses.fields(cls) if f.init]
    names = [f.name for f in fields]

    def path(key: str) -> str:
        return f"{section}.{key}" if section else key

    for key in table:
        if key not in names:
            raise source.error(path(key), f"unknown field; allowed: {', '.join(names)}")
    for f in fields:
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.name not in table:
            raise source.error(path(f.name), "missing (required)")
    hints = typing.get_type_hints(cls)
    return cls(**{key: coerce(value, hints[key], path(key), source) for key, value in table.items()})


def _scalar(value: object, kind: type, field: str, source: Source) -> object:
    parsed = _parse_text(value, kind) if source.text and isinstance(value, str) else value
    if kind is bool:
        ok = isinstance(parsed, bool)
    elif kind is int:
        ok = isinstance(parsed, int) and not isinstance(parsed, bool)
    elif kind is float:
        ok = isinstance(parsed, (int, float)) and not isinstance(parsed, bool) and math.isfinite(parsed)
    else:
        ok = isinstance(parsed, str)
    if not ok:
        raise source.error(field, f"expected {_EXPECTED[kind]}, got {value!r}")
    return kind(parsed)


def _parse_text(text: str, kind: type) -> object:
    """Command-line text as a ``kind`` value, or the text unchanged where it is not one."""
    low = text.strip().lower()
    if kind is bool:
        return True if low in _TRUE else False if low in _FALSE else text
    try:
        return int(text) if kind is int else float(text) if kind is float else text
    except ValueError:
        return text


def _tuple(value: object, args: tuple, field: str, source: Source) -> tuple:
    if source.text and isinstance(value, str):
        value = [item.strip() for item in value.split(",")] if value.strip() else []
    if not isinstance(value, (list, tuple)):
        raise source.error(field, f"expected a list, got {value!r}")
    if not args:
        return tuple(value)
    if len(args) == 2 and args[1] is Ellipsis:
        kinds = [args[0]] * len(value)
    elif len(value) != len(args):
        raise source.error(field, f"expected {len(args)} values, got {len(value)}")
    else:
        kinds = list(args)
    return tuple(coerce(v, k, f"{field}[{i}]", source) for i, (v, k) in enumerate(zip(value, kinds)))


def _table(value: object, args: tuple, field: str, source: Source) -> dict:
    if not isinstance(value, dict):
        raise source.error(field, f"expected a table, got {value!r}")
    if not args:
        return dict(value)
    if args[0] is not str:
        raise TypeError(f"unsupported table key type {args[0]} (only str)")
    return {key: coerce(v, args[1], f"{field}.{key}", source) for key, v in value.items()}
