"""Keyword checks: a misspelt keyword is a ValueError naming the nearest one."""

from __future__ import annotations

import difflib
import inspect
from typing import Any, Callable, Iterable, Mapping


def names_of(function: Callable[..., Any], leave_out: Iterable[str] = ()) -> list:
    """The keyword names of ``function`` (a Python or a Rust function with a
    text signature), without ``leave_out``."""
    skip = set(leave_out)
    return [
        p.name
        for p in inspect.signature(function).parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.name not in skip
    ]


def check(where: str, given: Mapping[str, Any], known: Iterable[str]) -> None:
    """Raises ValueError for the first key of ``given`` not in ``known``:
    ``where: unknown keyword 'horizn'; did you mean 'horizon'?``."""
    known = list(known)
    for key in given:
        if key in known:
            continue
        near = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
        hint = f"; did you mean {near[0]!r}?" if near else f" (the keywords: {', '.join(sorted(known))})"
        raise ValueError(f"{where}: unknown keyword {key!r}{hint}")
