"""Registries filled by explicit decorators (as dm_control's ``@SUITE.add``).

Every entry carries its own name: ``@BACKBONES.register`` on a class reads
the class attribute ``name``, ``METHODS.register(Method("mine", ...))`` the
object's. Registering a name twice is an error; looking up an unknown name
raises :class:`~naf_bench.errors.UnknownNameError` listing the valid names.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

from naf_bench.errors import UnknownNameError

T = TypeVar("T")


def own_name(entry: object) -> str:
    """The ``name`` an entry carries; an entry without a non-empty string name raises TypeError."""
    name = getattr(entry, "name", None)
    if not isinstance(name, str) or not name:
        raise TypeError(f"{entry!r} has no name to register under (needs a non-empty str attribute 'name', got {name!r})")
    return name


class Registry(Generic[T]):
    """A named collection of entries, one per unique name."""

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, T] = {}

    def register(self, entry: T) -> T:
        """Add ``entry`` under its own ``name`` and return it unchanged, so it also decorates a class.

        A duplicate name raises ValueError.
        """
        name = own_name(entry)
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def get(self, name: str) -> T:
        """The entry for ``name``; an unknown name lists the valid ones."""
        try:
            return self._entries[name]
        except KeyError:
            valid = ", ".join(sorted(self._entries)) or "(none)"
            raise UnknownNameError(f"unknown {self.kind} {name!r}; valid {self.kind}s: {valid}") from None

    def names(self) -> list[str]:
        """All registered names, sorted."""
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self._entries)
