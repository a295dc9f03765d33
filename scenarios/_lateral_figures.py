"""The figures a lateral study measures for each source (the linear model, each engine), and how
to read each one from the study's document (:mod:`._lateral_study`); light, so that verdicts can
use it without loading the study's derive/ imports."""

from __future__ import annotations

LATERAL_FIGURES = (
    (
        "yaw_damping",
        "yaw damping (peak ratio)",
        "",
        lambda document, source: (document["yaw_damping"].get(source) or {}).get("damping_ratio"),
    ),
    (
        "rearward_amplification",
        "rearward amplification",
        "",
        lambda document, source: document["rearward_amplification"].get(source),
    ),
    (
        "rearward_amplification_yaw_rate",
        "rearward amplification (yaw rate)",
        "",
        lambda document, source: document["rearward_amplification_yaw_rate"].get(source),
    ),
    ("offtracking_m", "offtracking", "m", lambda document, source: document["offtracking_m"].get(source)),
)
"""(document key, name in words, unit, (document, source) -> the figure or None) per measure."""
