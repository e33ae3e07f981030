"""`warp-light shade` on every USD file of the shared real assets (issue 13): exit 0, finite
colours in [0, 1], and no mesh that usdview draws left without colours unless a warning names it.

The assets (usd-wg: Vehicles, Teapot, RoughnessTest, AlphaBlendSortTest) live in shared/ beside
the clone (CI has it there too; /work/shared in this workplace); the tests are skipped only when
it is absent. "What usdview draws" is re-derived here independently of usd/traversal.py:
visible Mesh prims of default or proxy purpose (viewSettingsDataModel.py's defaults), outside
PointInstancer subtrees and typed non-imageable prims (usdImaging's population traversal).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warp_light.cli import main

_REPO = Path(__file__).resolve().parents[2]
ASSETS = next((c for c in (_REPO.parent / "shared" / "assets", Path("/work/shared/assets")) if c.is_dir()),
              _REPO.parent / "shared" / "assets")
FILES = sorted(p for p in ASSETS.rglob("*.usd*") if p.suffix in (".usd", ".usda", ".usdc", ".usdz")) if ASSETS.is_dir() else []

pytestmark = pytest.mark.skipif(not ASSETS.is_dir(), reason="shared/assets is beside the clone (CI); absent here")


def drawn_meshes(stage: Usd.Stage) -> list[str]:
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    found, iterator = [], iter(Usd.PrimRange(stage.GetPseudoRoot(), predicate))
    for prim in iterator:
        if prim.IsA(UsdGeom.PointInstancer) or (prim.GetTypeName() and not prim.IsA(UsdGeom.Imageable)):
            iterator.PruneChildren()
            continue
        if prim.IsA(UsdGeom.Mesh):
            imageable = UsdGeom.Imageable(prim)
            if imageable.ComputeVisibility() != UsdGeom.Tokens.invisible and imageable.ComputePurpose() in ("default", "proxy"):
                found.append(str(prim.GetPath()))
    return found


def test_the_assets_are_there():
    assert len(FILES) >= 50  # Vehicles alone has 44 files


@pytest.mark.parametrize("asset", FILES, ids=[str(p.relative_to(ASSETS)) for p in FILES])
def test_shade_exits_0_with_finite_colours_on_every_drawn_mesh(asset, tmp_path, capsys):
    output = tmp_path / "lit.usda"
    status = main(["shade", str(asset), "-o", str(output)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "Traceback" not in captured.err
    lit = Usd.Stage.Open(str(output))
    for path in drawn_meshes(Usd.Stage.Open(str(asset))):
        written = lit.GetRootLayer().GetAttributeAtPath(f"{path}.primvars:displayColor")  # in the output layer itself
        if written is None:
            assert path in captured.err, f"{path}: drawn by usdview, not shaded, and no warning names it"
            continue
        colors = np.asarray(UsdGeom.PrimvarsAPI(lit.GetPrimAtPath(path)).GetPrimvar("displayColor").Get(), dtype=np.float64)
        assert colors.size and np.isfinite(colors).all() and colors.min() >= 0.0 and colors.max() <= 1.0, path
