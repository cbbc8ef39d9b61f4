"""Motion verdicts remembered for the span of one post-processing run.

The post-processing asks the motion validator about many motions it has asked about
before: a relaxation sweep re-checks the unchanged edges of vertices that are already
at their neighbours' midpoint, a shortcut re-checks chords of a path that a previous
step checked, the polish re-checks edges it was handed (sixdof_dock, seeds 0-9: 22 %
of the motions, 18 % of the states). A motion's verdict depends on its two end
configurations only (:meth:`planning.planners.base.Context.motions_valid` checks each
motion on its own grid, whatever batch it is in), so within :func:`remembered` the
post-processing steps call :func:`motions_valid`, which answers a motion asked before
(its ends equal bit for bit) from memory and sends only the others to the validator.
The results are the same as without the memory; only the validator's work and its
counters (``states_checked``, ``motions_checked``) shrink.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np

from planning.units import FloatArray

_MEMORY: dict[int, dict[bytes, bool]] = {}
"""Per context (by ``id``, while :func:`remembered` runs): motion key -> verdict."""
_VALUES: dict[int, dict[str, Any]] = {}
"""Per context, while :func:`remembered` runs: name -> value (:func:`recalled`)."""

T = TypeVar("T")


@contextmanager
def remembered(ctx: Any) -> Iterator[None]:
    """Within this block :func:`motions_valid` on ``ctx`` remembers its verdicts
    (forgotten at the end; nested blocks share the outer one's memory)."""
    key = id(ctx)
    if key in _MEMORY:
        yield
        return
    _MEMORY[key] = {}
    _VALUES[key] = {}
    try:
        yield
    finally:
        del _MEMORY[key]
        del _VALUES[key]


def recalled(ctx: Any, name: str, compute: Callable[[], T]) -> T:
    """``compute()``, computed once per ``name`` inside :func:`remembered` on ``ctx``
    (for a figure of the context alone, e.g. the contact normal at the goal), every
    time outside it."""
    values = _VALUES.get(id(ctx))
    if values is None:
        return compute()
    if name not in values:
        values[name] = compute()
    return values[name]  # type: ignore[no-any-return]


def motions_valid(ctx: Any, x0: FloatArray, x1: FloatArray) -> np.ndarray:
    """``(M,)`` bool: ``ctx.motions_valid(x0, x1)``, from memory for motions asked
    before inside :func:`remembered` (``x0``, ``x1``: ``(M, dim)`` or ``(dim,)``,
    either may broadcast)."""
    memory = _MEMORY.get(id(ctx))
    if memory is None:
        return np.asarray(ctx.motions_valid(x0, x1), dtype=bool)
    a = np.asarray(x0, dtype=float)
    b = np.asarray(x1, dtype=float)
    dim = a.shape[-1]
    a, b = np.broadcast_arrays(a.reshape(-1, dim), b.reshape(-1, dim))
    m = a.shape[0]
    if m == 0:
        return np.zeros(0, dtype=bool)
    rows = np.ascontiguousarray(np.concatenate([a, b], axis=1))
    raw = rows.tobytes()
    width = rows.itemsize * rows.shape[1]
    keys = [raw[i : i + width] for i in range(0, m * width, width)]
    out = np.zeros(m, dtype=bool)
    todo: list[int] = []
    first: dict[bytes, int] = {}
    for i, k in enumerate(keys):
        hit = memory.get(k)
        if hit is not None:
            out[i] = hit
        elif k not in first:
            first[k] = i
            todo.append(i)
    if todo:
        sel = np.asarray(todo)
        fresh = np.asarray(ctx.motions_valid(a[sel], b[sel]), dtype=bool)
        out[sel] = fresh
        for i, ok in zip(todo, fresh.tolist(), strict=True):
            memory[keys[i]] = bool(ok)
    # repeats within this batch take their first copy's verdict
    for i, k in enumerate(keys):
        if k in first and first[k] != i:
            out[i] = memory[k]
    return out
