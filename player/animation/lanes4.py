"""Inner steps of the compiled loops written as LLVM vector code (numba intrinsics).

numba leaves LLVM's straight-line (SLP) vectorizer off, so four statements that write one
quaternion, or four columns of one Horner product, compile to scalar code, and its loop
vectorizer turns a loop over arcs into gathers. These steps load, compute and store four
consecutive float64 values as one vector, with the same operations and roundings as the
scalar formulas they replace, so the loops that use them give the same bits (at 1 000
instances the 8-arc slerp of ``bench/sampling_bench.py`` runs 1.5x faster, its 36-column
product 1.1x). ``step_if_at_or_before`` is a binary search's halving step done by a vector
compare, so that it stays free of branches (see there).

Each takes arrays laid out in C order past their first axis and element offsets counted from
the array's first element; the callers check the strides once per call (``inner_c_order``).
The steps are inlined into the loops that call them, and numba's disk cache of those loops
keys on their own source file only: after editing this file, touch ``block_kernels.py`` (or
clear its ``__pycache__``) so that they are compiled again.
"""

from __future__ import annotations

import numba
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

_DOUBLE4 = ir.VectorType(ir.DoubleType(), 4)
#: What ``fastmath={"contract"}`` lets LLVM do: fuse a multiply and an add where the target has
#: fused multiply-add instructions (one rounding fewer), and nothing else.
_CONTRACT = ("contract",)


def _is_float_array(value: types.Type, written: bool = False) -> bool:
    """True for a numba float64 array type (any layout, any dimensions), and a writable one
    when it is ``written`` (numba's own stores refuse read-only arrays; these must too)."""
    is_float = isinstance(value, types.Array) and value.dtype == types.float64
    return is_float and (value.mutable or not written)


def _splat(builder: ir.IRBuilder, value: ir.Value) -> ir.Value:
    """A vector of four copies of ``value``."""
    lane = builder.insert_element(ir.Constant(_DOUBLE4, ir.Undefined), value, ir.Constant(ir.IntType(32), 0))
    zeros = ir.Constant(ir.VectorType(ir.IntType(32), 4), [0, 0, 0, 0])
    return builder.shuffle_vector(lane, ir.Constant(_DOUBLE4, ir.Undefined), zeros)


def _lanes(context, builder, array_type, array, offset) -> ir.Value:
    """Pointer to the four values from element ``offset`` of ``array``'s data."""
    data = context.make_array(array_type)(context, builder, array).data
    return builder.bitcast(builder.gep(data, [offset]), _DOUBLE4.as_pointer())


@intrinsic
def blend4(typingctx, out, at, a, source, first, b, second):  # pragma: no cover - compiled by numba
    """``out[at:at+4] = a·source[first:first+4] + b·source[second:second+4]``.

    Multiplies and adds carry the ``contract`` flag, as the loops compiled with
    ``fastmath={"contract"}`` that this replaces: where the target has fused multiply-add, LLVM
    fuses them as it fused the scalar statements (``fma(a, x, b·y)``), elsewhere it does not.
    """
    if not (_is_float_array(out, written=True) and _is_float_array(source)):
        return None
    signature = types.void(out, types.intp, types.float64, source, types.intp, types.float64, types.intp)

    def codegen(context, builder, sig, args):
        out_value, at_value, a_value, source_value, first_value, b_value, second_value = args
        x = builder.load(_lanes(context, builder, sig.args[3], source_value, first_value), align=8)
        y = builder.load(_lanes(context, builder, sig.args[3], source_value, second_value), align=8)
        first_part = builder.fmul(_splat(builder, a_value), x, flags=_CONTRACT)
        second_part = builder.fmul(_splat(builder, b_value), y, flags=_CONTRACT)
        blended = builder.fadd(first_part, second_part, flags=_CONTRACT)
        builder.store(blended, _lanes(context, builder, sig.args[0], out_value, at_value), align=8)
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def horner4(typingctx, out, at, coefficients, first, stride, u):  # pragma: no cover - compiled by numba
    """``out[at:at+4] = ((A·u + B)·u + C)·u + D``, with A, B, C, D the four values at element
    ``first``, ``first + stride``, ``first + 2·stride`` and ``first + 3·stride`` of
    ``coefficients``: the matrix form ``[u³ u² u 1] · C`` of four columns, unfused."""
    if not (_is_float_array(out, written=True) and _is_float_array(coefficients)):
        return None
    signature = types.void(out, types.intp, coefficients, types.intp, types.intp, types.float64)

    def codegen(context, builder, sig, args):
        out_value, at_value, coefficient_value, first_value, stride_value, u_value = args
        rows, offset = [], first_value
        for _ in range(4):
            pointer = _lanes(context, builder, sig.args[2], coefficient_value, offset)
            rows.append(builder.load(pointer, align=8))
            offset = builder.add(offset, stride_value)
        lanes_u = _splat(builder, u_value)
        value = rows[0]
        for row in rows[1:]:
            value = builder.fadd(builder.fmul(value, lanes_u), row)
        builder.store(value, _lanes(context, builder, sig.args[0], out_value, at_value), align=8)
        return context.get_dummy_value()

    return signature, codegen


_LANES2 = ir.VectorType(ir.DoubleType(), 2)
_MASKS2 = ir.VectorType(ir.IntType(64), 2)


@intrinsic
def step_if_at_or_before(typingctx, key, t, step):  # pragma: no cover - compiled by numba
    """``step if key <= t else 0`` (0 when either is NaN), computed without a branch.

    Written as a select, a binary search's step compiles to a conditional move, which LLVM's
    x86 back end then turns back into a branch because it lies on the loop's dependency chain
    (``x86-cmov-conversion``); on keys sought at random times that branch is a coin toss, and
    its mispredictions made a search of 30 keys cost three times what it needs. Here the
    compare is a vector compare whose all-ones or all-zeros lane masks the step, which no pass
    turns into a branch.
    """
    if not (key == types.float64 and t == types.float64 and isinstance(step, types.Integer)):
        return None
    signature = types.int64(types.float64, types.float64, types.int64)

    def codegen(context, builder, sig, args):
        key_value, t_value, step_value = args
        step_value = context.cast(builder, step_value, sig.args[2], types.int64)
        lane = ir.Constant(ir.IntType(32), 0)
        keys = builder.insert_element(ir.Constant(_LANES2, ir.Undefined), key_value, lane)
        times = builder.insert_element(ir.Constant(_LANES2, ir.Undefined), t_value, lane)
        mask = builder.sext(builder.fcmp_ordered("<=", keys, times), _MASKS2)
        steps = builder.insert_element(ir.Constant(_MASKS2, ir.Undefined), step_value, lane)
        return builder.extract_element(builder.and_(mask, steps), lane)

    return signature, codegen


@numba.njit(cache=True, inline="always")
def inner_c_order(array) -> bool:  # pragma: no cover - compiled by numba
    """True when every axis of float64 ``array`` but the first is laid out in C order (what
    the four-lane steps read and write through element offsets); axes of length 1 may have
    any stride."""
    stride = 8
    for axis in range(array.ndim - 1, 0, -1):
        if array.shape[axis] != 1 and array.strides[axis] != stride:
            return False
        stride *= array.shape[axis]
    return True
