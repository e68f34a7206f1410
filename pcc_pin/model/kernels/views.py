"""Views of the kernels' scratch and work arrays: as matrices without numba's ``reshape``
(:func:`shaped`), and without reference counting (:func:`unowned`).

numba's ``reshape`` (``numba.np.arrayobj.array_reshape``) normalises the new shape through a
compiled helper and tries a no-copy reshape for any layout, ~0.025 us a call (the plant's
1 ms step made ~50); :func:`shaped` builds the same view directly: the data pointer,
reference and parent of ``x`` with the new shape and C-order strides, only for a
C-contiguous ``x``. And every view numba makes of an array that has an owner (a
``meminfo``) takes and drops a reference to it, atomic updates that stay wherever the view
is passed on to a compiled callee, ~0.013 us a view; the plant's kernels take their work
array's parts (``work.part``) and their other arguments :func:`unowned` (the arrays are the
entry point's arguments, alive until it returns). Both together halved the compiled part of
a stage of the plant's step (``plant.e_plant_next``, 3.1 to 1.5 us on the 3-segment arm).
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.core.imputils import impl_ret_borrowed, impl_ret_untracked
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from .common import inline


@intrinsic
def _c_view(typingctx, x, shape):  # noqa: ANN001, ANN202 - numba's typing signature
    """The C-contiguous array ``x`` viewed as a C-contiguous array of ``shape`` (a tuple of
    integers), unchecked: :func:`shaped`."""
    if not (isinstance(x, types.Array) and x.layout == "C"
            and isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):
        return None
    out = x.copy(ndim=shape.count, layout="C")

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        src = make_array(sig.args[0])(context, builder, args[0])
        dst = make_array(sig.return_type)(context, builder)
        dims = [context.cast(builder, k, shape.dtype, types.intp)
                for k in cgutils.unpack_tuple(builder, args[1], shape.count)]
        strides, stride = [], src.itemsize
        for k in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, k)
        populate_array(dst, data=src.data, shape=dims, strides=strides, itemsize=src.itemsize,
                       meminfo=src.meminfo, parent=src.parent)
        return impl_ret_borrowed(context, builder, sig.return_type, dst._getvalue())
    return out(x, shape), codegen


@intrinsic
def _unowned(typingctx, x):  # noqa: ANN001, ANN202 - numba's typing signature
    """``x`` without its owner: :func:`unowned`."""
    if not isinstance(x, types.Array):
        return None

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        src = make_array(sig.args[0])(context, builder, args[0])
        dst = make_array(sig.return_type)(context, builder)
        populate_array(dst, data=src.data, shape=src.shape, strides=src.strides,
                       itemsize=src.itemsize, meminfo=None, parent=None)
        return impl_ret_untracked(context, builder, sig.return_type, dst._getvalue())
    return x(x), codegen


@inline
def unowned(x):
    """``x`` as a view that holds no reference to its memory (no ``meminfo``: numba then
    counts no references on it nor on the views made of it, :mod:`this module's <.views>`
    docstring), valid only while ``x``'s owner lives: for views of an entry point's
    arguments used within the call, never returned or stored."""
    return _unowned(x)


@inline
def shaped(x, shape):
    """``x.reshape(shape)`` of a C-contiguous ``x`` of exactly ``prod(shape)`` entries (a
    view: the same entries in C order), ~0.025 us cheaper a call; unchecked (kernels do not
    raise): the callers pass slices of that size."""
    return _c_view(x, shape)
