"""``/v1/curves/*`` against oracles: scipy's BSpline, exact identities (circle radius, interpolation
through the data, unchanged shape after knot insertion) and the normal equations of least squares."""

from __future__ import annotations

from math import pi, sqrt

import numpy as np
import pytest
from api_helpers import error_of
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import BSpline, make_interp_spline

SIX_POINTS = [[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0], [5, 1, 0]]

CUBIC = {
    "type": "bspline_curve",
    "degree": 3,
    "knots": [0, 0, 0, 0, 0.3, 0.7, 1, 1, 1, 1],
    "control_points": [[0, 0, 0], [1, 2, 0], [3, 2, 1], [4, 0, 1], [5, -1, 2], [6, 1, 0]],
    "weights": None,
}


def scipy_curve(curve: dict) -> BSpline:
    return BSpline(np.array(curve["knots"], float), np.array(curve["control_points"], float), curve["degree"])


# -- evaluate -------------------------------------------------------------------------
def test_evaluate_matches_scipy_points_and_derivatives(client, rng) -> None:
    params = np.sort(rng.random(200))
    response = client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": params.tolist(), "derivatives": 2})
    assert response.status_code == 200, response.text
    body = response.json()
    oracle = scipy_curve(CUBIC)
    np.testing.assert_allclose(body["params"], params, rtol=0, atol=0)
    np.testing.assert_allclose(body["points"], oracle(params), rtol=0, atol=1e-12)
    assert len(body["derivatives"]) == 2
    np.testing.assert_allclose(body["derivatives"][0], oracle.derivative(1)(params), rtol=0, atol=1e-10)
    np.testing.assert_allclose(body["derivatives"][1], oracle.derivative(2)(params), rtol=0, atol=1e-9)


def test_evaluate_count_spans_the_domain(client) -> None:
    curve = dict(CUBIC, knots=[2, 2, 2, 2, 2.6, 3.4, 4, 4, 4, 4])
    body = client.post("/v1/curves/evaluate", json={"curve": curve, "params": {"count": 9}}).json()
    np.testing.assert_allclose(body["params"], np.linspace(2, 4, 9), rtol=0, atol=0)
    np.testing.assert_allclose(body["points"][0], CUBIC["control_points"][0], atol=1e-14)
    np.testing.assert_allclose(body["points"][-1], CUBIC["control_points"][-1], atol=1e-14)
    assert body["derivatives"] == []


def test_evaluate_nurbs_derivative_matches_finite_differences(client) -> None:
    circle = client.post("/v1/curves/circle", json={"center": [1, 2, 3], "radius": 2.5}).json()["curve"]
    t = np.linspace(0.01, 0.99, 37)
    t = t[np.min(np.abs(t[:, None] - [0.25, 0.5, 0.75]), axis=1) > 1e-3]  # C'' jumps at the knots
    h = 1e-6
    body = client.post("/v1/curves/evaluate", json={"curve": circle, "params": t.tolist(), "derivatives": 1}).json()
    plus = client.post("/v1/curves/evaluate", json={"curve": circle, "params": (t + h).tolist()}).json()["points"]
    minus = client.post("/v1/curves/evaluate", json={"curve": circle, "params": (t - h).tolist()}).json()["points"]
    central = (np.array(plus) - np.array(minus)) / (2 * h)
    # central differences: error ~ h^2 |C'''| (|C'''| of this circle is below 1e4), plus rounding 1e-16 / h
    np.testing.assert_allclose(body["derivatives"][0], central, rtol=0, atol=1e-5)


def test_union_errors_point_into_the_member_that_fits(client) -> None:
    error = error_of(client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": {"count": 0}}))
    assert error["field"] == "params.count"
    error = error_of(client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": [0.5, "x"]}))
    assert error["field"] == "params[1]"


def test_evaluate_empty_params(client) -> None:
    body = client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": [], "derivatives": 1}).json()
    assert body == {"params": [], "points": [], "derivatives": [[]]}


@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=30))
def test_evaluate_property_matches_scipy(client, params) -> None:
    response = client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": params})
    assert response.status_code == 200
    np.testing.assert_allclose(response.json()["points"], scipy_curve(CUBIC)(np.array(params)), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("change", "field", "code"),
    [
        ({"knots": [0, 0, 0, 0, 0.7, 0.3, 1, 1, 1, 1]}, "curve.knots[5]", "invalid_geometry"),
        ({"knots": [0, 0, 0, 0, 1, 1, 1, 1]}, "curve.knots", "invalid_geometry"),
        ({"weights": [1, 1, -1, 1, 1, 1]}, "curve.weights[2]", "invalid_geometry"),
        ({"weights": [1, 1]}, "curve.weights", "invalid_geometry"),
        ({"degree": 0}, "curve.degree", "validation_error"),
        ({"degree": 26}, "curve.degree", "validation_error"),
        ({"degree": "3"}, "curve.degree", "validation_error"),
        ({"control_points": [[0, 0], [1, "x"], [2, 2], [3, 3], [4, 4], [5, 5]]}, "curve.control_points[1][1]",
         "validation_error"),
        ({"control_points": [[0, 0], [1, 1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]}, "curve.control_points",
         "invalid_geometry"),
        ({"colour": "red"}, "curve.colour", "validation_error"),
        ({"type": "bspline_surface"}, "curve.type", "validation_error"),
    ],
)
def test_evaluate_bad_curve_names_the_field(client, change, field, code) -> None:
    response = client.post("/v1/curves/evaluate", json={"curve": {**CUBIC, **change}, "params": [0.5]})
    assert response.status_code == 422, response.text
    error = error_of(response)
    assert error["field"] == field, error
    assert error["code"] == code


def test_evaluate_parameter_outside_domain(client) -> None:
    error = error_of(client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": [0.5, 1.5]}))
    assert error["field"] == "params[1]", error
    assert error["message"] == "params[1]=1.5 is outside the domain [0.0, 1.0]"


@pytest.mark.parametrize(
    "body",
    [
        b'{"curve": {}, "params": [NaN]}',
        b'{"curve": {}, "params": [Infinity]}',
        b'{"curve": {}, "params": [-Infinity]}',
        b'{"curve": {}, "params": [1e400]}',
    ],
)
def test_non_finite_json_is_refused(client, body) -> None:
    response = client.post("/v1/curves/evaluate", content=body, headers={"content-type": "application/json"})
    assert response.status_code == 422
    error = error_of(response)
    assert error["code"] == "invalid_json" and error["field"] == "body"


@pytest.mark.parametrize(
    ("body", "headers"),
    [
        (b'{"curve": ', {"content-type": "application/json"}),
        (b"\xff\xfe\x00garbage", {"content-type": "application/json"}),
        (b"[" * 10_000 + b"]" * 10_000, {"content-type": "application/json"}),
        (b'{"curve": 1}', {"content-type": "text/plain"}),
        (b'{"curve": 1}', {}),
        (b"", {"content-type": "application/json"}),
        (b"[]", {"content-type": "application/json"}),
        (b'"a string"', {"content-type": "application/json"}),
    ],
)
def test_malformed_bodies_get_422(client, body, headers) -> None:
    response = client.post("/v1/curves/evaluate", content=body, headers=headers)
    assert response.status_code == 422, response.text
    error_of(response)


def test_limits(small_client) -> None:
    params = {"curve": CUBIC, "params": list(np.linspace(0, 1, 21))}
    error = error_of(small_client.post("/v1/curves/evaluate", json=params))
    assert (error["code"], error["field"]) == ("limit_exceeded", "params")
    # derivatives count against the same budget: 7 parameters x 3 orders = 21 > 20
    error = error_of(small_client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": [0.1] * 7,
                                                                     "derivatives": 2}))
    assert error["code"] == "limit_exceeded"
    assert small_client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": {"count": 20}}).status_code == 200
    error = error_of(small_client.post("/v1/curves/evaluate", json={"curve": CUBIC, "params": {"count": 21}}))
    assert error["code"] == "limit_exceeded"
    many = dict(CUBIC, control_points=[[i, 0, 0] for i in range(13)], knots=list(range(17)))
    error = error_of(small_client.post("/v1/curves/evaluate", json={"curve": many, "params": [5]}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "curve.control_points")
    error = error_of(small_client.post("/v1/curves/interpolate", json={"points": [[i, i * i] for i in range(11)]}))
    assert (error["code"], error["field"]) == ("limit_exceeded", "points")


def test_body_over_limit_gets_413_before_parsing(small_client) -> None:
    big = {"curve": CUBIC, "params": [0.5] * 2000}
    response = small_client.post("/v1/curves/evaluate", json=big)
    assert response.status_code == 413
    assert error_of(response)["code"] == "payload_too_large"


def test_streamed_body_over_limit_gets_413(small_client) -> None:
    def chunks():
        yield b'{"curve": {}, "params": ['
        for _ in range(1000):
            yield b"0.5, " * 10
        yield b"0.5]}"

    # No Content-Length: the limit is enforced while the body streams in.
    response = small_client.post("/v1/curves/evaluate", content=chunks(), headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert error_of(response)["code"] == "payload_too_large"


# -- interpolate / approximate ----------------------------------------------------------
@pytest.mark.parametrize("parametrization", ["uniform", "chord", "centripetal"])
@pytest.mark.parametrize("degree", [2, 3, 5])
def test_interpolate_six_points(client, parametrization, degree) -> None:
    response = client.post("/v1/curves/interpolate", json={"points": SIX_POINTS, "degree": degree,
                                                           "parametrization": parametrization})
    assert response.status_code == 200, response.text
    body = response.json()
    curve, parameters = body["curve"], np.array(body["parameters"])
    assert curve["degree"] == degree and len(curve["control_points"]) == 6
    assert parameters[0] == 0.0 and parameters[-1] == 1.0 and np.all(np.diff(parameters) > 0)
    # The defining identity: the curve passes through every point at its parameter.
    points = client.post("/v1/curves/evaluate", json={"curve": curve, "params": parameters.tolist()}).json()["points"]
    np.testing.assert_allclose(points, SIX_POINTS, rtol=0, atol=1e-12)
    # scipy solves the same collocation system given the same knots: the same curve.
    oracle = make_interp_spline(parameters, np.array(SIX_POINTS, float), k=degree, t=np.array(curve["knots"]))
    np.testing.assert_allclose(curve["control_points"], oracle.c, rtol=0, atol=1e-10)


def test_interpolate_chord_parameters_are_chord_lengths(client) -> None:
    body = client.post("/v1/curves/interpolate", json={"points": SIX_POINTS}).json()
    chords = np.linalg.norm(np.diff(np.array(SIX_POINTS, float), axis=0), axis=1)
    np.testing.assert_allclose(body["parameters"], np.concatenate(([0], np.cumsum(chords))) / chords.sum(), atol=1e-15)


def test_interpolate_closed(client) -> None:
    ring = [[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * pi, 9)[:-1]]
    body = client.post("/v1/curves/interpolate", json={"points": ring, "closed": True}).json()
    curve = body["curve"]
    params = body["parameters"]
    assert len(params) == 8
    points = client.post("/v1/curves/evaluate", json={"curve": curve, "params": params}).json()["points"]
    np.testing.assert_allclose(points, ring, atol=1e-12)
    # Closed with a repeated first point: the duplicate is dropped, parameters match the curve.
    again = client.post("/v1/curves/interpolate", json={"points": [*ring, ring[0]], "closed": True}).json()
    assert again["parameters"] == params and again["curve"] == curve


def test_interpolate_errors(client) -> None:
    error = error_of(client.post("/v1/curves/interpolate", json={"points": [[0, 0], [0, 0], [1, 1], [2, 0]]}))
    assert error["field"] == "points[1]" and error["code"] == "invalid_geometry"
    error = error_of(client.post("/v1/curves/interpolate", json={"points": [[0, 0], [1, 1]], "degree": 3}))
    assert error["field"] == "points"
    error = error_of(client.post("/v1/curves/interpolate", json={"points": SIX_POINTS, "parametrization": "arc"}))
    assert error["field"] == "parametrization" and error["code"] == "validation_error"
    error = error_of(client.post("/v1/curves/interpolate", json={"points": SIX_POINTS, "start_derivative": [1, 0]}))
    assert error["field"] == "start_derivative"


def test_approximate_solves_the_normal_equations(client, rng) -> None:
    t = np.linspace(0, 1, 40)
    points = np.column_stack((t, np.sin(3 * t) + 0.01 * rng.standard_normal(40), t**2))
    response = client.post("/v1/curves/approximate", json={"points": points.tolist(), "degree": 3, "n_control": 8})
    assert response.status_code == 200, response.text
    body = response.json()
    curve, u = body["curve"], np.array(body["parameters"])
    knots, control = np.array(curve["knots"]), np.array(curve["control_points"])
    np.testing.assert_allclose(control[0], points[0], atol=1e-15)
    np.testing.assert_allclose(control[-1], points[-1], atol=1e-15)
    # Least squares with fixed ends: the residual is orthogonal to every interior basis function.
    basis = BSpline.design_matrix(u, knots, 3).toarray()
    residual = points - basis @ control
    np.testing.assert_allclose(basis[:, 1:-1].T @ residual, 0, atol=1e-10)
    distances = np.linalg.norm(residual, axis=1)
    assert body["max_error"] == pytest.approx(distances.max(), rel=1e-9)
    assert body["mean_error"] == pytest.approx(distances.mean(), rel=1e-9)


def test_approximate_errors(client) -> None:
    error = error_of(client.post("/v1/curves/approximate", json={"points": SIX_POINTS, "n_control": 9}))
    assert error["field"] == "n_control"
    error = error_of(client.post("/v1/curves/approximate", json={"points": SIX_POINTS}))
    assert error["field"] == "n_control" and error["code"] == "validation_error"


# -- primitives ------------------------------------------------------------------------------
def test_circle_keeps_its_radius(client) -> None:
    response = client.post("/v1/curves/circle", json={"center": [1, -2, 3], "radius": 4.5, "normal": [1, 1, 1]})
    assert response.status_code == 200
    curve = response.json()["curve"]
    assert curve["knots"] == [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]
    assert curve["weights"][1] == pytest.approx(sqrt(0.5), abs=1e-16)
    points = np.array(client.post("/v1/curves/evaluate", json={"curve": curve, "params": {"count": 101}})
                      .json()["points"])
    np.testing.assert_allclose(np.linalg.norm(points - [1, -2, 3], axis=1), 4.5, rtol=1e-14)
    np.testing.assert_allclose((points - [1, -2, 3]) @ np.array([1, 1, 1]), 0, atol=1e-13)


def test_arc_spans_its_angles(client) -> None:
    body = client.post("/v1/curves/arc", json={"center": [0, 0], "radius": 2, "start_angle": pi / 6,
                                               "end_angle": pi}).json()
    points = np.array(client.post("/v1/curves/evaluate", json={"curve": body["curve"], "params": {"count": 50}})
                      .json()["points"])
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 2, rtol=1e-14)
    np.testing.assert_allclose(points[0], [2 * np.cos(pi / 6), 2 * np.sin(pi / 6)], atol=1e-15)
    np.testing.assert_allclose(points[-1], [-2, 0], atol=1e-15)
    angles = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    assert np.all(np.diff(angles) > 0)


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/v1/curves/circle", {"center": [0, 0, 0], "radius": 0}, "radius"),
        ("/v1/curves/circle", {"center": [0, 0, 0], "radius": 1, "normal": [0, 0, 0]}, "normal"),
        ("/v1/curves/circle", {"center": [0, 0], "radius": 1, "normal": [0, 0, 1]}, "normal"),
        ("/v1/curves/circle", {"center": [0, 0, 0, 0], "radius": 1}, "center"),
        ("/v1/curves/arc", {"center": [0, 0], "radius": 1, "start_angle": 1, "end_angle": 0.5}, "end_angle"),
        ("/v1/curves/arc", {"center": [0, 0], "radius": 1, "end_angle": 7}, "end_angle"),
    ],
)
def test_primitive_errors(client, path, body, field) -> None:
    response = client.post(path, json=body)
    assert response.status_code == 422
    assert error_of(response)["field"] == field


# -- knot insertion, Bezier joining -------------------------------------------------------------
@pytest.mark.parametrize(("t", "times"), [(0.25, 1), (0.3, 2), (0.5, 3), (0.9, 1)])
def test_insert_knot_keeps_the_shape(client, t, times) -> None:
    response = client.post("/v1/curves/insert-knot", json={"curve": CUBIC, "t": t, "times": times})
    assert response.status_code == 200, response.text
    refined = response.json()["curve"]
    assert len(refined["control_points"]) == len(CUBIC["control_points"]) + times
    assert refined["knots"].count(t) == CUBIC["knots"].count(t) + times
    params = np.linspace(0, 1, 301)
    np.testing.assert_allclose(scipy_curve(refined)(params), scipy_curve(CUBIC)(params), rtol=0, atol=1e-13)


def test_insert_knot_in_a_circle_keeps_the_circle(client) -> None:
    circle = client.post("/v1/curves/circle", json={"center": [0, 0, 0], "radius": 3}).json()["curve"]
    refined = client.post("/v1/curves/insert-knot", json={"curve": circle, "t": 0.1, "times": 2}).json()["curve"]
    params = {"count": 64}
    before = client.post("/v1/curves/evaluate", json={"curve": circle, "params": params}).json()["points"]
    after = client.post("/v1/curves/evaluate", json={"curve": refined, "params": params}).json()["points"]
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"curve": CUBIC, "t": 0.3, "times": 3}, "times"),
        ({"curve": CUBIC, "t": 1.0}, "t"),
        ({"curve": CUBIC, "t": -0.5}, "t"),
        ({"curve": CUBIC, "t": 0.5, "times": 0}, "times"),
    ],
)
def test_insert_knot_errors(client, body, field) -> None:
    response = client.post("/v1/curves/insert-knot", json=body)
    assert response.status_code == 422
    assert error_of(response)["field"] == field


def test_join_bezier(client) -> None:
    first = [[0, 0], [1, 2], [2, 0]]
    second = {"control_points": [[2, 0], [3, -2], [4, 0]], "weights": [1, 2, 1]}
    response = client.post("/v1/curves/join-bezier", json={"pieces": [first, second]})
    assert response.status_code == 200, response.text
    curve = response.json()["curve"]
    assert curve["knots"] == [0, 0, 0, 1, 1, 2, 2, 2]
    assert len(curve["control_points"]) == 5
    s = np.linspace(0, 1, 11)
    points = np.array(client.post("/v1/curves/evaluate", json={"curve": curve, "params": s.tolist()})
                      .json()["points"])
    # Bezier by Bernstein polynomials (piece 0 spans [0, 1]).
    bernstein = np.column_stack(((1 - s) ** 2, 2 * s * (1 - s), s**2))
    np.testing.assert_allclose(points, bernstein @ np.array(first, float), atol=1e-14)
    # The rational piece on [1, 2]: (sum B_i w_i P_i) / (sum B_i w_i).
    late = np.array(client.post("/v1/curves/evaluate", json={"curve": curve, "params": (1 + s).tolist()})
                    .json()["points"])
    w = np.array(second["weights"], float)
    numerator = (bernstein * w) @ np.array(second["control_points"], float)
    np.testing.assert_allclose(late, numerator / (bernstein @ w)[:, None], atol=1e-14)


def test_join_bezier_gap_is_refused(client) -> None:
    response = client.post("/v1/curves/join-bezier", json={"pieces": [[[0, 0], [1, 1]], [[1.5, 1], [2, 0]]]})
    assert response.status_code == 422
    assert error_of(response)["field"] == "pieces[1]"
