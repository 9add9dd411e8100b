"""``FIELDS``: the field kinds by name (``dff``, ``sparsedff``, ``naf``, and the controls ``naf_idw_residual`` and
``dff_sharp``), each a :class:`~naf_bench.fields.base.FieldKind`.

Register a new kind with ``@FIELDS.register`` on a FieldKind subclass that
sets the class attribute ``name``; the registry holds one instance of each.
"""

from __future__ import annotations

from naf_bench.registry import Registry


class _KindRegistry(Registry):
    """Decorating a FieldKind subclass registers one instance of it under its ``name``."""

    def register(self, cls):
        super().register(cls())
        return cls


FIELDS = _KindRegistry("field")

# The built-in kinds register themselves on import.
from naf_bench.fields import dff as _dff  # noqa: E402,F401
from naf_bench.fields import dff_sharp as _dff_sharp  # noqa: E402,F401
from naf_bench.fields import naf as _naf  # noqa: E402,F401
from naf_bench.fields import naf_idw_residual as _naf_idw_residual  # noqa: E402,F401
from naf_bench.fields import sparsedff as _sparsedff  # noqa: E402,F401
