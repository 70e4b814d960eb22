"""Views on the solver's flat workspace without numba's ``reshape``, for compiled code only.

In compiled code ``ws[a:b].reshape(shape)`` calls a C helper (numba's
``numba_attempt_nocopy_reshape``) and, with reference counting on, increments and decrements the
buffer's count: ~90 ns a view, and one MPC step builds ~60 of them (~5 µs). :func:`view` builds
the same C-contiguous view from the buffer's data pointer (``numba.carray``), ~2 ns: no C call
and no reference count. Such a view does not own its memory: it is safe inside the compiled call
that got ``ws`` as an argument (the caller holds the buffer for the call's duration), and not
outside it. Returned to Python, it would be a numpy array with no base over memory that the
interpreter may free (a dangling pointer). So each function here, and each one built with
:func:`compiled_only`, is a Python stub that raises ``TypeError``, with its implementation
registered as a numba overload for compiled callers: there is no dispatcher to call from
Python, so no view can leave compiled code that way (a compiled function that *returns* one
to Python is the remaining way, which ``tests/solver/test_views.py`` rules out in the kernel
template).
"""

from __future__ import annotations

import functools

import numba as nb
from numba import types
from numba.extending import intrinsic, overload

__all__ = ["compiled_only", "view", "v1", "v2", "v3"]


def compiled_only(impl):
    """``impl`` as a function for numba-compiled code only: the result is a Python stub that
    raises ``TypeError`` when called from Python, and ``impl`` is its implementation in compiled
    code (compiled once per signature and left to LLVM to inline: numba's IR-level
    ``inline="always"`` doubled the solver step's compile time, 73 -> 145 s, for the same
    speed). For functions whose result must not reach Python: views from :func:`view` (they
    do not own their memory)."""

    @functools.wraps(impl)
    def stub(*args, **kwargs):
        raise TypeError(f"{impl.__module__}.{impl.__qualname__} is for numba-compiled code "
                        "only: it makes views that do not own their memory (called from "
                        "Python, a view could outlive its buffer)")

    @overload(stub, strict=False)
    def _typed(*args):
        return impl

    return stub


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


@compiled_only
def view(ws, offs, k, shape):
    """Field ``k`` of the workspace ``ws`` (``offs[k]:offs[k + 1]``) as a C-contiguous array of
    ``shape`` (a tuple whose product is the field's size: checked, as ``reshape`` would)."""
    size = 1
    for m in shape:
        size *= m
    if size != offs[k + 1] - offs[k] or offs[k + 1] > ws.shape[0]:
        raise ValueError("workspace view: shape does not match the field's size")
    return nb.carray(_data_at(ws, offs[k]), shape)


@compiled_only
def v1(ws, offs, k):
    """Field ``k`` as a vector."""
    return view(ws, offs, k, (offs[k + 1] - offs[k],))


@compiled_only
def v2(ws, offs, k, a, b):
    """Field ``k`` as an (a, b) matrix."""
    return view(ws, offs, k, (a, b))


@compiled_only
def v3(ws, offs, k, a, b, c):
    """Field ``k`` as an (a, b, c) array."""
    return view(ws, offs, k, (a, b, c))
