"""Colours shared by every figure, so a behaviour or an outcome looks the same everywhere.

Algorithm colours live with the algorithms (`lcil.registry`).
"""

from __future__ import annotations

from collections.abc import Mapping

BEHAVIOR_COLORS: Mapping[str, str] = {
    "multi/straight_to_roundabout": "#1f77b4",
    "multi/right_at_krucza": "#ff7f0e",
    "multi/left_at_krucza": "#2ca02c",
    "multi/uturn_at_krucza": "#d62728",
    "multi/roundabout_first_exit": "#9467bd",
    "multi/roundabout_second_exit": "#8c564b",
    "composite/u_shape": "#e377c2",
    "composite/second_right": "#17becf",
    "ambiguous/second_left": "#3cb521",  # the thesis draws the ambiguous behaviour (light) green
}
"""One colour per behaviour id."""

COLLECTION_COLORS: Mapping[str, str] = {"multi": "#1f5fbf", "composite": "#d1495b", "ambiguous": "#6a3d9a"}
"""One colour per behaviour collection (the thesis separates collections by colour)."""

OUTCOME_COLORS: Mapping[str, str] = {
    "success": "#1a9850",
    "wrong_branch": "#f46d43",
    "off_road": "#d73027",
    "stalled": "#762a83",
    "timeout": "#878787",
}
"""One colour per closed-loop outcome."""


def short_behavior(bid: str) -> str:
    """`composite/u_shape` → `u_shape` (legend text)."""
    return bid.split("/", 1)[-1]
