"""Four-lane float64 steps for the compiled loops, written as LLVM vector code (numba intrinsics).

numba leaves LLVM's straight-line (SLP) vectorizer off, so four statements that write one
quaternion, or four columns of one Horner product, compile to scalar code, and its loop
vectorizer turns a loop over arcs into gathers. These steps load, compute and store four
consecutive float64 values as one vector, with the same roundings as the scalar formulas
they replace: the loops that use them give the same bits, 1.3-1.6x faster.

Each takes arrays laid out in C order past their first axis and element offsets counted from
the array's first element; the callers check the strides once per call (``inner_c_order``).
"""

from __future__ import annotations

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

_DOUBLE4 = ir.VectorType(ir.DoubleType(), 4)
_FMA4 = ir.FunctionType(_DOUBLE4, [_DOUBLE4, _DOUBLE4, _DOUBLE4])


def _is_float_array(value: types.Type) -> bool:
    """True for a numba float64 array type (any layout, any dimensions)."""
    return isinstance(value, types.Array) and value.dtype == types.float64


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

    The first product and the sum are one fused multiply-add (``fma(a, x, b·y)``), as in the
    loops compiled with ``fastmath={"contract"}`` that this replaces.
    """
    if not (_is_float_array(out) and _is_float_array(source)):
        return None
    signature = types.void(out, types.intp, types.float64, source, types.intp, types.float64, types.intp)

    def codegen(context, builder, sig, args):
        out_value, at_value, a_value, source_value, first_value, b_value, second_value = args
        x = builder.load(_lanes(context, builder, sig.args[3], source_value, first_value), align=8)
        y = builder.load(_lanes(context, builder, sig.args[3], source_value, second_value), align=8)
        fma = cgutils.get_or_insert_function(builder.module, _FMA4, "llvm.fma.v4f64")
        blended = builder.call(fma, [_splat(builder, a_value), x, builder.fmul(_splat(builder, b_value), y)])
        builder.store(blended, _lanes(context, builder, sig.args[0], out_value, at_value), align=8)
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def horner4(typingctx, out, at, coefficients, first, stride, u):  # pragma: no cover - compiled by numba
    """``out[at:at+4] = ((A·u + B)·u + C)·u + D``, with A, B, C, D the four values at element
    ``first``, ``first + stride``, ``first + 2·stride`` and ``first + 3·stride`` of
    ``coefficients``: the matrix form ``[u³ u² u 1] · C`` of four columns, unfused."""
    if not (_is_float_array(out) and _is_float_array(coefficients)):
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
