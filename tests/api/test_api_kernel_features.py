"""REST routes of issue 12's kernel features: interpolation with user parameters, knots and end conditions,
the fit's bound and condition, arc lengths, homogeneous control points, split and knot removal of curves
and surfaces, iso-curves.

Oracles: scipy (``make_interp_spline`` with natural and not-a-knot ends and user knots; ``quad`` for
arc lengths), exact lengths (circles, a torus's iso-circles), exact identities (a split evaluates as
the whole, an inserted knot removed gives the curve back), dense sampling (the fit's bound), and the
kernel itself where the route only carries it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from api_helpers import error_of
from scipy.integrate import quad
from scipy.interpolate import make_interp_spline

from geometry import BSplineCurve, BSplineSurface, interpolate, primitives

CUBIC_BEZIER = {"type": "bspline_curve", "degree": 3, "knots": [0, 0, 0, 0, 1, 1, 1, 1],
                "control_points": [[-1, 0], [5, -1], [-5, 1], [1, 0]]}


def post(client, path: str, body: dict, status: int = 200) -> dict:
    response = client.post(path, json=body)
    assert response.status_code == status, response.text
    return response.json()


def curve_of(data: dict) -> BSplineCurve:
    return BSplineCurve.from_dict(data)


def sample_data(count: int = 9, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.2, 1.5, count))
    y = np.column_stack((np.sin(x), np.cos(0.7 * x), 0.1 * x**2))
    return x, y


# -- interpolation -----------------------------------------------------------------------------------
@pytest.mark.parametrize("end_condition", ["natural", "not-a-knot"])
def test_interpolation_end_conditions_agree_with_scipy(client, end_condition: str) -> None:
    x, y = sample_data()
    body = post(client, "/v1/curves/interpolate",
                {"points": y.tolist(), "parameters": x.tolist(), "end_condition": end_condition})
    curve = curve_of(body["curve"])
    np.testing.assert_allclose(body["parameters"], x, rtol=0, atol=0)
    assert curve.domain == (x[0], x[-1])
    oracle = make_interp_spline(x, y, k=3, bc_type="natural" if end_condition == "natural" else None)
    dense = np.linspace(x[0], x[-1], 997)
    np.testing.assert_allclose(curve.evaluate(dense), oracle(dense), rtol=0, atol=1e-11)


def test_interpolation_on_user_knots_agrees_with_scipy(client) -> None:
    x, y = sample_data(10)
    degree = 4
    inner = np.linspace(x[0], x[-1], 10 - degree + 1)[1:-1] + 0.05
    knots = np.concatenate(([x[0]] * (degree + 1), inner, [x[-1]] * (degree + 1)))
    body = post(client, "/v1/curves/interpolate",
                {"points": y.tolist(), "degree": degree, "parameters": x.tolist(), "knots": knots.tolist()})
    curve = curve_of(body["curve"])
    np.testing.assert_allclose(curve.knots, knots, rtol=0, atol=1e-14)
    oracle = make_interp_spline(x, y, k=degree, t=knots)
    dense = np.linspace(x[0], x[-1], 501)
    np.testing.assert_allclose(curve.evaluate(dense), oracle(dense), rtol=0, atol=1e-10)


def test_interpolation_parameters_alone_pass_through_the_points_there(client) -> None:
    x, y = sample_data(7)
    body = post(client, "/v1/curves/interpolate", {"points": y.tolist(), "parameters": x.tolist(), "degree": 2})
    np.testing.assert_allclose(curve_of(body["curve"]).evaluate(x), y, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"parameters": [0, 1, 1, 2, 3, 4, 5, 6, 7]}, "parameters[2]"),
        ({"parameters": [0, 1, 2]}, "parameters"),
        # Schoenberg-Whitney: all inner knots to the right of the parameters that should hold them
        ({"parameters": [0, 1, 2, 3, 4, 5, 6, 7, 8],
          "knots": [0, 0, 0, 0, 7.5, 7.6, 7.7, 7.8, 7.9, 8, 8, 8, 8]}, "knots"),
        ({"knots": [0, 0, 1]}, "knots"),
        ({"end_condition": "natural", "start_derivative": [1, 0, 0]}, "end_condition"),
        ({"end_condition": "natural", "closed": True}, "end_condition"),
        ({"end_condition": "natural", "knots": [0, 0, 0, 0, 0.5, 1, 1, 1, 1]}, "knots"),
        ({"end_condition": "clamped"}, "end_condition"),
    ],
)
def test_interpolation_errors_name_their_field(client, extra: dict, field: str) -> None:
    _, y = sample_data()
    error = error_of(client.post("/v1/curves/interpolate", json={"points": y.tolist(), **extra}))
    assert error["field"] == field or error["field"].startswith(field), error


def test_interpolation_knots_are_counted(small_client) -> None:
    points = [[float(i), 0.0] for i in range(5)]
    error = error_of(small_client.post("/v1/curves/interpolate", json={"points": points, "knots": [0.0] * 80}))
    assert error["code"] == "limit_exceeded" and error["field"] == "knots"


# -- approximation -------------------------------------------------------------------------------------
def test_approximation_reports_a_bound_between_samples_and_the_condition(client) -> None:
    t = np.linspace(0, 1, 40)
    points = np.column_stack((np.cos(3 * t), np.sin(5 * t), t))
    body = post(client, "/v1/curves/approximate", {"points": points.tolist(), "degree": 3, "n_control": 9})
    curve = curve_of(body["curve"])
    u = np.array(body["parameters"])
    # dense samples between each pair of parameters, their distance to the segment between the points
    worst = 0.0
    for k in range(t.size - 1):
        s = np.linspace(u[k], u[k + 1], 60)
        c = curve.evaluate(s)
        a, b = points[k], points[k + 1]
        along = np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        worst = max(worst, float(np.max(np.linalg.norm(c - (a + along[:, None] * (b - a)), axis=1))))
    assert worst <= body["max_deviation"] * (1 + 1e-12)
    assert body["max_error"] >= body["mean_error"] > 0
    assert 1 <= body["condition"] < 1e10


def test_an_ill_conditioned_fit_is_refused_on_n_control_with_its_own_code(client) -> None:
    t = np.linspace(0, 1, 30) ** 6  # clustered parameters: 30 control points are not determined
    points = np.column_stack((t, np.sin(6 * t)))
    error = error_of(client.post("/v1/curves/approximate",
                                 json={"points": points.tolist(), "degree": 5, "n_control": 30}))
    assert (error["code"], error["field"]) == ("ill_conditioned", "n_control")
    assert "condition number" in error["message"]
    # fewer control points fit
    assert post(client, "/v1/curves/approximate", {"points": points.tolist(), "degree": 5, "n_control": 25})
    # out of range stays an ordinary invalid value
    error = error_of(client.post("/v1/curves/approximate",
                                 json={"points": points.tolist(), "degree": 5, "n_control": 31}))
    assert (error["code"], error["field"]) == ("invalid_geometry", "n_control")


# -- lengths ------------------------------------------------------------------------------------------
def test_the_cubic_of_the_issue_has_its_true_length(client) -> None:
    body = post(client, "/v1/curves/length", {"curve": CUBIC_BEZIER})
    curve = curve_of(CUBIC_BEZIER)
    oracle = quad(lambda t: float(np.linalg.norm(curve.derivatives(np.array([t]), 1)[1, 0])), 0, 1,
                  epsabs=0, epsrel=1e-13, limit=200)[0]
    assert oracle == pytest.approx(6.131548783913573, rel=1e-13)
    assert body["length"] == pytest.approx(oracle, rel=1e-10)
    assert (body["start"], body["end"], body["parameters"]) == (0.0, 1.0, None)


def test_a_circle_range_and_parameters_at_lengths(client) -> None:
    radius = 3.0
    circle = primitives.circle([0, 0, 0], radius)
    body = post(client, "/v1/curves/length",
                {"curve": circle.to_dict(), "start": 0.25, "end": 0.5, "lengths": [0.0, 1.0, 2.5, 3 * math.pi],
                 "tolerance": 1e-12})
    assert body["length"] == pytest.approx(radius * math.pi / 2, rel=1e-12)  # a quarter (the knots' quadrant)
    parameters = np.array(body["parameters"])
    assert parameters[0] == 0.25 and np.all(np.diff(parameters) > 0)
    # the arc from the start to each parameter has the length asked (the angle swept times the radius)
    start = circle.evaluate(np.array([0.25]))[0]
    points = circle.evaluate(parameters)
    angles = np.unwrap(np.arctan2(points[:, 1], points[:, 0]) - math.atan2(start[1], start[0]))
    np.testing.assert_allclose(radius * angles, [0.0, 1.0, 2.5, 3 * math.pi], rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"start": 1.5}, "start"),
        ({"end": -0.5}, "end"),
        ({"start": 0.7, "end": 0.2}, "start"),
        ({"tolerance": 0.5}, "tolerance"),
        ({"lengths": [0.5, 100.0]}, "lengths[1]"),
        ({"lengths": [-1.0]}, "lengths[0]"),
    ],
)
def test_length_errors_name_their_field(client, extra: dict, field: str) -> None:
    error = error_of(client.post("/v1/curves/length", json={"curve": CUBIC_BEZIER, **extra}))
    assert (error["code"], error["field"]) == ("invalid_geometry", field), error
    assert error["message"].startswith(field), error


def test_lengths_are_counted(small_client) -> None:
    error = error_of(small_client.post("/v1/curves/length", json={"curve": CUBIC_BEZIER, "lengths": [0.0] * 21}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "lengths")


def test_torus_isocurves_are_circles_of_the_right_length(client) -> None:
    major, minor = 5.0, 1.5
    torus = primitives.torus(major, minor)
    (u0, u1), (v0, v1) = torus.domain_u, torus.domain_v
    for direction, t in (("u", u0 + 0.3 * (u1 - u0)), ("v", v0 + 0.3 * (v1 - v0))):
        body = post(client, "/v1/surfaces/isocurve",
                    {"surface": torus.to_dict(), "direction": direction, "t": t, "lengths": [1.0]})
        curve = curve_of(body["curve"])
        expected = torus.isocurve(direction, t)
        np.testing.assert_allclose(curve.control_points, expected.control_points, rtol=0, atol=1e-14)
        # a circle (every point at one distance from the centre of evenly spread samples): length 2 pi radius
        points = curve.evaluate(np.linspace(*curve.domain, 401)[:-1])
        centre = points.mean(axis=0)
        distances = np.linalg.norm(points - centre, axis=1)
        np.testing.assert_allclose(distances, distances[0], rtol=1e-12)
        assert body["length"] == pytest.approx(2 * math.pi * distances[0], rel=1e-10)
        assert distances[0] == pytest.approx(minor, rel=1e-12) or major - minor < distances[0] < major + minor
        # to the tolerance (1e-10) times the length from start to the end, and the check's own quadrature
        reached = curve.length(curve.domain[0], body["parameters"][0], 1e-13)
        assert reached == pytest.approx(1.0, abs=1e-10 * body["length"])


def test_isocurve_errors_name_their_field(client) -> None:
    torus = primitives.torus(5.0, 1.5).to_dict()
    error = error_of(client.post("/v1/surfaces/isocurve", json={"surface": torus, "direction": "u", "t": 9.0}))
    assert error["field"] == "t"
    error = error_of(client.post("/v1/surfaces/isocurve", json={"surface": torus, "direction": "w", "t": 0.5}))
    assert error["field"] == "direction"
    error = error_of(client.post("/v1/surfaces/isocurve",
                                 json={"surface": torus, "direction": "u", "t": 0.5, "lengths": [1e6]}))
    assert error["field"] == "lengths[0]"


# -- homogeneous control points -----------------------------------------------------------------------------
def test_homogeneous_points_are_the_same_curve(client) -> None:
    circle = primitives.circle([1.0, 2.0, 0.0], 2.0)
    homogeneous = {"type": "bspline_curve", "degree": 2, "knots": circle.knots.tolist(),
                   "homogeneous_points": circle.homogeneous_points.tolist()}
    params = np.linspace(0, 1, 17).tolist()
    plain = post(client, "/v1/curves/evaluate", {"curve": circle.to_dict(), "params": params})
    weighted = post(client, "/v1/curves/evaluate", {"curve": homogeneous, "params": params})
    np.testing.assert_allclose(weighted["points"], plain["points"], rtol=0, atol=1e-14)
    model = post(client, "/v1/models", {"geometry": homogeneous}, status=201)
    assert model["id"] == post(client, "/v1/models", {"geometry": circle.to_dict()}, status=201)["id"]


def test_homogeneous_surface_points_are_the_same_surface(client) -> None:
    sphere = primitives.sphere(1.5)
    data = sphere.to_dict()
    homogeneous = {key: data[key] for key in ("type", "degree_u", "degree_v", "knots_u", "knots_v")}
    homogeneous["homogeneous_points"] = sphere.homogeneous_points.tolist()
    body = {"params": {"grid": [5, 7]}}
    plain = post(client, "/v1/surfaces/evaluate", {"surface": data, **body})
    weighted = post(client, "/v1/surfaces/evaluate", {"surface": homogeneous, **body})
    np.testing.assert_allclose(weighted["points"], plain["points"], rtol=0, atol=1e-14)
    report = post(client, "/v1/models", {"faces": [homogeneous]}, status=201)["report"]
    assert report["volume"] == pytest.approx(4 / 3 * math.pi * 1.5**3, rel=1e-11)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"weights": [1, 1, 1]}, "curve"),
        ({"control_points": [[0, 0], [1, 1], [2, 0]]}, "curve"),
        ({"homogeneous_points": [[0, 0, 1], [1, 1, -1], [2, 0, 1]]}, "curve.homogeneous_points[1]"),
        ({"homogeneous_points": [[0, 0, 1], [1, 1, 0], [2, 0, 1]]}, "curve.homogeneous_points[1]"),
        ({"homogeneous_points": [[0, 0, 1], [1, 1], [2, 0, 1]]}, "curve"),
        ({"homogeneous_points": [[0, 0, 1], [1e300, 1, 1e-100], [2, 0, 1]]}, "curve.homogeneous_points[1]"),
        ({"homogeneous_points": None}, "curve"),
    ],
)
def test_homogeneous_errors_name_their_field(client, change: dict, field: str) -> None:
    curve = {"type": "bspline_curve", "degree": 2, "knots": [0, 0, 0, 1, 1, 1],
             "homogeneous_points": [[0, 0, 1], [1, 1, 1], [2, 0, 1]], **change}
    if change.get("homogeneous_points", 0) is None:
        del curve["homogeneous_points"]
    error = error_of(client.post("/v1/curves/evaluate", json={"curve": curve, "params": [0.5]}))
    assert (error["code"], error["field"]) == ("validation_error", field), error


def test_homogeneous_points_are_counted(small_client) -> None:
    curve = {"type": "bspline_curve", "degree": 1, "knots": [0.0, *np.linspace(0, 1, 14).tolist(), 1.0],
             "homogeneous_points": [[float(i), 0.0, 1.0] for i in range(14)]}
    error = error_of(small_client.post("/v1/curves/evaluate", json={"curve": curve, "params": [0.5]}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "curve.control_points")


# -- split and knot removal ---------------------------------------------------------------------------------
def test_curve_split_pieces_are_the_curve(client) -> None:
    curve = interpolate(np.random.default_rng(2).normal(size=(8, 3)), 3)
    body = post(client, "/v1/curves/split", {"curve": curve.to_dict(), "t": 0.37})
    left, right = (curve_of(c) for c in body["curves"])
    assert left.domain == (0.0, 0.37) and right.domain == (0.37, 1.0)
    for piece in (left, right):
        s = np.linspace(*piece.domain, 101)
        np.testing.assert_allclose(piece.evaluate(s), curve.evaluate(s), rtol=0, atol=1e-13)
    error = error_of(client.post("/v1/curves/split", json={"curve": curve.to_dict(), "t": 1.0}))
    assert error["field"] == "t"


def test_curve_knot_removal_undoes_an_insertion(client) -> None:
    curve = interpolate(np.random.default_rng(5).normal(size=(7, 2)), 3)
    inserted = curve.insert_knot(0.41, 2)
    body = post(client, "/v1/curves/remove-knot", {"curve": inserted.to_dict(), "t": 0.41, "times": 2})
    np.testing.assert_allclose(body["curve"]["control_points"], curve.control_points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(body["curve"]["knots"], curve.knots, rtol=0, atol=0)
    # a knot the shape needs stays, with its own code
    inner = float(curve.knots[curve.degree + 1])
    error = error_of(client.post("/v1/curves/remove-knot", json={"curve": curve.to_dict(), "t": inner}))
    assert (error["code"], error["field"]) == ("knot_not_removable", "t")
    loose = post(client, "/v1/curves/remove-knot", {"curve": curve.to_dict(), "t": inner, "tolerance": 100.0})
    assert len(loose["curve"]["control_points"]) == curve.n_control - 1
    error = error_of(client.post("/v1/curves/remove-knot", json={"curve": curve.to_dict(), "t": 0.123}))
    assert (error["code"], error["field"]) == ("knot_not_removable", "t")


def random_surface(seed: int = 7) -> BSplineSurface:
    rng = np.random.default_rng(seed)
    nu, nv = 6, 5
    knots_u = [0, 0, 0, 0, 0.3, 0.6, 1, 1, 1, 1]
    knots_v = [0, 0, 0, 0.3, 0.5, 1, 1, 1]
    grid = np.stack(np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij"), axis=2).astype(float)
    net = np.concatenate((grid, rng.normal(size=(nu, nv, 1))), axis=2)
    return BSplineSurface(3, 2, knots_u, knots_v, net, rng.uniform(0.5, 2.0, (nu, nv)))


@pytest.mark.parametrize("direction", ["u", "v"])
def test_surface_split_pieces_are_the_surface(client, direction: str) -> None:
    surface = random_surface()
    body = post(client, "/v1/surfaces/split", {"surface": surface.to_dict(), "direction": direction, "t": 0.45})
    first, second = (BSplineSurface.from_dict(s) for s in body["surfaces"])
    for piece in (first, second):
        us = np.linspace(*piece.domain_u, 13)
        vs = np.linspace(*piece.domain_v, 11)
        np.testing.assert_allclose(piece.evaluate_grid(us, vs), surface.evaluate_grid(us, vs), rtol=0, atol=1e-13)
    ranges = [first.domain_u, second.domain_u] if direction == "u" else [first.domain_v, second.domain_v]
    assert ranges == [(0.0, 0.45), (0.45, 1.0)]


@pytest.mark.parametrize("direction", ["u", "v"])
def test_surface_knot_insertion_and_removal_round_trip(client, direction: str) -> None:
    surface = random_surface()
    inserted = post(client, "/v1/surfaces/insert-knot",
                    {"surface": surface.to_dict(), "direction": direction, "t": 0.8, "times": 2})["surface"]
    refined = BSplineSurface.from_dict(inserted)
    us, vs = np.linspace(0, 1, 9), np.linspace(0, 1, 7)
    np.testing.assert_allclose(refined.evaluate_grid(us, vs), surface.evaluate_grid(us, vs), rtol=0, atol=1e-13)
    assert refined == surface.insert_knot(direction, 0.8, 2)
    removed = post(client, "/v1/surfaces/remove-knot",
                   {"surface": inserted, "direction": direction, "t": 0.8, "times": 2})["surface"]
    np.testing.assert_allclose(removed["control_points"], surface.control_points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(removed["weights"], surface.weights, rtol=0, atol=1e-12)
    knot = 0.3
    error = error_of(client.post("/v1/surfaces/remove-knot",
                                 json={"surface": surface.to_dict(), "direction": direction, "t": knot}))
    assert (error["code"], error["field"]) == ("knot_not_removable", "t")


def test_surface_knot_routes_check_limits_and_fields(client, small_client) -> None:
    surface = random_surface().to_dict()
    error = error_of(client.post("/v1/surfaces/split", json={"surface": surface, "direction": "u", "t": 0.0}))
    assert error["field"] == "t"
    error = error_of(client.post("/v1/surfaces/insert-knot",
                                 json={"surface": surface, "direction": "v", "t": 0.5, "times": 3}))
    assert error["field"] == "times"
    patch = {"type": "bspline_surface", "degree_u": 1, "degree_v": 1, "knots_u": [0, 0, 1, 1],
             "knots_v": [0, 0, 0.5, 1, 1], "control_points": [[[0, 0, 0], [0, 1, 0], [0, 2, 0]],
                                                              [[1, 0, 0], [1, 1, 1], [1, 2, 0]]]}
    error = error_of(small_client.post("/v1/surfaces/insert-knot",
                                       json={"surface": patch, "direction": "u", "t": 0.5, "times": 25}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "times")


def test_homogeneous_nets_with_empty_rows_are_refused_not_crashed(client) -> None:
    """Found by schemathesis: ``homogeneous_points: [[], []]`` reached the 500 handler (an index into an empty row)."""
    surface = {"type": "bspline_surface", "degree_u": 1, "degree_v": 1, "knots_u": [0, 0, 1, 1],
               "knots_v": [0, 0, 1, 1]}
    for rows in ([[], []], [[[0, 0, 0, 1], [1, 0, 0, 1]], []]):
        body = {"surface": {**surface, "homogeneous_points": rows}, "direction": "u", "t": 0.5}
        response = client.post("/v1/surfaces/remove-knot", json=body)
        assert response.status_code == 422, response.text
        assert response.json()["error"]["field"].startswith("surface")
