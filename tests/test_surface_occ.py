"""Our surfaces against OpenCascade's Geom_BSplineSurface (a second, independent implementation)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from test_surface_oracle import occ_d1, occ_surface, random_surface, scale, surfaces

from geometry import BSplineSurface

#: points agree to this relative to the net's size; first derivatives (larger, and summed
#: differently) to 1e-10 relative to their own size
POINT_RTOL = 1e-12
D1_RTOL = 1e-10


def compare(surface: BSplineSurface, u: np.ndarray, v: np.ndarray) -> None:
    occ = occ_surface(surface)
    theirs = np.array([occ_d1(occ, x, y) for x, y in zip(u, v)])
    ours = surface.derivatives(u, v, 1)
    np.testing.assert_allclose(ours[0, 0], theirs[:, 0], rtol=0, atol=POINT_RTOL * scale(surface))
    np.testing.assert_allclose(surface.evaluate(u, v), theirs[:, 0], rtol=0, atol=POINT_RTOL * scale(surface))
    # derivatives jump across knots of high multiplicity: compare off the knots
    off = (np.min(np.abs(u[:, None] - surface.knots_u[None]), axis=1) > 1e-9) & (
        np.min(np.abs(v[:, None] - surface.knots_v[None]), axis=1) > 1e-9
    )
    for k, (ders, column) in enumerate(((ours[1, 0], 1), (ours[0, 1], 2))):
        size = max(1.0, float(np.max(np.abs(theirs[off, column])))) if np.any(off) else 1.0
        np.testing.assert_allclose(ders[off], theirs[off, column], rtol=0, atol=D1_RTOL * size, err_msg=f"D1 {k}")


@settings(max_examples=60)
@given(surfaces(max_degree=6, rational=None, clamped=None))
def test_random_surfaces_match_opencascade_d0_and_d1(surface: BSplineSurface) -> None:
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    rng = np.random.default_rng(surface.n_control_u * 31 + surface.n_control_v)
    u = np.concatenate((rng.uniform(a, b, 25), [a, b, a, b]))
    v = np.concatenate((rng.uniform(c, d, 25), [c, c, d, d]))
    compare(surface, u, v)


def test_seeded_rational_bicubic_matches_opencascade_on_a_dense_grid() -> None:
    surface = random_surface(np.random.default_rng(20261213), degrees=(3, 3), counts=(20, 20))
    t = np.linspace(0, 1, 41)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    compare(surface, uu.reshape(-1), vv.reshape(-1))
    occ = occ_surface(surface)
    grid = surface.evaluate_grid(t, t)
    theirs = np.array([[occ_d1(occ, x, y)[0] for y in t] for x in t])
    np.testing.assert_allclose(grid, theirs, rtol=0, atol=POINT_RTOL * scale(surface))


def test_lecture_biquadratic_surface_with_heavy_weights() -> None:
    # knots {0,0,0,1/3,2/3,1,1,1} both ways (5 x 5 control points); weights w11 = w12 = w21 = w22 = 10
    # (0-based indices), the rest 1: the surface is pulled hard towards those four control points.
    knots = [0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1]
    x, y = np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij")
    z = np.zeros((5, 5))
    z[1:4, 1:4] = [[1, 2, 1], [2, 4, 2], [1, 2, 1]]
    net = np.stack((x, y, z), axis=2)
    weights = np.ones((5, 5))
    weights[1, 1] = weights[1, 2] = weights[2, 1] = weights[2, 2] = 10.0
    surface = BSplineSurface(2, 2, knots, knots, net, weights)
    t = np.linspace(0, 1, 31)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    compare(surface, uu.reshape(-1), vv.reshape(-1))
    # the heavy weights pull the surface towards the heavy control points: in the first span's middle
    # (1/6, 1/6), where N_0, N_1, N_2 are non-zero, it lies much closer to their centroid than the
    # B-spline does. (At the knot (1/3, 1/3) only the four heavy points are active, their equal
    # weights cancel, and the two surfaces meet.)
    plain = BSplineSurface(2, 2, knots, knots, net)
    centroid = net[1:3, 1:3].reshape(-1, 3).mean(axis=0)
    heavy = surface.evaluate(1 / 6, 1 / 6)
    assert np.linalg.norm(heavy - centroid) < 0.7 * np.linalg.norm(plain.evaluate(1 / 6, 1 / 6) - centroid)
    np.testing.assert_allclose(surface.evaluate(1 / 3, 1 / 3), plain.evaluate(1 / 3, 1 / 3), rtol=0, atol=1e-14 * 5)
    # a NURBS with all weights equal is the B-spline
    uniform = BSplineSurface(2, 2, knots, knots, net, np.full((5, 5), 10.0))
    np.testing.assert_allclose(uniform.evaluate(uu, vv), plain.evaluate(uu, vv), rtol=0, atol=1e-14 * 5)
