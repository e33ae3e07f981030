"""Recorded launches of the lanes kernels: the arguments of a launch, set without wp.array.

``wp.launch`` packs every argument on every call (and the engine built a ``wp.array`` per
array argument), which was most of a small call's time (100 vertices x 1 light: about 50 us
of Warp's argument packing and 20 us of wp.array construction, issue 15). A Launch recorded
once per kernel and thread (``wp.launch(..., record_cmd=True)``, then
``Launch.set_param_at_index_from_ctype`` and ``Launch.launch``: both in Warp 1.19 and 1.20)
keeps one array descriptor (Warp's array_t) per argument, built from the numpy buffer's
address, whose data pointer is all that changes from call to call while shapes repeat.

On Warp 1.20 the state goes one step further: ``Launch.launch`` builds a fresh ctypes
argument structure from the recorded parameters on every launch (about 3 us of a 100-vertex
call's Python), so the state keeps that structure itself, sets its fields in place and calls
the kernel's CPU entry point the way Warp's ``invoke`` does (``forward(&bounds, &args)``;
the call releases the GIL like any ctypes call). Other Warp versions (1.19 passes the bounds
differently) go through ``Launch.launch``.
"""


import ctypes
import threading

import warp as wp

__all__ = ["LaunchState", "direct_calls", "launch_state"]

_launches = threading.local()

#: Warp's array descriptor class (array_t), taken from a wp.array at the first launch (after
#: the engine's quiet wp.init): its module differs between Warp versions (warp.types in 1.9,
#: warp._src.types in 1.20).
_ARRAY_CTYPE = None
#: The descriptor of "no array" (None).
_NULL = None
#: Launch bounds kept per launch state (one per distinct lane-group count seen, up to this many).
_BOUNDS_KEPT = 64


def direct_calls() -> bool:
    """Whether launch states call the kernel's entry point themselves (Warp 1.20's calling
    convention, the one this module was checked against), instead of Launch.launch."""
    return tuple(int(part) for part in wp.config.version.split(".")[:2]) == (1, 20)


_DIRECT = direct_calls()


def array_descriptor(data: int, shape: tuple, strides: tuple):
    """Warp's array descriptor of ``shape`` elements at address ``data``, byte ``strides``."""
    return _ARRAY_CTYPE(data=data, grad=0, ndim=len(shape), shape=shape, strides=strides)


def _init_descriptors() -> None:
    global _ARRAY_CTYPE, _NULL
    if _ARRAY_CTYPE is None:
        _ARRAY_CTYPE = type(wp.zeros(1, dtype=wp.float32, device="cpu").__ctype__())
        _NULL = _ARRAY_CTYPE()


class LaunchState:
    """A recorded Launch of one lanes kernel (engine argument order) in one thread, and the
    arguments it was last given, so that unchanged ones are not set again.

    Args:
        kernel: the lanes kernel.
        direct: call the kernel's entry point with a kept argument structure (Warp 1.20);
            False: through Launch.launch. None: as this Warp version allows.
        arguments: placeholder arguments of another kernel (None for arrays, 0 for ints); None:
            the lanes kernel's.
    """

    def __init__(self, kernel, direct: bool | None = None, arguments: list | None = None):
        _init_descriptors()
        if arguments is None:
            # (kernel.py's argument order: lanes, material index, constants, three ints, points64,
            # three outputs; then count, the float32 and float64 positions and normals, the
            # wide_inputs bits, the origin's three float64 coordinates, the flag)
            arguments = [None, None, None, 0, 0, 0, None, None, None, None, 0, None, None, None, None, 0, 0.0, 0.0, 0.0, None]
        self.launch = wp.launch(kernel, dim=1, inputs=arguments, device="cpu", record_cmd=True)
        self.groups = 1
        self.values: list = [None] * len(arguments)  # ints, descriptors, or (shape, strides, descriptor)
        forward = self.launch.hooks.forward
        self.direct = (_DIRECT if direct is None else direct) and forward is not None and self.launch.block_dim <= 1
        self.bounds = {1: self.launch.bounds}
        self.packed = None  # the constants last set (set_constants)
        if self.direct:
            # The structure Warp's invoke builds per launch: one field per kernel argument,
            # of its recorded parameter's ctypes type, in order.
            params = self.launch.params[1:]
            fields = [(argument.label, type(param)) for argument, param in zip(kernel.adj.args, params)]
            self.args = type("ArgsStruct", (ctypes.Structure,), {"_fields_": fields})()
            for (name, _), param in zip(fields, params):
                setattr(self.args, name, param)
            self.names = [name for name, _ in fields]
            self._forward = forward
            self._args_ref = ctypes.byref(self.args)
            self._bounds_ref = ctypes.byref(self.launch.bounds)

    def set_dim(self, groups: int) -> None:
        if groups == self.groups:
            return
        bounds = self.bounds.get(groups)
        if bounds is None:  # Launch.set_dim validates and builds new bounds: once per count
            self.launch.set_dim(groups)
            bounds = self.launch.bounds
            if len(self.bounds) >= _BOUNDS_KEPT:
                self.bounds.clear()
            self.bounds[groups] = bounds
        elif not self.direct:
            self.launch.bounds = self.launch.params[0] = bounds  # what Launch.set_dim sets on the CPU
        if self.direct:
            self._bounds_ref = ctypes.byref(bounds)
        self.groups = groups

    def _set(self, index: int, value) -> None:
        if self.direct:
            setattr(self.args, self.names[index], value)  # copies a descriptor's contents
        else:
            self.launch.set_param_at_index_from_ctype(index, value)

    def set_int(self, index: int, value: int) -> None:
        if self.values[index] != value:
            self._set(index, value)
            self.values[index] = value

    def set_descriptor(self, index: int, descriptor) -> None:
        """An array argument from a descriptor the caller keeps unchanged (None: no array)."""
        descriptor = _NULL if descriptor is None else descriptor
        if self.values[index] is not descriptor:
            self._set(index, descriptor)
            self.values[index] = descriptor

    def set_buffer(self, index: int, data: int, shape: tuple, strides: tuple) -> None:
        """An array argument of ``shape`` elements at address ``data`` (byte ``strides``); the
        buffer must live until the launch has run."""
        value = self.values[index]
        if type(value) is tuple and value[0] == shape and value[1] == strides:
            value[2].data = data  # the launch reads its parameters' descriptors when it runs
            return
        descriptor = array_descriptor(data, shape, strides)
        self._set(index, descriptor)
        if self.direct:  # the field itself (a view of the structure), changed in place next time
            descriptor = getattr(self.args, self.names[index])
        self.values[index] = (shape, strides, descriptor)

    def set_constants(self, packed) -> None:
        """The arguments of a call's packed constants (engine._Packed): the constants, the
        layout's light count and block offsets, the float64 points (arguments 2 to 6)."""
        if packed is self.packed:
            return
        layout = packed.layout
        self.set_descriptor(2, packed.constants_ctype)
        self.set_int(3, layout.light_count)
        self.set_int(4, layout.light_base)
        self.set_int(5, layout.product_base)
        self.set_descriptor(6, packed.points64_ctype)
        self.packed = packed  # held: its descriptors' arrays stay alive while they are set

    def run(self) -> None:
        if self.direct:
            self._forward(self._bounds_ref, self._args_ref)
        else:
            self.launch.launch()


def launch_state(kernel, arguments: list | None = None) -> LaunchState:
    """This thread's LaunchState of ``kernel`` (recorded at the kernel's first launch in the
    thread; ``arguments``: as LaunchState's)."""
    by_kernel = getattr(_launches, "by_kernel", None)
    if by_kernel is None:
        by_kernel = _launches.by_kernel = {}
    state = by_kernel.get(kernel.key)
    if state is None:
        state = by_kernel[kernel.key] = LaunchState(kernel, arguments=arguments)
    return state
