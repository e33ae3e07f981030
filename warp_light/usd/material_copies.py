"""Materials that are copies of one another: one walk of the shader network for all of them.

An asset library references the same material file many times (the Vehicles kit: each wheel
has its own reference to ``red.usda``; DrawModes: 35 teapots with 2 Materials each). Two
Materials compose alike when every prim under them is built from the same specs with the same
layer offsets, so the second takes the first's ``SurfaceInputs`` with its own paths instead of
walking its network again.

The spec stacks are a key only when the specs say nothing that depends on where they are
composed; ``portable`` checks that once per key, on the specs themselves: every connection and
relationship target stays inside the Material's own site (so it maps under each copy's path
alike), no composition arc is authored below the Material (its descendants come from the same
nodes as it), no value clips; and, once per stage,
no layer relocates paths or has expression variables (an asset path's expression could then
evaluate differently). Value clips authored above a copy reach it too: ``clipped`` checks its
ancestors.
"""

from __future__ import annotations

from pxr import Usd

__all__ = ["spec_key", "portable", "clipped", "stage_allows"]

#: Prim-spec fields of composition arcs and value clips.
_ARC_FIELDS = ("references", "payload", "inheritPaths", "specializes", "variantSetNames")
_CLIP_FIELDS = ("clips", "clipSets")


_EVERY_PRIM = Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)


def spec_key(material_prim: Usd.Prim) -> tuple:
    """Every prim at or under the Material (inactive ones too) with its spec stack and layer
    offsets, strongest first: equal keys mean the same specs (spec handles compare and hash by
    layer and path, which also place each prim; a LayerOffset hashes by identity, so its numbers
    are taken)."""
    parts: list = []
    pending = [material_prim]
    while pending:
        prim = pending.pop()
        parts.extend((spec, offset.offset, offset.scale) for spec, offset in prim.GetPrimStackWithLayerOffsets())
        parts.append(None)  # the end of one prim's stack
        pending.extend(prim.GetFilteredChildren(_EVERY_PRIM))
    return tuple(parts)


def portable(material_prim: Usd.Prim) -> bool:
    """The specs under the Material compose the same way wherever they are referenced from
    (module docstring); read from the specs of ``material_prim``'s own subtree."""
    pending = [(material_prim, 0)]
    while pending:
        prim, depth = pending.pop()
        for spec in prim.GetPrimStack():
            fields = set(spec.ListInfoKeys())
            if not fields.isdisjoint(_CLIP_FIELDS) or (depth and not fields.isdisjoint(_ARC_FIELDS)):
                return False
            # the Material's own site in this spec's namespace: targets are authored without the
            # variant selections of the spec's path (a variant arc maps paths as they are)
            site = spec.path.StripAllVariantSelections()
            for _ in range(depth):
                site = site.GetParentPath()
            for prop in spec.properties:
                if prop.HasInfo("connectionPaths"):
                    targets = prop.connectionPathList.GetAddedOrExplicitItems()
                elif prop.HasInfo("targetPaths"):
                    targets = prop.targetPathList.GetAddedOrExplicitItems()
                else:
                    continue
                if not all(target.HasPrefix(site) for target in targets):
                    return False
        pending.extend((child, depth + 1) for child in prim.GetFilteredChildren(_EVERY_PRIM))
    return True


def clipped(prim: Usd.Prim, known: dict) -> bool:
    """Value clips are authored on ``prim`` or an ancestor (memoized in ``known`` by path)."""
    if not prim or prim.IsPseudoRoot():
        return False
    path = prim.GetPath()
    if path not in known:
        known[path] = (prim.HasAuthoredMetadata("clips") or prim.HasAuthoredMetadata("clipSets")
                       or clipped(prim.GetParent(), known))
    return known[path]


def stage_allows(stage: Usd.Stage) -> bool:
    """No layer of the stage relocates paths or defines expression variables."""
    return not any(layer.relocates or layer.expressionVariables for layer in stage.GetUsedLayers())
