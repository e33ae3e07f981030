"""Recorded launches of the lanes kernels: the arguments of a launch, set without wp.array.

``wp.launch`` packs every argument on every call (and the engine built a ``wp.array`` per
array argument), which was most of a small call's time (100 vertices x 1 light: about 50 us
of Warp's argument packing and 20 us of wp.array construction, issue 15). A Launch recorded
once per kernel and thread (``wp.launch(..., record_cmd=True)``, then
``Launch.set_param_at_index_from_ctype`` and ``Launch.launch``: both in Warp 1.9 and 1.20)
keeps one array descriptor (Warp's array_t) per argument, built from the numpy buffer's
address, whose data pointer is all that changes from call to call while shapes repeat.
"""


import threading

import warp as wp

__all__ = ["LaunchState", "launch_state"]

_launches = threading.local()

#: Warp's array descriptor class (array_t), taken from a wp.array at the first launch (after
#: the engine's quiet wp.init): its module differs between Warp versions (warp.types in 1.9,
#: warp._src.types in 1.20).
_ARRAY_CTYPE = None
#: The descriptor of "no array" (None).
_NULL = None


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
    arguments it was last given, so that unchanged ones are not set again."""

    def __init__(self, kernel):
        _init_descriptors()
        arguments = [None, None, None, 0, 0, 0, None, None, None, None]
        self.launch = wp.launch(kernel, dim=1, inputs=arguments, device="cpu", record_cmd=True)
        self.groups = 1
        self.values: list = [None] * len(arguments)  # ints, descriptors, or (shape, strides, descriptor)

    def set_dim(self, groups: int) -> None:
        if groups != self.groups:  # set_dim builds new bounds: only when they change
            self.launch.set_dim(groups)
            self.groups = groups

    def set_int(self, index: int, value: int) -> None:
        if self.values[index] != value:
            self.launch.set_param_at_index_from_ctype(index, value)
            self.values[index] = value

    def set_descriptor(self, index: int, descriptor) -> None:
        """An array argument from a descriptor the caller keeps (None: no array)."""
        descriptor = _NULL if descriptor is None else descriptor
        if self.values[index] is not descriptor:
            self.launch.set_param_at_index_from_ctype(index, descriptor)
            self.values[index] = descriptor

    def set_buffer(self, index: int, data: int, shape: tuple, strides: tuple) -> None:
        """An array argument of ``shape`` elements at address ``data`` (byte ``strides``); the
        buffer must live until the launch has run."""
        value = self.values[index]
        if type(value) is tuple and value[0] == shape and value[1] == strides:
            value[2].data = data  # the launch reads its parameters' descriptors when it runs
            return
        descriptor = array_descriptor(data, shape, strides)
        self.launch.set_param_at_index_from_ctype(index, descriptor)
        self.values[index] = (shape, strides, descriptor)

    def run(self) -> None:
        self.launch.launch()


def launch_state(kernel) -> LaunchState:
    """This thread's LaunchState of ``kernel`` (recorded at the kernel's first launch in the thread)."""
    by_kernel = getattr(_launches, "by_kernel", None)
    if by_kernel is None:
        by_kernel = _launches.by_kernel = {}
    state = by_kernel.get(kernel.key)
    if state is None:
        state = by_kernel[kernel.key] = LaunchState(kernel)
    return state
