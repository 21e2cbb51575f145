"""Shared oracles for the surface tests: OpenCascade's Geom_BSplineSurface, the recursive
definition, and Hypothesis strategies for valid random surfaces.

A separate, minimal conversion (written for the tests, independent of the
service's OpenCascade bridge). The module holds a few self-checks of the
helpers themselves.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from OCP.Geom import Geom_BSplineSurface
from OCP.gp import gp_Pnt, gp_Vec
from OCP.TColgp import TColgp_Array2OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal
from oracles import naive_basis
from strategies import knot_vectors

import geometry
from geometry import BSplineSurface


def _reals(values: np.ndarray) -> TColStd_Array1OfReal:
    array = TColStd_Array1OfReal(1, len(values))
    for i, x in enumerate(values, start=1):
        array.SetValue(i, float(x))
    return array


def _ints(values: np.ndarray) -> TColStd_Array1OfInteger:
    array = TColStd_Array1OfInteger(1, len(values))
    for i, x in enumerate(values, start=1):
        array.SetValue(i, int(x))
    return array


def occ_surface(surface: BSplineSurface) -> Geom_BSplineSurface:
    """The same surface as OpenCascade's ``Geom_BSplineSurface`` (1-based arrays, distinct knots)."""
    assert surface.dim == 3
    ku, mu = geometry.distinct_knots(surface.knots_u)
    kv, mv = geometry.distinct_knots(surface.knots_v)
    nu, nv = surface.n_control_u, surface.n_control_v
    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*map(float, surface.control_points[i, j])))
    args = (_reals(ku), _reals(kv), _ints(mu), _ints(mv), surface.degree_u, surface.degree_v, False, False)
    if surface.weights is None:
        return Geom_BSplineSurface(poles, *args)
    weights = TColStd_Array2OfReal(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            weights.SetValue(i + 1, j + 1, float(surface.weights[i, j]))
    return Geom_BSplineSurface(poles, weights, *args)


def occ_d1(occ: Geom_BSplineSurface, u: float, v: float) -> np.ndarray:
    """``[S, S_u, S_v]`` from OpenCascade, ``(3, 3)``."""
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    occ.D1(float(u), float(v), p, du, dv)
    return np.array([[p.X(), p.Y(), p.Z()], [du.X(), du.Y(), du.Z()], [dv.X(), dv.Y(), dv.Z()]])


def naive_surface(surface: BSplineSurface, u: float, v: float) -> np.ndarray:
    """``S(u, v)`` from the recursive Cox-de Boor basis in both directions (no shared code)."""
    bu = naive_basis(surface.degree_u, surface.knots_u, surface.n_control_u, u)
    bv = naive_basis(surface.degree_v, surface.knots_v, surface.n_control_v, v)
    w = np.ones((surface.n_control_u, surface.n_control_v)) if surface.weights is None else surface.weights
    basis = np.outer(bu, bv) * w
    return np.einsum("ij,ijd->d", basis, surface.control_points) / basis.sum()


def scale(surface: BSplineSurface) -> float:
    return max(1.0, float(np.max(np.abs(surface.control_points))))


@st.composite
def surfaces(
    draw: st.DrawFn,
    max_degree: int = 5,
    rational: bool | None = None,
    clamped: bool | None = True,
    dim: int | tuple[int, ...] = 3,
    degree: int | None = None,
) -> BSplineSurface:
    """Valid random surfaces: degrees 1..max_degree (or both ``degree``), repeated interior knots, random weights."""
    pu = degree or draw(st.integers(1, max_degree))
    pv = degree or draw(st.integers(1, max_degree))
    nu = draw(st.integers(pu + 1, pu + 6))
    nv = draw(st.integers(pv + 1, pv + 6))
    is_clamped = draw(st.booleans()) if clamped is None else clamped
    ku = draw(knot_vectors(pu, nu, is_clamped))
    kv = draw(knot_vectors(pv, nv, is_clamped))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    size = draw(st.sampled_from(dim)) if isinstance(dim, tuple) else dim
    points = rng.uniform(-10.0, 10.0, (nu, nv, size))
    is_rational = draw(st.booleans()) if rational is None else rational
    weights = rng.uniform(0.2, 5.0, (nu, nv)) if is_rational else None
    return BSplineSurface(pu, pv, ku, kv, points, weights)


def random_surface(
    rng: np.random.Generator, degrees: tuple[int, int] = (3, 3), counts: tuple[int, int] = (6, 7), rational: bool = True
) -> BSplineSurface:
    """A seeded random clamped surface with uneven interior knots."""
    (pu, pv), (nu, nv) = degrees, counts

    def knots(n: int, p: int) -> np.ndarray:
        return np.concatenate((np.zeros(p + 1), np.sort(rng.uniform(0.05, 0.95, n - p - 1)), np.ones(p + 1)))

    weights = rng.uniform(0.3, 3.0, (nu, nv)) if rational else None
    return BSplineSurface(pu, pv, knots(nu, pu), knots(nv, pv), rng.uniform(-5, 5, (nu, nv, 3)), weights)


def test_occ_conversion_keeps_the_control_net() -> None:
    surface = random_surface(np.random.default_rng(1))
    occ = occ_surface(surface)
    assert (occ.NbUPoles(), occ.NbVPoles()) == (surface.n_control_u, surface.n_control_v)
    assert (occ.UDegree(), occ.VDegree()) == (surface.degree_u, surface.degree_v)
    pole = occ.Pole(2, 3)
    np.testing.assert_array_equal([pole.X(), pole.Y(), pole.Z()], surface.control_points[1, 2])
    assert occ.Weight(2, 3) == surface.weights[1, 2]  # type: ignore[index]


def test_naive_surface_reduces_to_the_curve_oracle() -> None:
    # a surface of degree 1 in v with equal columns is the curve itself
    rng = np.random.default_rng(2)
    curve = geometry.BSplineCurve(3, geometry.open_uniform_knots(6, 3), rng.random((6, 3)), rng.uniform(1, 2, 6))
    net = np.stack((curve.control_points, curve.control_points), axis=1)
    weights = np.stack((curve.weights, curve.weights), axis=1)  # type: ignore[arg-type]
    surface = BSplineSurface(3, 1, curve.knots, [0, 0, 1, 1], net, weights)
    for t in (0.0, 0.3, 0.77, 1.0):
        np.testing.assert_allclose(naive_surface(surface, t, 0.4), curve.evaluate(t), rtol=0, atol=1e-14)
