"""The registry of object categories and the seeded shape variation every generator draws from."""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from naf_bench.objects.build import Blueprint
from naf_bench.registry import Registry


class Variation:
    """Shape parameters of one instance: nominal values for instance 0, seeded perturbations otherwise.

    ``v("leg_length", 0.11, 0.1)`` returns 0.11 for instance 0 and a value
    uniform in 0.11 x [0.9, 1.1] for the others; every drawn value is recorded
    in :attr:`params`. The stream of instance ``k`` of ``category`` is seeded
    by (crc32(category), k), so a category's instances never depend on others.
    """

    def __init__(self, category: str, instance: int):
        if instance < 0:
            raise ValueError(f"instance must be >= 0, got {instance}")
        self.rng = None if instance == 0 else np.random.default_rng([zlib.crc32(category.encode()), instance])
        self.params: dict[str, float] = {}

    def __call__(self, name: str, nominal: float, rel: float = 0.1) -> float:
        value = nominal if self.rng is None else nominal * (1.0 + rel * (2.0 * self.rng.random() - 1.0))
        self.params[name] = float(value)
        return float(value)


@dataclass(frozen=True)
class Category:
    """An object category: how to build instance ``k`` and how many instances the library holds."""

    name: str
    kind: str
    """"animal", "tool" or "distractor"."""
    instances: int
    """Instances generated into assets/objects/ (instance 0 is the nominal shape)."""
    build: Callable[[Variation], Blueprint]
    description: str

    def blueprint(self, instance: int) -> Blueprint:
        return self.build(Variation(self.name, instance))


CATEGORIES: Registry[Category] = Registry("object category")


def category(*, kind: str, instances: int):
    """Decorator registering a generator ``build(v: Variation) -> Blueprint`` as the category named ``build.__name__``.

    ``@category(kind="animal", instances=4)`` on ``def monkey(v)`` registers "monkey".
    """

    def decorate(build: Callable[[Variation], Blueprint]) -> Callable[[Variation], Blueprint]:
        name = build.__name__
        doc = (build.__doc__ or name).strip().splitlines()[0]
        CATEGORIES.register(Category(name, kind, instances, build, doc))
        return build

    return decorate
