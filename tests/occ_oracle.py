"""A minimal, independent conversion of kernel curves to OpenCascade for oracle tests.

Written separately from service/occ so the kernel's tests do not depend on
the bridge they are meant to check.
"""

from __future__ import annotations

import numpy as np
from OCP.Geom import Geom_BSplineCurve
from OCP.gp import gp_Pnt, gp_Vec
from OCP.TColgp import TColgp_Array1OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

import geometry


def occ_curve(curve: geometry.BSplineCurve) -> Geom_BSplineCurve:
    assert curve.dim == 3
    values, multiplicities = geometry.distinct_knots(curve.knots)
    poles = TColgp_Array1OfPnt(1, curve.n_control)
    for i, point in enumerate(curve.control_points, start=1):
        poles.SetValue(i, gp_Pnt(*map(float, point)))
    knots = TColStd_Array1OfReal(1, values.size)
    mults = TColStd_Array1OfInteger(1, values.size)
    for i, (value, multiplicity) in enumerate(zip(values, multiplicities), start=1):
        knots.SetValue(i, float(value))
        mults.SetValue(i, int(multiplicity))
    if curve.weights is None:
        return Geom_BSplineCurve(poles, knots, mults, curve.degree, False)
    weights = TColStd_Array1OfReal(1, curve.n_control)
    for i, w in enumerate(curve.weights, start=1):
        weights.SetValue(i, float(w))
    return Geom_BSplineCurve(poles, weights, knots, mults, curve.degree, False)


def occ_d2(curve: Geom_BSplineCurve, t: float) -> np.ndarray:
    p, d1, d2 = gp_Pnt(), gp_Vec(), gp_Vec()
    curve.D2(float(t), p, d1, d2)
    return np.array([[p.X(), p.Y(), p.Z()], [d1.X(), d1.Y(), d1.Z()], [d2.X(), d2.Y(), d2.Z()]])
