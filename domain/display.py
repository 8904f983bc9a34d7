"""What the pages and the cab screen show, defined once and served to them in their
configuration: the μ classes of the legend (names for what μ means), segment kind labels.

μ classes: the report (§3.1, Table 3.1) measures bare asphalt, dry or wet, at about the
same μ (wet asphalt reads like dry), so a class above the applicator threshold is not
"wet": it is road with good grip or somewhat reduced grip (slush, thin snow). Below the
threshold the road is slippery (packed snow) and below 0.2 it is ice.
"""

from __future__ import annotations

from typing import Any

from domain.units import UnitSystem, display_units
from domain.vocabulary import SegmentKind

ICE_MU = 0.2
GOOD_GRIP_MU = 0.6

NO_DATA_COLOR = "#9aa0a6"
"""grey: no reading in the window"""

SEGMENT_LABELS: dict[SegmentKind, str] = {
    SegmentKind.CURVE: "Curve",
    SegmentKind.GRADE: "Grade",
    SegmentKind.STOP_SIGN: "Stop sign",
    SegmentKind.TRAFFIC_LIGHT: "Traffic light",
    SegmentKind.BRIDGE: "Bridge",
    SegmentKind.INTERSECTION: "Intersection",
    SegmentKind.WIND_DRIFT: "Wind drift",
    SegmentKind.CUSTOM: "Custom",
}

POINT_KINDS = (
    SegmentKind.STOP_SIGN,
    SegmentKind.TRAFFIC_LIGHT,
    SegmentKind.BRIDGE,
    SegmentKind.INTERSECTION,
)
"""kinds marked at a point (drawn with an icon), the others along a stretch"""


def mu_classes(threshold: float) -> list[dict[str, Any]]:
    """The legend's classes, best grip first; a reading is in the first class whose
    ``min_mu`` it reaches (the last has none)."""
    return [
        {
            "key": "good",
            "label": "good grip (bare road, dry or wet)",
            "short": "good grip",
            "min_mu": GOOD_GRIP_MU,
            "color": "#1a9850",
        },
        {
            "key": "reduced",
            "label": "reduced grip (slush, thin snow)",
            "short": "reduced grip",
            "min_mu": threshold,
            "color": "#a6d96a",
        },
        {
            "key": "slippery",
            "label": "slippery (packed snow): applicator on",
            "short": "slippery",
            "min_mu": ICE_MU,
            "color": "#f46d43",
        },
        {"key": "ice", "label": "ice", "short": "ICE", "min_mu": None, "color": "#7b0a2a"},
    ]


def display_config(threshold: float, units: UnitSystem) -> dict[str, Any]:
    """The display constants a page or the cab screen gets in its configuration."""
    return {
        "mu_threshold": threshold,
        "mu_classes": mu_classes(threshold),
        "no_data_color": NO_DATA_COLOR,
        "segment_labels": {k.value: v for k, v in SEGMENT_LABELS.items()},
        "point_kinds": [k.value for k in POINT_KINDS],
        "units": display_units(units),
    }
