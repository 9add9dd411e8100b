"""``FIELDS``: the field kinds by name (``dff``, ``sparsedff``, ``naf``), each a :class:`~naf_bench.fields.base.FieldKind`.

Register a new kind with ``@FIELDS.register("name")`` on a FieldKind subclass;
the registry holds one instance of each.
"""

from __future__ import annotations

from naf_bench.registry import Registry


class _KindRegistry(Registry):
    def register(self, name: str):
        def decorate(cls):
            self.add(name, cls())
            return cls

        return decorate


FIELDS = _KindRegistry("field")

# The built-in kinds register themselves on import.
from naf_bench.fields import dff as _dff  # noqa: E402,F401
from naf_bench.fields import naf as _naf  # noqa: E402,F401
from naf_bench.fields import sparsedff as _sparsedff  # noqa: E402,F401
