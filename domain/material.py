"""De-icing material: the spread rate's unit and bounds, defined once for the truck's
upload (a spreader controller may report the rate it applies) and the server (an admin
sets a truck's rate per material).

A spread rate is kilograms of material per lane-kilometre: the mass one pass leaves on one
lane of road one kilometre long. Material laid by a pass is ``rate × lanes × length``,
where ``lanes`` is how many lanes one pass covers (a spinner may throw over more than one).
"""

from __future__ import annotations

SPREAD_RATE_MAX_KG_PER_LANE_KM = 2000.0
"""Largest plausible spread rate (about 7,100 lb per lane-mile; sand for ice runs at a
fraction of it): a larger number is a unit mistake, refused with a 422."""
LANES_MAX = 8.0
"""Most lanes one pass may be said to cover."""
MATERIAL_NAME_PATTERN = r"^[A-Za-z0-9_. /+-]+$"
"""A material's name (``salt``, ``sand/salt 7:1``, ``brine``): shown in pages and CSV."""
