"""Is a call plan's kernel already compiled in Warp's kernel cache on disk?

Each kernel of ``kernels.kernel_for`` lives in its own Warp module (``module="unique"``).
Warp stores a compiled CPU module in ``wp.config.kernel_cache_dir / <identifier>``, where the
identifier is ``Module.get_module_identifier(block_dim)``: ``wp_<module name>_<first 7 hex
digits of the module hash>``, the hash covering the generated code and the build options.
CPU launches use block_dim 1 (``Module.load``'s CPU default), so that variant's identifier
names the directory; the object file inside is ``<identifier>.cpu<target hash>.o``. A plan's
kernel is cached when that directory holds such an object file: the next process loads it
without compiling. Computing the hash generates the kernel's code but compiles nothing.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass

from .plan import CallPlan

__all__ = ["CPU_BLOCK_DIM", "KernelStatus", "WarmedKernel", "kernel_status", "warmup"]

#: The block_dim of Warp's CPU module variant (what a CPU launch loads).
CPU_BLOCK_DIM = 1


@dataclass(frozen=True)
class KernelStatus:
    """Where a plan's compiled kernel lives in the cache, and whether it is there.

    Attributes:
        key: the feature key's tag.
        module: Warp's module identifier (the cache directory's name).
        directory: the cache directory of the module.
        cached: the directory holds a compiled CPU object file.
        kernel: the kernel's name (CallPlan.kernel_name), baked exponents included.
    """

    key: str
    module: str
    directory: str
    cached: bool
    kernel: str = ""


def kernel_status(plan: CallPlan) -> KernelStatus:
    """The cache status of the kernel ``engine.run_plan`` launches for ``plan`` (initializes
    Warp, compiles nothing)."""
    import warp as wp

    from . import engine, kernels

    if not isinstance(plan, CallPlan):
        raise TypeError(f"plan must be a CallPlan (warp_light.plan.plan_call), got {plan!r}")
    engine._init_warp()  # sets wp.config.kernel_cache_dir
    module = kernels.kernel_for(plan).module
    identifier = module.get_module_identifier(block_dim=CPU_BLOCK_DIM)
    directory = os.path.join(wp.config.kernel_cache_dir, identifier)
    cached = bool(glob.glob(os.path.join(glob.escape(directory), glob.escape(identifier) + ".cpu*.o"))) or os.path.isfile(
        os.path.join(directory, identifier + ".o")
    )
    return KernelStatus(key=plan.key.tag, module=identifier, directory=directory, cached=cached, kernel=plan.kernel_name)


@dataclass(frozen=True)
class WarmedKernel:
    """One kernel ``warmup`` made ready.

    Attributes:
        kernel: the kernel's name (CallPlan.kernel_name).
        key: the feature key's tag, with the baked exponents (str of the plan).
        was_cached: Warp's kernel cache on disk held it already (loaded, not compiled).
        seconds: wall time to generate and compile (or load) it, s.
    """

    kernel: str
    key: str
    was_cached: bool
    seconds: float


def warmup(plans) -> list[WarmedKernel]:
    """Compile the kernels of ``plans`` ahead of time (or load them from Warp's kernel cache).

    Each distinct kernel (CallPlan.kernel_name) is generated and loaded once, in this thread,
    so that later calls (in this process: the loaded module; in later processes: Warp's
    kernel cache on disk, which ``kernel_status`` and ``inspect --kernel-cache`` report) do
    not compile. Compiling is single-threaded in Warp; kernels are made one after the other.

    Args:
        plans: CallPlans (warp_light.plan_call, or the plans of a scene's engine calls).

    Returns:
        One WarmedKernel per distinct kernel, in the order of first appearance.
    """
    import time

    from . import engine

    distinct: dict[str, CallPlan] = {}
    for position, plan in enumerate(plans):
        if not isinstance(plan, CallPlan):
            raise TypeError(f"plans[{position}] must be a CallPlan, got {plan!r}")
        distinct.setdefault(plan.kernel_name, plan)
    warmed = []
    for name, plan in distinct.items():
        was_cached = kernel_status(plan).cached
        start = time.perf_counter()
        engine._kernel(plan)  # generates the kernel and loads its module (compiling when not cached)
        warmed.append(WarmedKernel(kernel=name, key=str(plan), was_cached=was_cached, seconds=time.perf_counter() - start))
    return warmed
