"""``/v1/surfaces/*``, ``/v1/tessellate`` and ``/v1/verify``: OpenCascade's own surface evaluation as the
oracle, exact identities of the torus, and the tessellation's promised tolerance."""

from __future__ import annotations

from math import pi

import numpy as np
import pytest
from api_helpers import error_of
from OCP.Geom import Geom_BSplineSurface
from OCP.gp import gp_Pnt, gp_Vec
from OCP.TColgp import TColgp_Array2OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal

R, r = 5.0, 1.5


def torus_profile(client) -> dict:
    """The circle of radius r in the xz-plane centred at (R, 0, 0)."""
    response = client.post("/v1/curves/circle", json={"center": [R, 0, 0], "radius": r, "normal": [0, 1, 0],
                                                      "reference": [1, 0, 0]})
    return response.json()["curve"]


@pytest.fixture(scope="module")
def torus(client) -> dict:
    response = client.post("/v1/surfaces/revolve", json={"profile": torus_profile(client), "axis_origin": [0, 0, 0],
                                                         "axis_direction": [0, 0, 1], "angle": 2 * pi})
    assert response.status_code == 200, response.text
    return response.json()["surface"]


def occ_surface(surface: dict) -> Geom_BSplineSurface:
    """An independent conversion of the wire format to OpenCascade (distinct knots + multiplicities, 1-based)."""
    net = np.array(surface["control_points"], float)
    nu, nv = net.shape[:2]
    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    weights = TColStd_Array2OfReal(1, nu, 1, nv)
    w = np.ones((nu, nv)) if surface["weights"] is None else np.array(surface["weights"], float)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*net[i, j]))
            weights.SetValue(i + 1, j + 1, float(w[i, j]))

    def knots(values):
        distinct, counts = np.unique(np.array(values, float), return_counts=True)
        k = TColStd_Array1OfReal(1, distinct.size)
        m = TColStd_Array1OfInteger(1, distinct.size)
        for i, (value, count) in enumerate(zip(distinct, counts), start=1):
            k.SetValue(i, float(value))
            m.SetValue(i, int(count))
        return k, m

    ku, mu = knots(surface["knots_u"])
    kv, mv = knots(surface["knots_v"])
    return Geom_BSplineSurface(poles, weights, ku, kv, mu, mv, surface["degree_u"], surface["degree_v"])


def torus_distance(points: np.ndarray) -> np.ndarray:
    """Signed distance from the torus (R, r) about z."""
    rho = np.hypot(points[:, 0], points[:, 1])
    return np.hypot(rho - R, points[:, 2]) - r


def test_revolve_gives_the_exact_torus(client, torus) -> None:
    assert torus["degree_u"] == 2 and torus["degree_v"] == 2
    assert torus["knots_u"] == [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]
    body = client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": {"grid": [41, 37]}}).json()
    assert body["grid"] == [41, 37] and len(body["points"]) == 41 * 37
    np.testing.assert_allclose(torus_distance(np.array(body["points"])), 0, atol=1e-13)


def test_evaluate_matches_opencascade(client, torus, rng) -> None:
    uv = rng.random((150, 2))
    response = client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": uv.tolist(), "derivatives": 1})
    assert response.status_code == 200, response.text
    body = response.json()
    occ = occ_surface(torus)
    expected_p, expected_u, expected_v = [], [], []
    for u, v in uv:
        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        occ.D1(float(u), float(v), p, du, dv)
        expected_p.append([p.X(), p.Y(), p.Z()])
        expected_u.append([du.X(), du.Y(), du.Z()])
        expected_v.append([dv.X(), dv.Y(), dv.Z()])
    np.testing.assert_allclose(body["points"], expected_p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(body["derivatives"]["u1v0"], expected_u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(body["derivatives"]["u0v1"], expected_v, rtol=0, atol=1e-10)
    assert set(body["derivatives"]) == {"u1v0", "u0v1"}


def test_grid_equals_scattered(client, torus) -> None:
    grid = client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": {"grid": [5, 4]}}).json()
    scattered = client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": grid["params"]}).json()
    np.testing.assert_allclose(grid["points"], scattered["points"], rtol=0, atol=1e-14)
    us = sorted({p[0] for p in grid["params"]})
    np.testing.assert_allclose(us, np.linspace(0, 1, 5), atol=0)


def test_second_derivatives_against_finite_differences(client, torus) -> None:
    uv = np.array([[0.1, 0.2], [0.33, 0.6], [0.6, 0.9]])
    h = 1e-5
    body = client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": uv.tolist(), "derivatives": 2}).json()
    assert set(body["derivatives"]) == {"u1v0", "u0v1", "u2v0", "u1v1", "u0v2"}

    def first_u(points):
        return np.array(client.post("/v1/surfaces/evaluate", json={"surface": torus, "params": points.tolist(),
                                                                    "derivatives": 1}).json()["derivatives"]["u1v0"])

    fd = (first_u(uv + [h, 0]) - first_u(uv - [h, 0])) / (2 * h)
    np.testing.assert_allclose(body["derivatives"]["u2v0"], fd, rtol=0, atol=1e-3)
    fd_uv = (first_u(uv + [0, h]) - first_u(uv - [0, h])) / (2 * h)
    np.testing.assert_allclose(body["derivatives"]["u1v1"], fd_uv, rtol=0, atol=1e-3)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"params": [[0.5, 1.5]]}, "params[0][1]"),
        ({"params": [[0.5]]}, "params[0]"),
        ({"params": {"grid": [0, 3]}}, "params.grid[0]"),
    ],
)
def test_evaluate_errors(client, torus, body, field) -> None:
    response = client.post("/v1/surfaces/evaluate", json={"surface": torus, **body})
    assert response.status_code == 422, response.text
    assert error_of(response)["field"].startswith(field)


def test_bad_surface_names_the_field(client, torus) -> None:
    bad = dict(torus, knots_v=torus["knots_v"][:-1])
    error = error_of(client.post("/v1/surfaces/evaluate", json={"surface": bad, "params": [[0, 0]]}))
    assert error["field"] == "surface.knots_v" and error["code"] == "invalid_geometry"
    weights = [row[:] for row in torus["weights"]]
    weights[2][3] = 0
    error = error_of(client.post("/v1/surfaces/evaluate", json={"surface": dict(torus, weights=weights),
                                                                "params": [[0, 0]]}))
    assert error["field"] == "surface.weights[2][3]"


def test_revolve_errors(client) -> None:
    profile = torus_profile(client)
    error = error_of(client.post("/v1/surfaces/revolve", json={"profile": profile, "axis_origin": [0, 0, 0],
                                                               "axis_direction": [0, 0, 0]}))
    assert error["code"] == "invalid_geometry" and error["field"] == "axis_direction"
    crossing = client.post("/v1/curves/circle", json={"center": [0.5, 0, 0], "radius": 1, "normal": [0, 1, 0]}).json()
    error = error_of(client.post("/v1/surfaces/revolve", json={"profile": crossing["curve"],
                                                               "axis_origin": [0, 0, 0], "axis_direction": [0, 0, 1]}))
    assert error["field"] == "profile"


# -- tessellate -------------------------------------------------------------------------------
@pytest.mark.parametrize("tolerance", [0.05, 0.005])
def test_tessellate_torus_within_tolerance(client, torus, tolerance) -> None:
    response = client.post("/v1/tessellate", json={"geometry": torus, "tolerance": tolerance})
    assert response.status_code == 200, response.text
    mesh = response.json()
    vertices = np.array(mesh["vertices"])
    triangles = np.array(mesh["triangles"])
    assert mesh["vertex_count"] == len(vertices) and mesh["triangle_count"] == len(triangles)
    assert triangles.min() >= 0 and triangles.max() < len(vertices)
    np.testing.assert_allclose(torus_distance(vertices), 0, atol=1e-12)  # vertices lie on the surface
    # Chord error: points inside each triangle stay within the tolerance of the surface.
    corners = vertices[triangles]
    for weights in ([1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5]):
        inner = np.einsum("k,tkd->td", np.array(weights), corners)
        assert np.max(np.abs(torus_distance(inner))) <= tolerance * (1 + 1e-9)
    assert mesh["max_deviation"] <= tolerance
    normals = np.array(mesh["normals"])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-12)
    uv = np.array(mesh["uv"])
    assert uv.shape == (len(vertices), 2) and uv.min() >= 0 and uv.max() <= 1
    # Closed and outward: the divergence theorem gives the volume, within the chord error times the area.
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
    exact = 2 * pi**2 * R * r**2
    assert abs(volume - exact) <= tolerance * 4 * pi**2 * R * r


def test_tessellate_model_faces_and_errors(client, torus) -> None:
    model = {"type": "model", "name": "ring", "faces": [torus]}
    assert client.post("/v1/tessellate", json={"geometry": model, "tolerance": 0.1}).status_code == 200
    curve = {"type": "bspline_curve", "degree": 1, "knots": [0, 0, 1, 1], "control_points": [[0, 0], [1, 1]]}
    error = error_of(client.post("/v1/tessellate", json={"geometry": curve}))
    assert error["field"] == "geometry.type"
    error = error_of(client.post("/v1/tessellate", json={"geometry": torus, "tolerance": 0}))
    assert error["field"] == "tolerance"
    error = error_of(client.post("/v1/tessellate", json={"geometry": {"type": "cone"}}))
    assert error["field"] == "geometry"


def test_triangle_budget(small_client, client, torus) -> None:
    """A tolerance that would need more triangles than the budget is refused before meshing."""
    patch = {"type": "bspline_surface", "degree_u": 2, "degree_v": 2, "knots_u": [0, 0, 0, 1, 1, 1],
             "knots_v": [0, 0, 0, 1, 1, 1], "weights": None,
             "control_points": [[[0, 0, 0], [0, 1, 1], [0, 2, 0]], [[1, 0, 1], [1, 1, 2], [1, 2, 1]],
                                [[2, 0, 0], [2, 1, 1], [2, 2, 0]]]}
    assert small_client.post("/v1/tessellate", json={"geometry": patch, "tolerance": 0.5}).status_code == 200
    error = error_of(small_client.post("/v1/tessellate", json={"geometry": patch, "tolerance": 1e-9}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "tolerance")
    # Default budget (2e6): a torus at 1e-12 would need ~1e11 triangles.
    error = error_of(client.post("/v1/tessellate", json={"geometry": torus, "tolerance": 1e-12}))
    assert error["code"] == "limit_exceeded"


# -- verify (a worker process runs OpenCascade) -------------------------------------------------------
def test_verify_torus_construction(client) -> None:
    response = client.post("/v1/verify", json={"geometry": {"type": "torus", "major_radius": R,
                                                            "minor_radius": r}, "samples": 64})
    assert response.status_code == 200, response.text
    report = response.json()
    assert report["passed"] is True, report
    assert report["type"] == "torus"
    volume = report["construction"]["volume"]
    assert volume["kernel"] == pytest.approx(2 * pi**2 * R * r**2, rel=1e-9)


def test_verify_surface_and_curve(client, torus) -> None:
    report = client.post("/v1/verify", json={"geometry": torus, "samples": 100}).json()
    assert report["passed"] is True and report["points_max_deviation"] < 1e-12
    profile = torus_profile(client)
    report = client.post("/v1/verify", json={"geometry": profile, "samples": 50}).json()
    assert report["passed"] is True and report["type"] == "bspline_curve"


def test_verify_errors(client, small_client, torus) -> None:
    bad = dict(torus, knots_u=torus["knots_u"][:-2])
    error = error_of(client.post("/v1/verify", json={"geometry": bad}))
    assert error["field"] == "geometry.knots_u"
    error = error_of(small_client.post("/v1/verify", json={"geometry": torus, "samples": 6}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "samples")
    error = error_of(client.post("/v1/verify", json={"geometry": {"type": "torus", "minor_radius": -1}}))
    assert error["field"] == "geometry.minor_radius"
