"""Remembered motion verdicts (planning/planners/verdicts.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planning.planners.verdicts import motions_valid, remembered


class _Counting:
    """A stand-in context: a motion is valid iff its ends' first coordinates have the
    same sign; counts the motions it is asked about."""

    def __init__(self) -> None:
        self.asked = 0

    def motions_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
        self.asked += a.shape[0]
        return np.asarray(np.sign(a[:, 0]) == np.sign(b[:, 0]))


@settings(max_examples=80, deadline=None)
@given(
    ends=st.lists(st.integers(-3, 3), min_size=2, max_size=40),
    split=st.integers(0, 40),
)
def test_remembered_verdicts_equal_the_validators_and_are_asked_once(ends, split):
    pts = np.array([[float(e), 0.5, -1.0] for e in ends])
    a, b = pts[:-1], pts[1:]
    truth = _Counting().motions_valid(a, b)
    ctx = _Counting()
    with remembered(ctx):
        first = motions_valid(ctx, a[:split], b[:split])
        again = motions_valid(ctx, a, b)
        asked = ctx.asked
        repeat = motions_valid(ctx, a, b)
    # the same verdicts, in order, whatever was asked before
    assert np.array_equal(first, truth[:split]) and np.array_equal(again, truth)
    assert np.array_equal(repeat, truth)
    # every distinct motion asked once (repeats within a batch too), none again
    distinct = {(x.tobytes(), y.tobytes()) for x, y in zip(a, b, strict=True)}
    assert asked == len(distinct) and ctx.asked == asked
    # outside the block: no memory
    motions_valid(ctx, a, b)
    assert ctx.asked == asked + a.shape[0]


def test_a_single_end_broadcasts_and_blocks_nest():
    ctx = _Counting()
    v = np.array([1.0, 0.0, 0.0])
    ends = np.array([[2.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    with remembered(ctx):
        assert motions_valid(ctx, v, ends).tolist() == [True, False, True]
        with remembered(ctx):
            assert motions_valid(ctx, np.broadcast_to(v, (3, 3)), ends).tolist() == [
                True,
                False,
                True,
            ]
        # the inner block shares the outer memory and leaves it in place
        assert motions_valid(ctx, v, ends[:1]).tolist() == [True]
        assert ctx.asked == 2
    assert motions_valid(ctx, v, np.zeros((0, 3))).shape == (0,)


def test_postprocess_gives_the_same_path_without_the_memory_in_fewer_states(monkeypatch):
    """Offset sphere (interpolate) and the 6-DOF tilt dock: the same path bit for bit
    with the verdicts remembered as with every motion sent to the validator."""
    from contextlib import nullcontext
    from pathlib import Path

    import planning.planners.postprocess as pp
    from app.commands.bench_suite import load_scenario
    from planning.planners import PostprocessConfig, plan

    suite = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"
    for name in ("offset_sphere", "sixdof_tilt"):
        sc = load_scenario(suite / f"{name}.json")
        runs = []
        for memory in (True, False):
            if not memory:
                monkeypatch.setattr(pp, "remembered", lambda ctx: nullcontext())
            r = plan(
                sc.problem, seed=1, orientation=sc.orientation, postprocessing=PostprocessConfig()
            )
            runs.append(r)
        monkeypatch.undo()
        with_memory, without = runs
        x = with_memory.path.configurations
        y = without.path.configurations
        assert x is not None and y is not None and np.array_equal(x, y)
        assert with_memory.states_checked <= without.states_checked


def test_recalled_computes_once_inside_the_block_and_every_time_outside():
    from planning.planners.verdicts import recalled

    ctx = _Counting()
    calls: list[int] = []

    def compute() -> int:
        calls.append(1)
        return len(calls)

    with remembered(ctx):
        assert [recalled(ctx, "n", compute) for _ in range(3)] == [1, 1, 1]
        assert recalled(ctx, "m", compute) == 2
    assert recalled(ctx, "n", compute) == 3 and recalled(ctx, "n", compute) == 4
