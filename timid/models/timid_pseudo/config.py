"""The variants of the normal-only TIMID: which pseudo-mistakes it synthesises (no torch here)."""

from __future__ import annotations

#: Variant -> the synthesis kinds it draws from (one per pseudo-mistake, uniformly).
KINDS: dict[str, tuple[str, ...]] = {
    "mixed": ("reorder", "overlap"),
    "reorder": ("reorder",),
    "overlap": ("overlap",),
}
VARIANTS = tuple(KINDS)
