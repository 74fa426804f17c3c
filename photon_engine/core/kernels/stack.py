"""Arrays on a kernel's own stack: scratch space with neither an allocation nor numba's runtime (the kernels
run without it)."""


def stack_array(count):
    """An intrinsic taking no arguments that gives the function calling it `count` float64 on its own stack,
    as a 1-D array (uninitialised)."""
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array
    array = types.Array(types.float64, 1, "C")

    @intrinsic
    def scratch(typingctx):
        def codegen(context, builder, signature, args):
            size = context.get_constant(types.intp, count)
            data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)
            item = context.get_constant(types.intp, 8)
            view = make_array(array)(context, builder)
            populate_array(view, data=data, shape=cgutils.pack_array(builder, [size]),
                           strides=cgutils.pack_array(builder, [item]), itemsize=item, meminfo=None)
            return view._getvalue()
        return array(), codegen
    return scratch
