"""Our curves against OpenCascade's Geom_BSplineCurve (a second implementation)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from occ_oracle import occ_curve, occ_d2
from strategies import curves

import geometry


@settings(max_examples=80)
@given(curves(dims=(3,), rational=None, max_degree=8, clamped=None))
def test_points_and_derivatives_match_opencascade(curve: geometry.BSplineCurve) -> None:
    occ = occ_curve(curve)
    a, b = curve.domain
    t = np.linspace(a, b, 37)
    # D1 and D2 jump at knots of high multiplicity; compare them off the knots
    off_knots = t[np.min(np.abs(t[:, None] - curve.knots[None, :]), axis=1) > 1e-9]
    ours = curve.derivatives(t, 2)
    theirs = np.array([occ_d2(occ, x) for x in t])
    size = [max(1.0, float(np.max(np.abs(theirs[:, k])))) for k in range(3)]
    np.testing.assert_allclose(ours[0], theirs[:, 0], rtol=0, atol=1e-12 * size[0])
    mask = np.isin(t, off_knots)
    np.testing.assert_allclose(ours[1][mask], theirs[mask, 1], rtol=0, atol=1e-10 * size[1])
    np.testing.assert_allclose(ours[2][mask], theirs[mask, 2], rtol=0, atol=1e-8 * size[2])


def test_circle_matches_opencascade() -> None:
    ring = geometry.circle((1.0, -2.0, 0.5), 3.0, (1.0, 2.0, 2.0))
    occ = occ_curve(ring)
    t = np.linspace(0, 1, 257)
    ours = ring.derivatives(t, 2)
    theirs = np.array([occ_d2(occ, x) for x in t])
    np.testing.assert_allclose(ours[0], theirs[:, 0], rtol=0, atol=1e-13 * 4)
    mask = np.min(np.abs(t[:, None] - ring.knots[None, :]), axis=1) > 1e-9
    np.testing.assert_allclose(ours[1][mask], theirs[mask, 1], rtol=0, atol=1e-11 * 30)
