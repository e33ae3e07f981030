"""The USD files tests walk over: every file of ../shared/assets (roots and the files they
reference, each a stage of its own) and the sample scenes, for tests and tools only."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
ASSETS = REPO.parent / "shared" / "assets"
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def asset_and_scene_files() -> list[Path]:
    """Every USD file under ASSETS (sorted; none if the folder is absent), then scenes/*.usda."""
    assets = sorted(p for p in ASSETS.rglob("*.usd*") if p.suffix in USD_SUFFIXES) if ASSETS.is_dir() else []
    return assets + sorted((REPO / "scenes").glob("*.usda"))
