"""Views on the solver's flat workspace without numba's ``reshape``.

In compiled code ``ws[a:b].reshape(shape)`` calls a C helper (numba's
``numba_attempt_nocopy_reshape``) and, with reference counting on, increments and decrements the
buffer's count: ~90 ns a view, and one MPC step builds ~60 of them (~5 µs). :func:`view` builds
the same C-contiguous view from the buffer's data pointer (``numba.carray``), ~2 ns: no C call
and no reference count (the view does not own the memory; it lives inside the compiled call
that got ``ws`` as an argument, so the buffer outlives it).
"""

from __future__ import annotations

import numba as nb
from numba import types
from numba.extending import intrinsic

__all__ = ["view"]


@intrinsic
def _data_at(typingctx, arr, offset):
    """Pointer to ``arr.flat[offset]`` (C-contiguous ``arr``; ``offset`` an integer)."""
    if not (isinstance(arr, types.Array) and arr.layout == "C"
            and isinstance(offset, types.Integer)):
        return None
    sig = types.CPointer(arr.dtype)(arr, offset)

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(a.data, [args[1]])

    return sig, codegen


@nb.njit(inline="always", cache=True, _nrt=False)
def view(ws, offs, k, shape):
    """Field ``k`` of the workspace ``ws`` (``offs[k]:offs[k + 1]``) as a C-contiguous array of
    ``shape`` (a tuple whose product is the field's size: checked, as ``reshape`` would)."""
    size = 1
    for m in shape:
        size *= m
    if size != offs[k + 1] - offs[k] or offs[k + 1] > ws.shape[0]:
        raise ValueError("workspace view: shape does not match the field's size")
    return nb.carray(_data_at(ws, offs[k]), shape)
