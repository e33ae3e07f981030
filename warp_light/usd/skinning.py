"""UsdSkel: skinned meshes are lit in their skinned pose, as usdview draws them.

usdview skins on the GPU (usdSkelImaging); warp-light bakes the same deformation with
UsdSkel's own reference implementation, ``UsdSkel.BakeSkinning`` (pxr/usd/usdSkel/bakeSkinning.cpp:
linear blend or dual-quaternion skinning of points and normals, rigid deformations as
transforms), into a temporary anonymous layer inserted under the stage's session layer for
the duration of the shading. The mesh reader then sees skinned points (and normals, where
authored) and transforms; nothing of the bake reaches the output, and the stage is restored.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

from pxr import Gf, Sdf, Usd, UsdSkel

__all__ = ["skinned_pose", "skel_roots"]

Warn = Callable[[str], None]


def skel_roots(stage: Usd.Stage) -> list[Usd.Prim]:
    """The stage's SkelRoot prims that hold a skinned mesh (a prim bound to a Skeleton)."""
    roots = []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if prim.IsA(UsdSkel.Root):
            cache = UsdSkel.Cache()
            root = UsdSkel.Root(prim)
            cache.Populate(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
            if any(binding.GetSkinningTargets() for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)):
                roots.append(prim)
    return roots


@contextmanager
def skinned_pose(stage: Usd.Stage, warn: Warn | None = None) -> Iterator[int]:
    """Within the context, every skinned mesh of ``stage`` shows its skinned pose.

    Args:
        stage: the composed stage (restored on exit).
        warn: receives one line when UsdSkel cannot bake a SkelRoot (its meshes keep their rest pose).

    Yields:
        The number of SkelRoots baked (0: nothing to do, the stage is untouched).
    """
    roots = skel_roots(stage)
    if not roots:
        yield 0
        return
    # every time sample of the animation: BakeSkinning bakes at the samples in its interval,
    # and a time between two samples then interpolates the baked poses (exact for translations
    # and scales, which linear blend skinning is linear in; rotations are slerped by usdview)
    interval = Gf.Interval.GetFullInterval()
    layer = Sdf.Layer.CreateAnonymous("warp-light-skinning")
    session = stage.GetSessionLayer()
    session.subLayerPaths.insert(0, layer.identifier)
    baked = 0
    try:
        with Usd.EditContext(stage, Usd.EditTarget(layer)):
            for prim in roots:
                if UsdSkel.BakeSkinning(UsdSkel.Root(prim), interval):
                    baked += 1
                elif warn is not None:
                    warn(f"{prim.GetPath()}: UsdSkel could not bake this SkelRoot's skinning; its meshes are lit in their rest pose")
        yield baked
    finally:
        identifiers = list(session.subLayerPaths)
        if layer.identifier in identifiers:
            session.subLayerPaths.remove(layer.identifier)
