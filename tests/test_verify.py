"""service.verify: the kernel against OpenCascade, and the named constructions against build123d's.

Besides checking that real geometry passes, the tests make the cross-check
fail on purpose (a perturbed conversion, a wrong construction) so a check
that cannot fail would be caught.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import geometry
from geometry import primitives
from geometry.errors import GeometryError
from service import verify as verify_module
from service.verify import MEASURE_RTOL, verify


def test_random_curves_and_surfaces_pass(rng):
    curve = geometry.interpolate(rng.uniform(-5, 5, (20, 3)), 5)
    report = verify(curve, samples=128)
    assert report["passed"] and report["type"] == "bspline_curve" and report["construction"] is None
    assert report["points_max_deviation"] <= report["tolerance"]
    surface = primitives.torus(4.0, 1.0).elevate_degree("u", 2)
    report = verify(surface.to_dict(), samples=400)
    assert report["passed"] and report["samples"] == 400
    json.dumps(report)


@pytest.mark.parametrize("construction", [
    {"type": "circle", "center": [1, 2, 3], "radius": 2.5, "normal": [1, 1, 1]},
    {"type": "arc", "center": [0, 0, 0], "radius": 3.0, "start_angle": 0.5, "end_angle": 4.5, "normal": [0, 1, 0]},
    {"type": "revolve", "profile": primitives.circle((5, 0, 0), 1.0, (0, 1, 0)).to_dict()},
    {"type": "revolve", "angle": 2.0,
     "profile": geometry.BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[1, 0, 0], [3, 0, 1], [1, 0, 2]]).to_dict()},
    {"type": "extrude", "curve": primitives.arc((0, 0, 0), 2.0, None, 0.0, 2.0).to_dict(), "vector": [0, 1, 3]},
    {"type": "sphere", "radius": 2.0, "center": [1, 0, 0]},
    {"type": "torus", "major_radius": 5.0, "minor_radius": 1.5, "axis": [0, 1, 0]},
])
def test_constructions_agree_with_build123d(construction):
    report = verify(construction, samples=196)
    assert report["passed"], report
    assert report["type"] == construction["type"]
    built = report["construction"]
    assert built["kernel_to_occ_max_distance"] <= report["tolerance"]
    assert built["occ_to_kernel_max_distance"] <= report["tolerance"]
    for key in ("length", "area", "volume"):
        if key in built:
            assert built[key]["relative_error"] <= MEASURE_RTOL


def test_closed_revolve_checks_volume_by_pappus():
    report = verify({"type": "revolve", "profile": primitives.circle((5, 0, 0), 1.0, (0, 1, 0)).to_dict()})
    volume = report["construction"]["volume"]
    assert volume["reference"] == pytest.approx(2 * math.pi**2 * 5.0, rel=1e-12)
    assert volume["reference_source"].startswith("Pappus")
    assert volume["relative_error"] <= 1e-12  # the kernel's quadrature
    assert volume["bridge_relative_error"] <= 1e-9  # OpenCascade integrating the kernel's NURBS


def test_sphere_closed_forms():
    built = verify({"type": "sphere", "radius": 3.0})["construction"]
    assert built["area"]["reference"] == pytest.approx(4 * math.pi * 9)
    assert built["volume"]["reference"] == pytest.approx(36 * math.pi)
    assert built["volume"]["relative_error"] <= 1e-12


def test_occ_extrusion_area_disagreement_is_reported_not_hidden():
    """OpenCascade's own extrusion of a rational circle integrates 1.6 % off; the kernel is still checked."""
    report = verify({"type": "extrude", "curve": primitives.circle((0, 0, 0), 1.0).to_dict(), "vector": [0, 0, 3]})
    area = report["construction"]["area"]
    assert area["reference"] == pytest.approx(6 * math.pi, rel=1e-12)
    assert area["relative_error"] <= 1e-12
    assert area["occ_relative_error"] > 1e-3
    assert any("area of its own construction" in w for w in report["warnings"])
    assert report["passed"]


def test_a_wrong_conversion_fails(monkeypatch):
    real = verify_module.curve_to_occ

    def shifted(curve):
        shift = np.array([0.0, 1e-6, 0.0])[: curve.dim]
        moved = geometry.BSplineCurve(curve.degree, curve.knots, np.asarray(curve.control_points) + shift,
                                      curve.weights)
        return real(moved)

    monkeypatch.setattr(verify_module, "curve_to_occ", shifted)
    report = verify(primitives.circle((0, 0, 0), 1.0), samples=32)
    assert not report["passed"]
    assert report["points_max_deviation"] == pytest.approx(1e-6, rel=1e-6)


def test_a_wrong_construction_fails(monkeypatch):
    real = primitives.circle

    def bigger(center, radius, normal=None, reference=None):
        return real(center, radius * (1 + 1e-6), normal, reference)

    monkeypatch.setattr(primitives, "circle", bigger)
    report = verify({"type": "circle", "center": [0, 0, 0], "radius": 1.0}, samples=32)
    assert not report["passed"]
    assert report["construction"]["kernel_to_occ_max_distance"] == pytest.approx(1e-6, rel=1e-3)


@pytest.mark.parametrize("data,field", [
    ({"type": "spline"}, "type"),
    ({"type": "circle", "radius": "big"}, "radius"),
    ({"type": "circle", "radius": 1.0, "colour": 1}, "colour"),
    ({"type": "revolve"}, "profile"),
    ({"type": "revolve", "profile": {"type": "bspline_curve", "degree": 2}}, "profile.knots"),
    ({"type": "extrude", "curve": primitives.circle((0, 0, 0), 1.0).to_dict()}, "vector"),
    ({"type": "bspline_surface", "degree_u": 1}, "degree_v"),
])
def test_bad_input_names_the_field(data, field):
    with pytest.raises(GeometryError) as info:
        verify(data)
    assert info.value.field == field


@pytest.mark.parametrize("samples", [1, 0, 10**7, 2.5, True])
def test_sample_count_is_bounded(samples):
    with pytest.raises(GeometryError) as info:
        verify(primitives.circle((0, 0, 0), 1.0), samples=samples)
    assert info.value.field == "samples"
