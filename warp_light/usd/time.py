"""Which inputs of a stage can change over time (frame ranges read once what cannot).

A prim's inputs may vary when one of its attributes ``ValueMightBeTimeVarying``, or one of its
ancestors' (transforms, visibility), or, for a mesh, one of its children's (GeomSubsets) or
something in a bound Material's network. Conservative: any varying attribute counts, whatever
it is.
"""

from __future__ import annotations

import itertools

from typing import Callable, Iterable

from pxr import Sdf, Usd, UsdGeom, UsdLux

__all__ = ["TimeDependence", "GEOMETRY_ATTRIBUTES", "time_key", "is_time_sampled", "opening_time"]

#: A mesh's attributes that only its geometry reads (``usd.stage.read_mesh``), never its materials:
#: a mesh whose points alone are animated keeps its materials over the frames.
GEOMETRY_ATTRIBUTES = frozenset({
    "points", "normals", "primvars:normals", "primvars:normals:indices", "extent", "velocities", "accelerations",
})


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
        self._materials: dict[str, bool] = {}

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

    def materials(self, prim: Usd.Prim, material_paths: Iterable[str]) -> bool:
        """What the mesh's materials read may vary: one of its attributes other than the ones
        only its geometry reads (``GEOMETRY_ATTRIBUTES``), a GeomSubset or a bound Material's
        network. (The materials read no ancestor: primvars are not inherited here.)"""
        path = str(prim.GetPath())
        if path not in self._materials:
            self._materials[path] = (
                any(attribute.ValueMightBeTimeVarying() for attribute in prim.GetAttributes()
                    if attribute.GetName() not in GEOMETRY_ATTRIBUTES)
                or any(self._own(child) for child in prim.GetChildren())
            )
        return self._materials[path] or any(self.subtree(path) for path in material_paths)

    def _of_type(self, test: Callable[[Usd.Prim], bool]) -> bool:
        traversal = Usd.PrimRange.Stage(self.stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        return any(self.with_ancestors(prim) for prim in traversal if test(prim))

    def lights(self) -> bool:
        """Some light (a prim with UsdLux's LightAPI), or one of its ancestors, may vary."""
        return self._of_type(lambda prim: prim.HasAPI(UsdLux.LightAPI))

    def visibility(self) -> bool:
        """Some prim's visibility may vary: which meshes are drawn may change from time to time
        (purposes are uniform and activation is not time-varying)."""
        traversal = Usd.PrimRange.Stage(self.stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        return any(_might_vary(prim.GetAttribute(UsdGeom.Tokens.visibility)) for prim in traversal)

    def cameras(self) -> bool:
        """Some camera, or one of its ancestors, may vary."""
        return self._of_type(lambda prim: prim.IsA(UsdGeom.Camera))


def _might_vary(attribute: Usd.Attribute) -> bool:
    return bool(attribute) and attribute.ValueMightBeTimeVarying()


def time_key(time) -> float | None:
    """A time as a cache key: None for the default time, else the time code's value."""
    code = time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(time)
    return None if code.IsDefault() else code.GetValue()


#: Up to this many prims, ``is_time_sampled`` asks the attributes directly (measured on the shared
#: assets: cheaper there than the layers' specs; the vehicle kit's full assets have ~90, DrawModes ~600).
_FEW_PRIMS = 64

#: Prim-spec fields that bring value clips (their layers are opened lazily, so not among the used layers yet).
_CLIP_FIELDS = ("clips", "clipSets")
#: Attribute-spec field of a spline (``Sdf.Layer.ListAllTimeSamples`` does not list its knots).
_SPLINE_FIELD = "spline"


def _layer_may_animate(layer: Sdf.Layer) -> bool:
    """The layer holds a time sample, a spline or value-clip metadata (else no value it
    contributes can vary over time)."""
    if layer.ListAllTimeSamples():
        return True
    found = []

    def visit(path: Sdf.Path) -> None:
        if found:
            return
        if path.IsPropertyPath():  # most paths: asked first (a property path is never a prim path)
            spec = layer.GetAttributeAtPath(path)
            if spec is not None and spec.HasInfo(_SPLINE_FIELD):
                found.append(path)
        elif path.IsPrimPath() or path.IsPrimVariantSelectionPath():
            spec = layer.GetPrimAtPath(path)
            if spec is not None and (spec.HasInfo(_CLIP_FIELDS[0]) or spec.HasInfo(_CLIP_FIELDS[1])):
                found.append(path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return bool(found)


def is_time_sampled(stage: Usd.Stage) -> bool:
    """Some attribute of the stage (instance proxies included) might vary over time: time
    samples, splines or value clips (``ValueMightBeTimeVarying``).

    On a large stage the common negative is answered from the layers first: when no layer the
    stage uses holds a time sample, a spline or clip metadata, no attribute can vary (exact: it
    needs no composition). Otherwise, and on a small stage (asking its few attributes costs less
    than visiting every spec of its layers, unselected variants included), each attribute is
    asked, since a stronger default hides weaker samples and a single sample does not vary.
    """
    traversal = iter(Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
    prims = list(itertools.islice(traversal, _FEW_PRIMS + 1))  # enough to tell a large stage (the rest only if asked)
    if len(prims) > _FEW_PRIMS and not any(_layer_may_animate(layer) for layer in stage.GetUsedLayers()):
        return False
    return any(attribute.ValueMightBeTimeVarying() for prim in itertools.chain(prims, traversal) for attribute in prim.GetAttributes())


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
