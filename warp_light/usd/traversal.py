"""Which meshes usdview draws: the traversal behind ``usd.stage.iter_mesh_prims``.

The "Meshes" clause of docs/usd-to-gl.md, after usdImaging's population traversal
(pxr/usdImaging/usdImaging/delegate.cpp with primAdapter.cpp, pointInstancerAdapter.cpp)
and usdview's default view settings (pxr/usdImaging/usdviewq/viewSettingsDataModel.py):

* Active, loaded, defined prims, instance proxies included (``Usd.PrimDefaultPredicate``
  with ``Usd.TraverseInstanceProxies``), whose computed visibility is not ``invisible``.
* Purpose: a mesh is drawn when its computed purpose (``UsdGeom.Imageable.ComputePurpose``,
  inherited from ancestors) is one of ``purposes``. usdview's defaults are ``default`` and
  ``proxy`` (displayGuide False, displayProxy True, displayRender False), so neither guides
  nor render-purpose geometry is drawn by default.
* The subtree of a typed prim that is not a ``UsdGeom.Imageable`` (a Material, a Shader, a
  UsdSkel SkelAnimation...) is not drawn (``UsdImagingPrimAdapter::ShouldCullSubtree``).
* The subtree of a ``UsdGeom.PointInstancer`` is not drawn as itself
  (``UsdImagingPointInstancerAdapter::ShouldCullChildren``): its prototypes appear only as
  instances. warp-light does not shade per instance (the output writes one colour per
  prototype vertex, which every instance shares), so those meshes are skipped with one
  warning per instancer.
"""

from __future__ import annotations

from typing import Callable, Iterable, Iterator

from pxr import Usd, UsdGeom

__all__ = ["PURPOSES", "DEFAULT_PURPOSES", "drawn_mesh_prims", "parse_purposes", "instances_above"]

Warn = Callable[[str], None]

#: UsdGeom's purposes.
PURPOSES = ("default", "render", "proxy", "guide")

#: What usdview draws by default (viewSettingsDataModel.py: displayGuide False,
#: displayProxy True, displayRender False; "default" is always drawn).
DEFAULT_PURPOSES = ("default", "proxy")


def parse_purposes(text: str | Iterable[str] | None) -> tuple[str, ...]:
    """``"default,proxy"`` (or a sequence of names) -> a tuple of purposes; None: the defaults.

    Raises:
        ValueError: an unknown purpose, or none at all.
    """
    if text is None:
        return DEFAULT_PURPOSES
    names = [name.strip() for name in (text.split(",") if isinstance(text, str) else text)]
    names = [name for name in names if name]
    unknown = [name for name in names if name not in PURPOSES]
    if unknown or not names:
        raise ValueError(f"purposes must be a comma-separated list of {', '.join(PURPOSES)}, got {text!r}")
    return tuple(dict.fromkeys(names))


def _is_culled_subtree(prim: Usd.Prim) -> bool:
    """usdImaging's ShouldCullSubtree: a typed prim that is not imageable."""
    return bool(prim.GetTypeName()) and not prim.IsA(UsdGeom.Imageable)


def _kind(prim: Usd.Prim) -> str:
    """What the traversal does with a prim, from its type alone: "instancer" (a PointInstancer),
    "culled" (a non-imageable typed prim), "mesh", or "other"."""
    if prim.IsA(UsdGeom.PointInstancer):
        return "instancer"
    if _is_culled_subtree(prim):
        return "culled"
    return "mesh" if prim.IsA(UsdGeom.Mesh) else "other"


def drawn_mesh_prims(
    stage: Usd.Stage,
    time: Usd.TimeCode,
    *,
    purposes: Iterable[str] = DEFAULT_PURPOSES,
    warn: Warn | None = None,
    file: str = "",
) -> Iterator[Usd.Prim]:
    """Every UsdGeom.Mesh usdview draws as itself at ``time`` (module docstring), in traversal order.

    Args:
        stage: the composed stage.
        time: the time code (visibility may vary).
        purposes: the purposes drawn (``DEFAULT_PURPOSES``: usdview's defaults).
        warn: receives one line per PointInstancer whose prototype meshes are skipped.
        file: the stage's file, for the messages.
    """
    wanted = frozenset(purposes)
    prefix = f"{file}: " if file else ""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    iterator = iter(Usd.PrimRange(stage.GetPseudoRoot(), predicate))
    # type name -> _kind: on one stage a type name always means the same schema (the pseudo-root,
    # typeless, is "other")
    kinds: dict[str, str] = {}
    for prim in iterator:
        type_name = prim.GetTypeName()
        kind = kinds.get(type_name)
        if kind is None:
            kind = kinds[type_name] = _kind(prim)
        if kind == "other":
            continue
        if kind == "instancer":
            iterator.PruneChildren()
            meshes = sum(1 for p in Usd.PrimRange(prim, predicate) if p.IsA(UsdGeom.Mesh))
            if meshes and warn is not None:
                warn(f"{prefix}{prim.GetPath()}: a PointInstancer: its {meshes} prototype mesh(es) are not shaded "
                     "(usdview draws them only as instances, and per-instance colours cannot be written onto the "
                     "shared prototypes)")
            continue
        if kind == "culled":
            iterator.PruneChildren()
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        if str(imageable.ComputePurpose()) not in wanted:
            continue
        yield prim


def instances_above(stage: Usd.Stage, mesh_paths: Iterable[str]) -> list[str]:
    """The instance prims (``IsInstance``) above the given instance-proxy mesh paths, each once:
    the prims the writer makes non-instanceable so that their meshes carry their own colours."""
    found: dict[str, None] = {}
    for path in mesh_paths:
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsInstanceProxy():
            continue
        parent = prim.GetParent()
        while parent and not parent.IsPseudoRoot():
            if parent.IsInstance():
                found.setdefault(str(parent.GetPath()), None)
            parent = parent.GetParent()
    return list(found)
