"""Tolerances and limits of the kernel, documented in one place.

Relative tolerances are scaled by the size of what they compare (the knot
vector's extent, the data's bounding box), because an absolute epsilon means
nothing for knots in the thousands or coordinates in micrometres.
"""

from __future__ import annotations

#: Highest degree accepted. OpenCascade's ``Geom_BSplineCurve::MaxDegree()``
#: is 25; a higher degree could not leave Knotwork as STEP or IGES.
MAX_DEGREE = 25

#: Two knots closer than ``KNOT_RTOL * scale`` are the same knot, where scale
#: is the largest of ``|knots[0]|``, ``|knots[-1]|`` and the vector's length.
#: Ten times above double rounding of a few arithmetic steps.
KNOT_RTOL = 1e-12

#: Parameters outside the domain by at most ``DOMAIN_RTOL`` times the domain's
#: length are clamped onto it (rounding in the caller's arithmetic); farther
#: ones are refused.
DOMAIN_RTOL = 1e-12

#: Consecutive data points closer than ``POINT_RTOL`` times the data's extent
#: are duplicates: chord-length and centripetal parameters would repeat.
POINT_RTOL = 1e-12

#: End points of consecutive Bezier pieces must agree to ``JOIN_RTOL`` times
#: the extent of the control points to be joined.
JOIN_RTOL = 1e-9

#: Default largest change of shape (in model units) allowed by knot removal.
REMOVE_KNOT_TOLERANCE = 1e-9

#: Parameter counts at or above this run on all cores; smaller batches stay
#: on the calling thread, where the thread start-up would cost more than it saves.
PARALLEL_MIN_POINTS = 20_000
