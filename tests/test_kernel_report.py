"""The report of a kernel model (service/reports.py): closedness by matching boundary curves, properties, exact box.

Oracles: closed forms (sphere, torus, a box, a Bezier pillow), Pappus's theorems for revolved
profiles (one-dimensional adaptive quadrature of the profile with scipy), dense sampling of the
surfaces, and OpenCascade (the sewn B-rep: BRepGProp's adaptive integration, BRepBndLib.AddOptimal
on the exact surfaces).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from geometry import BSplineCurve, BSplineSurface, interpolate, primitives
from service.reports import (
    BBOX_RTOL,
    MAX_REPORT_PATCHES,
    curve_relation,
    exact_bounding_box,
    face_topology,
    kernel_report,
)

RTOL = 1e-11


def bilinear(corners: list[list[float]]) -> BSplineSurface:
    """The bilinear patch with corners ``[P00, P10, P01, P11]`` (u first)."""
    p00, p10, p01, p11 = corners
    return BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], [[p00, p01], [p10, p11]])


def unit_cube(flip: tuple[int, ...] = ()) -> list[BSplineSurface]:
    """The six faces of [0, 1]^3 as bilinear patches, with the faces in ``flip`` reversed in u."""
    faces = [
        bilinear([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0]]),  # z = 0, normal -z
        bilinear([[0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]]),  # z = 1, normal +z
        bilinear([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1]]),  # y = 0, normal -y
        bilinear([[0, 1, 0], [0, 1, 1], [1, 1, 0], [1, 1, 1]]),  # y = 1, normal +y
        bilinear([[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1]]),  # x = 0, normal -x
        bilinear([[1, 0, 0], [1, 1, 0], [1, 0, 1], [1, 1, 1]]),  # x = 1, normal +x
    ]
    return [face.reverse("u") if i in flip else face for i, face in enumerate(faces)]


# -- exact values ----------------------------------------------------------------------------------
def test_sphere_has_its_exact_volume_area_centroid_and_box() -> None:
    radius, centre = 2.0, np.array([1.0, -2.0, 3.0])
    report = kernel_report([primitives.sphere(radius, centre)])
    assert (report["closed"], report["solids"], report["shells"]) == (True, 1, 0)
    assert report["volume"] == pytest.approx(4 / 3 * math.pi * radius**3, rel=RTOL)
    assert report["area"] == pytest.approx(4 * math.pi * radius**2, rel=RTOL)
    np.testing.assert_allclose(report["centroid"], centre, rtol=0, atol=1e-12)
    extent = 2 * radius
    np.testing.assert_allclose(report["bbox"]["min"], centre - radius, rtol=0, atol=BBOX_RTOL * extent * 1.01)
    np.testing.assert_allclose(report["bbox"]["max"], centre + radius, rtol=0, atol=BBOX_RTOL * extent * 1.01)
    assert np.all(np.array(report["bbox"]["min"]) <= centre - radius + 1e-15)
    assert np.all(np.array(report["bbox"]["max"]) >= centre + radius - 1e-15)
    assert report["warnings"] == []


def test_torus_has_its_exact_volume_area_and_box() -> None:
    major, minor = 5.0, 1.5
    # turned about its axis: the same torus and box, but the control net's box is wider in x and y
    c, s = math.cos(0.5), math.sin(0.5)
    torus = primitives.torus(major, minor).transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    assert np.max(torus.control_points[..., 0]) > 1.2 * (major + minor)
    report = kernel_report([torus])
    assert report["closed"] is True and report["solids"] == 1
    assert report["volume"] == pytest.approx(2 * math.pi**2 * major * minor**2, rel=RTOL)
    assert report["area"] == pytest.approx(4 * math.pi**2 * major * minor, rel=RTOL)
    np.testing.assert_allclose(report["centroid"], 0, atol=1e-12)
    tolerance = BBOX_RTOL * 2 * (major + minor) * math.sqrt(2) * 1.01
    np.testing.assert_allclose(report["bbox"]["max"], [major + minor, major + minor, minor], rtol=0, atol=tolerance)
    np.testing.assert_allclose(report["bbox"]["min"], [-major - minor, -major - minor, -minor], rtol=0, atol=tolerance)


def test_a_face_turned_inside_out_still_gives_the_positive_volume() -> None:
    inside_out = primitives.sphere(1.0).reverse("u")
    assert inside_out.signed_volume() < 0
    report = kernel_report([inside_out])
    assert report["volume"] == pytest.approx(4 / 3 * math.pi, rel=RTOL)


@pytest.mark.parametrize("flip", [(), (0,), (1, 3, 5), (0, 1, 2, 3, 4, 5)])
def test_cube_of_six_patches_is_one_solid_whatever_their_orientations(flip: tuple[int, ...]) -> None:
    report = kernel_report(unit_cube(flip))
    assert (report["closed"], report["solids"], report["shells"]) == (True, 1, 0)
    assert report["volume"] == pytest.approx(1.0, rel=1e-13)
    assert report["area"] == pytest.approx(6.0, rel=1e-13)
    np.testing.assert_allclose(report["centroid"], [0.5, 0.5, 0.5], atol=1e-13)
    assert report["bbox"] == {"min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]}


def test_cube_with_a_face_missing_is_one_open_shell() -> None:
    report = kernel_report(unit_cube()[:5])
    assert (report["closed"], report["solids"], report["shells"], report["volume"]) == (False, 0, 1, None)
    assert report["area"] == pytest.approx(5.0, rel=1e-13)
    # no volume: the centroid of the area (five unit squares, the one at x = 1 missing)
    np.testing.assert_allclose(report["centroid"], [0.4, 0.5, 0.5], atol=1e-13)


def test_two_solids_and_a_free_face() -> None:
    far = [face.transform(np.eye(3), [3.0, 0.0, 0.0]) for face in unit_cube()]
    free = bilinear([[0, 0, 5], [1, 0, 5], [0, 1, 5], [1, 1, 5]])
    report = kernel_report([*unit_cube(), *far, free])
    assert (report["closed"], report["solids"], report["shells"]) == (False, 2, 1)
    assert report["volume"] == pytest.approx(2.0, rel=1e-13)
    np.testing.assert_allclose(report["centroid"], [2.0, 0.5, 0.5], atol=1e-13)


def test_sides_match_through_knot_insertion_and_a_different_domain() -> None:
    """A face refined along a shared side (and on another parameter range) still closes the cube."""
    faces = unit_cube()
    top = faces[1].insert_knot("u", 0.3).insert_knot("v", 0.6, 1)
    data = top.to_dict()
    data["knots_u"] = [2 + 3 * k for k in data["knots_u"]]
    faces[1] = BSplineSurface.from_dict(data)
    report = kernel_report(faces)
    assert report["closed"] is True and report["volume"] == pytest.approx(1.0, rel=1e-13)


def test_a_t_junction_is_reported_open() -> None:
    """One side against two halves of another is not recognized (documented): the model is reported open."""
    faces = unit_cube()
    left, right = faces[1].split("u", 0.5)
    report = kernel_report([faces[0], left, right, *faces[2:]])
    assert report["closed"] is False and report["volume"] is None
    assert report["area"] == pytest.approx(6.0, rel=1e-13)


def test_a_bezier_pillow_has_its_exact_volume() -> None:
    """A biquadratic bump over the unit square glued to the flat square: V = h (int B_1^2)^2 = h / 9."""
    height = 0.75
    net = np.zeros((3, 3, 3))
    grid = np.linspace(0, 1, 3)
    net[..., 0], net[..., 1] = np.meshgrid(grid, grid, indexing="ij")
    net[1, 1, 2] = height
    knots = [0, 0, 0, 1, 1, 1]
    top = BSplineSurface(2, 2, knots, knots, net)
    flat = net.copy()
    flat[1, 1, 2] = 0
    bottom = BSplineSurface(2, 2, knots, knots, flat)
    report = kernel_report([top, bottom])
    assert report["closed"] is True and report["solids"] == 1
    assert report["volume"] == pytest.approx(height / 9, rel=1e-13)
    assert report["bbox"]["max"][2] == pytest.approx(height / 4, abs=BBOX_RTOL * 1.01)  # B_1^2(1/2)^2 h


def test_curves_have_the_exact_box_and_no_properties() -> None:
    ring = primitives.circle([1.0, 2.0, 0.0], 3.0)
    report = kernel_report([], [ring])
    assert report["faces"] == 0 and report["curves"] == 1
    assert report["closed"] is None and report["volume"] is None and report["area"] is None
    np.testing.assert_allclose(report["bbox"]["min"], [-2, -1, 0], atol=1e-14 + BBOX_RTOL * 6 * math.sqrt(2))
    np.testing.assert_allclose(report["bbox"]["max"], [4, 5, 0], atol=1e-14 + BBOX_RTOL * 6 * math.sqrt(2))


def test_2d_geometry_is_boxed_in_the_plane_z0() -> None:
    square = BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], [[[0, 0], [0, 2]], [[1, 0], [1, 2]]])
    report = kernel_report([square])
    assert report["bbox"] == {"min": [0.0, 0.0, 0.0], "max": [1.0, 2.0, 0.0]}
    assert report["area"] is None and report["warnings"] == ["faces that are not 3D have no volume or area"]


def test_too_large_a_model_gets_counts_and_a_warning_only() -> None:
    count = int(math.isqrt(MAX_REPORT_PATCHES)) + 3
    knots = np.concatenate(([0.0], np.linspace(0, 1, count + 1), [1.0]))  # count x count bilinear patches
    grid = np.linspace(0, 1, count + 1)
    net = np.stack([*np.meshgrid(grid, grid, indexing="ij"), np.zeros((count + 1, count + 1))], axis=2)
    report = kernel_report([BSplineSurface(1, 1, knots, knots, net)])
    assert report["faces"] == 1 and report["volume"] is None and report["bbox"] is None
    assert "more than the report computes inline" in report["warnings"][0]


def test_curve_relation_is_exact() -> None:
    curve = interpolate(np.random.default_rng(3).normal(size=(7, 3)), 3)
    assert curve_relation(curve, curve, 1e-9) is False
    assert curve_relation(curve, curve.reverse(), 1e-9) is True
    assert curve_relation(curve, curve.insert_knot(0.37, 2), 1e-9) is False
    moved = BSplineCurve(curve.degree, curve.knots, curve.control_points + [0, 0, 1e-6])
    assert curve_relation(curve, moved, 1e-9) is None
    rational = BSplineCurve(curve.degree, curve.knots, curve.control_points, np.full(curve.n_control, 3.0))
    assert curve_relation(curve, rational, 1e-9) is False  # weights up to a common factor


def test_topology_of_a_seam_and_poles() -> None:
    topology = face_topology([primitives.sphere(1.0)])
    assert topology.closed.tolist() == [True] and [s.tolist() for s in topology.shells] == [[0]]
    open_tube = primitives.revolve(BSplineCurve(1, [0, 0, 1, 1], [[1, 0, 0], [1, 0, 1]]), [0, 0, 0], [0, 0, 1])
    assert face_topology([open_tube]).closed.tolist() == [False]


# -- revolved profiles: Pappus, sampling and OpenCascade ----------------------------------------------
def profile_from(radii: np.ndarray, height: float) -> BSplineCurve:
    """A clamped cubic from the axis out and back to it in the xz plane (its control points at ``x >= 0``:
    the convex hull keeps it off the far side of the axis)."""
    z = np.linspace(0, height, radii.size + 2)
    x = np.concatenate(([0.0], radii, [0.0]))
    n = x.size
    knots = np.concatenate((np.zeros(3), np.linspace(0, 1, n - 2), np.ones(3)))
    return BSplineCurve(3, knots, np.column_stack((x, np.zeros_like(x), z)))


def pappus(profile: BSplineCurve) -> tuple[float, float, float]:
    """Volume, area and centroid height of the solid the profile sweeps about z (Pappus, adaptive quad)."""
    a, b = profile.domain
    breaks = np.unique(profile.knots)

    def integral(f: object) -> float:
        return sum(quad(f, lo, hi, epsabs=0, epsrel=1e-13, limit=200)[0] for lo, hi in zip(breaks[:-1], breaks[1:]))

    def point(t: float) -> tuple[np.ndarray, np.ndarray]:
        ders = profile.derivatives(np.array([t]), 1)
        return ders[0, 0], ders[1, 0]

    # V = int pi x^2 dz over the profile (the sign of the traversal: z increases); M_z = int pi x^2 z dz
    volume = abs(integral(lambda t: math.pi * point(t)[0][0] ** 2 * point(t)[1][2]))
    moment = abs(integral(lambda t: math.pi * point(t)[0][0] ** 2 * point(t)[0][2] * point(t)[1][2]))
    area = integral(lambda t: 2 * math.pi * abs(point(t)[0][0]) * float(np.linalg.norm(point(t)[1])))
    return volume, area, moment / volume


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    radii=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=18).map(np.array),
    height=st.floats(0.5, 6.0),
)
def test_revolved_profiles_obey_pappus(radii: np.ndarray, height: float) -> None:
    profile = profile_from(radii, height)
    report = kernel_report([primitives.revolve(profile, [0, 0, 0], [0, 0, 1])])
    volume, area, z_centroid = pappus(profile)
    assert report["closed"] is True and report["solids"] == 1
    assert report["volume"] == pytest.approx(volume, rel=1e-9)
    assert report["area"] == pytest.approx(area, rel=1e-9)
    np.testing.assert_allclose(report["centroid"], [0, 0, z_centroid], rtol=0, atol=1e-9 * height)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(radii=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=12).map(np.array), height=st.floats(0.5, 6.0),
       weight=st.floats(0.3, 3.0))
def test_the_box_is_tight_against_dense_sampling(radii: np.ndarray, height: float, weight: float) -> None:
    """Samples lie inside the box; the box is within the sampling's own error of the samples' box."""
    profile = profile_from(radii, height)
    weights = np.ones(profile.n_control)
    weights[profile.n_control // 2] = weight  # a rational profile too
    profile = BSplineCurve(profile.degree, profile.knots, profile.control_points, weights)
    # revolved about z, then turned and moved so that no extreme lies on an axis of the net
    turn, _ = np.linalg.qr(np.array([[0.9, 0.3, -0.2], [0.1, 1.1, 0.4], [0.3, -0.2, 0.8]]))
    surface = primitives.revolve(profile, [0, 0, 0], [0, 0, 1]).transform(turn, [0.1, -0.2, 0.3])
    box, tight = exact_bounding_box([surface])
    assert tight
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    samples = surface.evaluate_grid(np.linspace(u0, u1, 801), np.linspace(v0, v1, 801)).reshape(-1, 3)
    extent = float(np.max(np.ptp(surface.control_points.reshape(-1, 3), axis=0)))
    low, high = np.array(box["min"]), np.array(box["max"])
    assert np.all(samples >= low - 1e-12 * extent) and np.all(samples <= high + 1e-12 * extent)
    # a grid step h misses an extreme by at most |S''| h^2 / 8; 1e-3 of the extent is far above that here
    assert np.all(samples.min(axis=0) - low <= 1e-3 * extent)
    assert np.all(high - samples.max(axis=0) <= 1e-3 * extent)
    # and the control net's box is looser
    net = surface.control_points.reshape(-1, 3)
    assert np.all(net.min(axis=0) <= low) and np.all(net.max(axis=0) >= high)


# -- OpenCascade ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def occ() -> object:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from service.model import Model
    from service.occ.bridge import shape_from_model

    class Oracle:
        def built(self, faces: list[BSplineSurface]) -> object:
            return shape_from_model(Model.single("m", faces=tuple(faces)))

        def box(self, shape: object) -> np.ndarray:
            box = Bnd_Box()
            BRepBndLib.AddOptimal_s(shape, box, False, False)
            return np.array(box.Get())

        def volume(self, shape: object) -> float:
            props = GProp_GProps()
            BRepGProp.VolumeProperties_s(shape, props, 1e-10, False)
            return float(props.Mass())

        def area(self, shape: object) -> float:
            props = GProp_GProps()
            BRepGProp.SurfaceProperties_s(shape, props, 1e-10, False)
            return float(props.Mass())

    return Oracle()


@pytest.mark.parametrize(
    "faces",
    [
        pytest.param([primitives.torus(5.0, 1.5)], id="torus"),
        pytest.param([primitives.sphere(2.0, [1, 2, 3])], id="sphere"),
        pytest.param(unit_cube((0, 3)), id="cube"),
        pytest.param([primitives.revolve(profile_from(np.array([1.0, 2.5, 0.7, 1.8, 1.2]), 4.0), [0, 0, 0],
                                         [0, 0, 1])], id="revolved"),
    ],
)
def test_against_opencascade(occ: object, faces: list[BSplineSurface]) -> None:
    """Volume and area as BRepGProp's adaptive integration gives them; the box as BRepBndLib.AddOptimal's.

    AddOptimal widens every side by the B-rep's tolerance (1e-7 for kernel geometry), so the box
    agrees to 2e-7; the properties agree to the adaptive integration's 1e-9.
    """
    report = kernel_report(faces)
    built = occ.built(faces)  # type: ignore[attr-defined]
    assert built.solids == report["solids"] == 1
    assert report["volume"] == pytest.approx(occ.volume(built.shape), rel=1e-9)  # type: ignore[attr-defined]
    assert report["area"] == pytest.approx(occ.area(built.shape), rel=1e-9)  # type: ignore[attr-defined]
    box = occ.box(built.shape)  # type: ignore[attr-defined]
    np.testing.assert_allclose(report["bbox"]["min"], box[:3], rtol=0, atol=2e-7)
    np.testing.assert_allclose(report["bbox"]["max"], box[3:], rtol=0, atol=2e-7)
