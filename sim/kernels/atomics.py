"""Atomic loads, stores and adds on int64 array elements, for threads that hand work to each other inside one
parallel loop (sim.kernels.constraint's wavefront). numba has no atomics for the CPU: these emit LLVM's.

An acquire load that sees a release store also sees every write made before that store, and the compiler
keeps such a load inside a waiting loop (a plain load could be hoisted out of it, and the loop never end)."""
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic


def _element(context, builder, array_type, array, index):
    arr = context.make_array(array_type)(context, builder, array)
    return cgutils.get_item_pointer(context, builder, array_type, arr, [index], wraparound=False)


def _int64_element(array, index) -> bool:
    """Whether (array, index) names an int64 element, the only kind these intrinsics take."""
    return isinstance(array, types.Array) and array.dtype == types.int64 and isinstance(index, types.Integer)


@intrinsic
def load_acquire(typingctx, array, index):
    """array[index] (int64), read with acquire ordering."""
    if not _int64_element(array, index):
        return None

    def codegen(context, builder, signature, args):
        pointer = _element(context, builder, signature.args[0], args[0], args[1])
        return builder.load_atomic(pointer, "acquire", 8)
    return types.int64(array, index), codegen


@intrinsic
def store_release(typingctx, array, index, value):
    """array[index] = value (int64), written with release ordering."""
    if not (_int64_element(array, index) and isinstance(value, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        pointer = _element(context, builder, signature.args[0], args[0], args[1])
        value = context.cast(builder, args[2], signature.args[2], types.int64)
        builder.store_atomic(value, pointer, "release", 8)
        return context.get_dummy_value()
    return types.void(array, index, value), codegen


@intrinsic
def fetch_add(typingctx, array, index, value):
    """array[index] += value (int64) as one atomic step; returns the value before."""
    if not (_int64_element(array, index) and isinstance(value, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        pointer = _element(context, builder, signature.args[0], args[0], args[1])
        value = context.cast(builder, args[2], signature.args[2], types.int64)
        return builder.atomic_rmw("add", pointer, value, "acq_rel")
    return types.int64(array, index, value), codegen

