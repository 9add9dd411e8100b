"""User plugin modules: imported by name so that they can register methods, backbones, fields or tasks.

``naf-bench run --plugin my_module --method mine`` imports ``my_module`` in
the main process and in every worker process (workers are spawned, so they
import nothing of the parent's on their own).
"""

from __future__ import annotations

import importlib
from typing import Iterable

from naf_bench.errors import NafBenchError


def load_plugins(names: Iterable[str]) -> None:
    """Import each module of ``names`` (importing one twice does nothing); a module that cannot be imported is a
    :class:`~naf_bench.errors.NafBenchError` naming it."""
    for name in names or ():
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise NafBenchError(f"cannot import plugin module {name!r}: {exc} (is its folder on PYTHONPATH?)") from exc
        except Exception as exc:  # the plugin's own code failed while it was imported
            raise NafBenchError(f"cannot import plugin module {name!r}: it raised {type(exc).__name__}: {exc}") from exc
