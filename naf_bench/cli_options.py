"""The options the trial-running commands share, built from :class:`naf_bench.eval.options.RunOptions`.

:func:`run_options` gives a command some of the dataclass's fields as command-line options, with
their defaults and help taken from the dataclass (one source of defaults), and calls it with the
checked ``RunOptions``. Used by :mod:`naf_bench.cli` only.
"""

from __future__ import annotations

import functools
import inspect
from typing import List, Optional

import typer

from naf_bench.eval.options import RunOptions

_RUN_OPTION_FLAGS = {"backbone": "--backbone", "device": "--device", "workers": "--workers", "threads": "--threads",
                     "executor": "--executor", "ray_address": "--ray-address", "plugins": "--plugin", "overrides": "--set"}
"""The flag of each :class:`RunOptions` field (repeatable for the tuple fields)."""


def run_options(*names: str):
    """Decorator: give a command the :class:`RunOptions` fields ``names`` as options (defaults and help from the
    dataclass) and call it with ``options=RunOptions(...)`` after :meth:`RunOptions.apply`."""
    from naf_bench.config import field_docs

    docs, defaults = field_docs(RunOptions), RunOptions()

    def decorate(command):
        signature = inspect.signature(command)
        own = [p for p in signature.parameters.values() if p.name != "options"]
        added = []
        for name in names:
            default = getattr(defaults, name)
            if isinstance(default, tuple):
                annotation, default = Optional[List[str]], None
            else:
                annotation = Optional[str] if default is None else type(default)
            added.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=annotation,
                                           default=typer.Option(default, _RUN_OPTION_FLAGS[name], help=docs[name].replace("``", "`"))))

        @functools.wraps(command)
        def wrapper(**kwargs):
            values = {name: kwargs.pop(name) for name in names}
            for name in ("plugins", "overrides"):
                if name in values:
                    values[name] = tuple(values[name] or ())
            options = RunOptions(**values)
            options.apply()
            return command(options=options, **kwargs)

        wrapper.__signature__ = signature.replace(parameters=own + added)
        return wrapper

    return decorate
