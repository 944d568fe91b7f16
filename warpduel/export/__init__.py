"""Exporters: a bout as USD, BVH, a viser replay, a preview."""

from __future__ import annotations

from pathlib import Path

# What a bout's export takes per recorded frame (two 20-link characters), measured on boxing bouts
# of imitation players (bench/results/cpu-2026-12-24/session27/export_sizes.md) and rounded up by
# about half: what `fight` checks the disk for before it plays the bout.
EXPORT_BYTES_PER_FRAME = {".usda": 8_000, ".usd": 2_800, ".usdc": 2_800, ".bvh": 2_000, ".viser": 3_300}
EXPORT_FIXED_BYTES = {".viser": 1_000_000}  # the replay's page, less its frames
SKELETON_FACTOR = 2.2  # --skeleton adds a UsdSkel animation beside the rigid links


def export_bytes(path: Path, frames: int, skeleton: bool = False) -> int:
    """About how many bytes exporting ``frames`` frames of a bout to ``path`` writes (all its files)."""
    suffix = path.suffix.lower()
    per_frame = EXPORT_BYTES_PER_FRAME[suffix] * (SKELETON_FACTOR if skeleton else 1.0)
    return int(per_frame * frames) + EXPORT_FIXED_BYTES.get(suffix, 0)
