"""Compatibility alias of :mod:`warp_light.pipeline` (the USD API's home since issue 12).

New code imports from ``warp_light`` or ``warp_light.pipeline``; this module only re-exports
the public names.
"""

from .pipeline import *  # noqa: F403
from .pipeline import __all__  # noqa: F401
