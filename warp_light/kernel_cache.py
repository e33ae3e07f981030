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

__all__ = ["CPU_BLOCK_DIM", "KernelStatus", "kernel_status"]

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
