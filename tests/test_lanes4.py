"""Vector steps of the compiled loops: the same results as the scalar formulas."""

from __future__ import annotations

from fractions import Fraction

import llvmlite.binding
import numba
import numpy as np
import pytest

from player.animation.block_kernels import (
    SLERP_CHUNK,
    _search,
    arc_slerp,
    arc_slerp_into,
    curve_values,
    slerp_chunk,
)
from player.animation.lanes4 import blend4, horner4, inner_c_order, step_if_at_or_before


@numba.njit(cache=False)
def _blend_rows(a, source, b, out):  # pragma: no cover - compiled by numba
    for i in range(out.shape[0]):
        blend4(out[i], 0, a[i], source[i], 0, b[i], 4)


@numba.njit(cache=False)
def _horner_rows(coefficients, u, out):  # pragma: no cover - compiled by numba
    for i in range(out.shape[0]):
        horner4(out[i], 0, coefficients[i], 0, 4, u[i])


@numba.njit(cache=False)
def _inner_c_order(array):  # pragma: no cover - compiled by numba
    return inner_c_order(array)


@numba.njit(cache=False)
def _steps(keys, times, steps, out):  # pragma: no cover - compiled by numba
    for i in range(out.shape[0]):
        out[i] = step_if_at_or_before(keys[i], times[i], steps[i])


@numba.njit(cache=False)
def _searches(times, queries, out):  # pragma: no cover - compiled by numba
    for i in range(queries.shape[0]):
        out[i] = _search(times, queries[i])


@numba.njit(cache=False, fastmath={"contract"})
def _contracted_rows(a, source, b, out):  # pragma: no cover - compiled by numba
    """The scalar statements ``blend4`` replaced, compiled as they were."""
    for i in range(out.shape[0]):
        for d in range(4):
            out[i, d] = a[i] * source[i, d] + b[i] * source[i, 4 + d]


def _fused(a: float, x: float, product: float) -> float:
    """fma(a, x, product): the exact a·x + product, rounded once (Fraction → float rounds to nearest)."""
    return float(Fraction(a) * Fraction(x) + Fraction(product))


def test_blend4_contracts_as_the_scalar_statements_it_replaced() -> None:
    """Fused where the target has fused multiply-add (as here: checked exactly), plain elsewhere."""
    rng = np.random.default_rng(4)
    count = 400
    a, b = rng.normal(size=count), rng.normal(size=count)
    source = rng.normal(size=(count, 8)) * 10.0 ** rng.integers(-8, 8, (count, 8))
    out, scalar = np.full((count, 4), np.nan), np.full((count, 4), np.nan)
    _blend_rows(a, source, b, out)
    _contracted_rows(a, source, b, scalar)
    np.testing.assert_array_equal(out, scalar)
    unfused = a[:, None] * source[:, :4] + b[:, None] * source[:, 4:]
    if llvmlite.binding.get_host_cpu_features().get("fma", False) and not numba.config.CPU_NAME:
        pairs = [zip(source[i, :4], source[i, 4:], strict=True) for i in range(count)]
        fused = [[_fused(a[i], x, b[i] * y) for x, y in pairs[i]] for i in range(count)]
        np.testing.assert_array_equal(out, np.array(fused))
        # Two roundings differ from one somewhere in this data: the check could tell them apart.
        assert not np.array_equal(out, unfused)
    else:  # a target without FMA (or chosen by NUMBA_CPU_NAME): nothing fuses
        np.testing.assert_array_equal(out, unfused)


def test_horner4_rounds_as_the_scalar_horner_product() -> None:
    rng = np.random.default_rng(5)
    count = 400
    coefficients = rng.normal(size=(count, 4, 4)) * 10.0 ** rng.integers(-6, 6, (count, 4, 1))
    u = rng.uniform(0.0, 1.0, count)
    out = np.full((count, 4), np.nan)
    _horner_rows(coefficients, u, out)
    c, w = coefficients, u[:, None]
    expected = ((c[:, 0] * w + c[:, 1]) * w + c[:, 2]) * w + c[:, 3]  # numpy: one rounding per step
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize("width", [1, 3, 4, 5, 7, 8, 36, 39])
def test_curve_values_match_the_matrix_form_for_every_width(width: int) -> None:
    """Four columns per vector and the rest one by one give the same bits as numpy's product."""
    rng = np.random.default_rng(width)
    coefficients = rng.normal(size=(6, 4, width))
    spans = rng.integers(0, 6, 50)
    u = rng.uniform(0.0, 1.0, 50)
    u[:5] = 0.0
    out = np.full((50, width), np.nan)
    curve_values(spans, u, coefficients, out)
    c, w = coefficients[spans], u[:, None]
    np.testing.assert_array_equal(out, ((c[:, 0] * w + c[:, 1]) * w + c[:, 2]) * w + c[:, 3])
    np.testing.assert_array_equal(out[:5], coefficients[spans[:5], 3])  # exactly D at u = 0
    # Into columns of a wider array (a pose array's columns): the same values, nothing else touched.
    wide = np.zeros((50, width + 6))
    curve_values(spans, u, coefficients, wide[:, 2 : 2 + width])
    np.testing.assert_array_equal(wide[:, 2 : 2 + width], out)
    assert not wide[:, :2].any() and not wide[:, 2 + width :].any()


def test_arc_slerp_writes_each_quaternion_from_its_two_arc_axes() -> None:
    """Every arc's q0·cos(uθ) + q⊥·sin(uθ), for 1 to 9 arcs, into columns of a wider array."""
    rng = np.random.default_rng(9)
    for members in (1, 2, 8, 9):
        frames = rng.normal(size=(5, members, 2, 4))
        half_angle = rng.uniform(0.0, np.pi / 4, (5, members))
        spans = rng.integers(0, 5, 300)
        u = rng.uniform(0.0, 1.0, 300)
        wide = np.zeros((300, 4 * members + 4))
        arc_slerp(spans, u, frames, half_angle, wide[:, 4:])
        angle = 2.0 * u[:, None] * half_angle[spans]
        first, across = frames[spans, :, 0], frames[spans, :, 1]
        expected = np.cos(angle)[..., None] * first + np.sin(angle)[..., None] * across
        np.testing.assert_allclose(wide[:, 4:].reshape(300, members, 4), expected, rtol=0, atol=2e-15)
        assert not wide[:, :4].any()


def test_arc_slerp_into_the_callers_working_rows_gives_arc_slerps_bits() -> None:
    """The loops keyed alone slerp into the sampler's working rows (nothing allocated): the same
    values, bit for bit, as with rows of its own, across chunk boundaries; rows too short for a
    chunk are refused, not written past."""
    rng = np.random.default_rng(4)
    for members, count in ((1, 1), (1, 2 * SLERP_CHUNK + 5), (8, 300), (300, 3)):
        frames = rng.normal(size=(5, members, 2, 4))
        half_angle = rng.uniform(0.0, np.pi / 4, (5, members))
        spans, u = rng.integers(0, 5, count), rng.uniform(0.0, 1.0, count)
        own, into = np.empty((count, 4 * members)), np.empty((count, 4 * members))
        arc_slerp(spans, u, frames, half_angle, own)
        work = np.full((3, slerp_chunk(members, count) * members + 3), np.nan)
        arc_slerp_into(spans, u, frames, half_angle, into, work)
        assert own.tobytes() == into.tobytes()
        with pytest.raises(ValueError, match="working rows"):
            arc_slerp_into(
                spans, u, frames, half_angle, into, work[:, : slerp_chunk(members, count) * members - 1]
            )
        with pytest.raises(ValueError, match="working rows"):
            arc_slerp_into(spans, u, frames, half_angle, into, work[:2])


def test_the_loops_refuse_arrays_whose_rows_are_not_c_ordered() -> None:
    """The vector steps read through element offsets: strided rows would read the wrong values."""
    spans, u = np.zeros(3, dtype=np.int64), np.full(3, 0.5)
    with pytest.raises(ValueError, match="C order"):
        curve_values(spans, u, np.zeros((2, 4, 8))[:, :, ::2], np.empty((3, 4)))
    with pytest.raises(ValueError, match="C order"):
        curve_values(spans, u, np.zeros((2, 4, 4)), np.empty((3, 8))[:, ::2])
    with pytest.raises(ValueError, match="C order"):
        arc_slerp(spans, u, np.zeros((2, 1, 4, 4))[:, :, ::2], np.zeros((2, 1)), np.empty((3, 4)))
    assert _inner_c_order(np.zeros((3, 4, 5)))
    assert _inner_c_order(np.zeros((6, 4, 5))[::2])  # the first axis may have any stride
    assert _inner_c_order(np.zeros((3, 4, 5))[:, 1:2])  # so may an axis of length 1
    assert not _inner_c_order(np.zeros((3, 4, 5))[:, ::2])
    assert not _inner_c_order(np.zeros((3, 5, 4)).transpose(0, 2, 1))


def test_step_if_at_or_before_is_the_step_where_the_key_is_not_after_the_time() -> None:
    specials = [0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan, 5e-324, np.nextafter(1.0, 2.0)]
    pairs = [(a, b) for a in specials for b in specials]
    keys, times = np.array([a for a, _ in pairs]), np.array([b for _, b in pairs])
    rng = np.random.default_rng(11)
    keys = np.concatenate([keys, rng.normal(size=500)])
    times = np.concatenate([times, rng.normal(size=500)])
    steps = rng.integers(0, 2**40, keys.size)
    out = np.full(keys.size, -1, dtype=np.int64)
    _steps(keys, times, steps, out)
    np.testing.assert_array_equal(out, np.where(keys <= times, steps, 0))  # NaN compares false: 0


def test_the_compiled_span_search_has_no_branch_on_its_key_compares() -> None:
    """A scalar compare-and-jump per halving (what LLVM's x86 cmov conversion had made of a
    select) mispredicts half the time on random times; the search must compare into a mask."""
    times = np.linspace(0.0, 1.0, 30)
    queries = np.random.default_rng(2).uniform(-0.5, 1.5, 64)
    out = np.empty(queries.size, dtype=np.int64)
    _searches(times, queries, out)
    np.testing.assert_array_equal(out, np.maximum(np.searchsorted(times, queries, side="right") - 1, 0))
    assembly = next(iter(_searches.inspect_asm().values()))
    instructions = [line.split()[0] for line in assembly.splitlines() if line.startswith("\t")]
    assert not [name for name in instructions if name.lstrip("v") in ("ucomisd", "comisd")]
    assert [name for name in instructions if name.lstrip("v").startswith("cmp") and name.endswith("sd")]


def test_the_sampling_loops_compile_without_reference_counts_where_numba_can(monkeypatch) -> None:
    """``_nrt=False`` is internal to numba: this numba has it and the loops use it; a numba
    without it gets no such option (the loops compile counting, slower) rather than a KeyError
    ("Unrecognized options") on their first call."""
    import numba.core.cpu

    from player.animation import block_kernels

    assert block_kernels.refcount_free_options() == {"_nrt": False}
    assert block_kernels.solo_curves.targetoptions["_nrt"] is False

    class WithoutNrt:
        pass

    monkeypatch.setattr(numba.core.cpu, "CPUTargetOptions", WithoutNrt)
    assert block_kernels.refcount_free_options() == {}
    assert numba.njit(cache=False, **block_kernels.refcount_free_options())(lambda x: x + 1)(1) == 2
