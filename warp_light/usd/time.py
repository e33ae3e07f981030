"""Which inputs of a stage can change over time (frame ranges read once what cannot).

A prim's inputs may vary when one of its attributes ``ValueMightBeTimeVarying``, or one of its
ancestors' (transforms, visibility), or, for a mesh, one of its children's (GeomSubsets) or
something in a bound Material's network. Conservative: any varying attribute counts, whatever
it is.
"""

from __future__ import annotations

from typing import Callable, Iterable

from pxr import Usd, UsdGeom, UsdLux

__all__ = ["TimeDependence", "time_key", "is_time_sampled", "opening_time"]


class TimeDependence:
    """Answers "may this vary over time?" for the prims of one stage, with caches.

    Args:
        stage: the composed stage.
    """

    def __init__(self, stage: Usd.Stage):
        self.stage = stage
        self._prims: dict[str, bool] = {}
        self._chains: dict[str, bool] = {}
        self._subtrees: dict[str, bool] = {}

    def _own(self, prim: Usd.Prim) -> bool:
        path = str(prim.GetPath())
        if path not in self._prims:
            self._prims[path] = any(attribute.ValueMightBeTimeVarying() for attribute in prim.GetAttributes())
        return self._prims[path]

    def with_ancestors(self, prim: Usd.Prim) -> bool:
        """The prim's own attributes, or an ancestor's (xformOps, visibility), may vary."""
        path = str(prim.GetPath())
        if path not in self._chains:
            parent = prim.GetParent()
            self._chains[path] = self._own(prim) or (bool(parent) and not parent.IsPseudoRoot() and self.with_ancestors(parent))
        return self._chains[path]

    def subtree(self, path: str) -> bool:
        """Some prim at or under ``path`` (a Material network) has a varying attribute."""
        if path not in self._subtrees:
            prim = self.stage.GetPrimAtPath(path) if path else None
            self._subtrees[path] = bool(prim) and any(self._own(p) for p in Usd.PrimRange(prim, Usd.TraverseInstanceProxies()))
        return self._subtrees[path]

    def mesh(self, prim: Usd.Prim, material_paths: Iterable[str]) -> bool:
        """Points, normals, topology, primvars, GeomSubsets, transform or a bound material may vary."""
        return (
            self.with_ancestors(prim)
            or any(self._own(child) for child in prim.GetChildren())
            or any(self.subtree(path) for path in material_paths)
        )

    def _of_type(self, test: Callable[[Usd.Prim], bool]) -> bool:
        traversal = Usd.PrimRange.Stage(self.stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        return any(self.with_ancestors(prim) for prim in traversal if test(prim))

    def lights(self) -> bool:
        """Some light (a prim with UsdLux's LightAPI), or one of its ancestors, may vary."""
        return self._of_type(lambda prim: prim.HasAPI(UsdLux.LightAPI))

    def cameras(self) -> bool:
        """Some camera, or one of its ancestors, may vary."""
        return self._of_type(lambda prim: prim.IsA(UsdGeom.Camera))


def time_key(time) -> float | None:
    """A time as a cache key: None for the default time, else the time code's value."""
    code = time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(time)
    return None if code.IsDefault() else code.GetValue()


def is_time_sampled(stage: Usd.Stage) -> bool:
    """Some attribute of the stage (instance proxies included) might vary over time: time
    samples, splines or value clips (``ValueMightBeTimeVarying``)."""
    traversal = Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    return any(attribute.ValueMightBeTimeVarying() for prim in traversal for attribute in prim.GetAttributes())


def opening_time(stage: Usd.Stage) -> Usd.TimeCode:
    """The time usdview opens a stage at, when it is time-sampled; else the Default time code.

    usdview (pxr/usdImaging/usdviewq/appController.py, ``_UpdateTimeSamples``) starts at the
    first frame of the stage's authored time-code range (``startTimeCode``), and at time 0
    when none is authored. A stage with nothing time-sampled is the same at every time: the
    Default time code keeps the output's values as defaults.
    """
    if not is_time_sampled(stage):
        return Usd.TimeCode.Default()
    return Usd.TimeCode(stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0)
