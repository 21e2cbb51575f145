"""The playground at ``/``, driven in headless Chromium against a real uvicorn process.

What the issue lists: five clicked points give a curve path; switching the parametrization changes
it; the drawn interpolating curve passes within a pixel of the clicked points; approximation with
fewer control points shows the max and mean error; revolve shows a non-empty WebGL canvas; the STEP
download is a file the service reads back; no console errors. Also: the NURBS tab (basis panels,
weights, knot insertion, live knot validation, drag and delete), keyboard use and a 390 px phone.
Screenshots of each tab are saved under pytest's ``tmp_path``.
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import geometry

pytestmark = pytest.mark.slow

#: The drawn curve must pass this close (CSS pixels) to each clicked point (the issue's "within a pixel").
PIXEL = 1.0
#: Where the tests click, as fractions of the sketch's box (inside the grid, distinct, left to right).
FIVE_POINTS = [(0.08, 0.80), (0.30, 0.25), (0.50, 0.62), (0.72, 0.18), (0.93, 0.70)]
NINE_POINTS = [(0.05 + 0.11 * i, 0.5 + 0.3 * np.sin(1.3 * i) + 0.04 * (-1) ** i) for i in range(9)]
#: Seconds for OpenCascade work (revolve, model, mesh) on a cold worker.
SLOW_MS = 120_000


def ready(page: Any, url: str = "/") -> None:
    page.goto(url)
    page.wait_for_selector("body[data-ready=true]")


def settle(page: Any, panel: str, timeout: float = 30_000) -> None:
    """Wait until the tab's updates (API calls) are done."""
    page.wait_for_function("(id) => document.getElementById(id).dataset.busy === 'false'", arg=f"panel-{panel}",
                           timeout=timeout)


def screenshot(page: Any, tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    assert Image.open(path).size[0] > 0
    return path


def click_points(page: Any, sketch: str, fractions: list[tuple[float, float]], panel: str) -> list[tuple[float, float]]:
    locator = page.get_by_test_id(sketch)
    locator.scroll_into_view_if_needed()
    box = locator.bounding_box()
    clicks = [(box["x"] + fx * box["width"], box["y"] + fy * box["height"]) for fx, fy in fractions]
    for x, y in clicks:
        page.mouse.click(x, y)
        settle(page, panel)
    return clicks


def screen_matrix(page: Any, testid: str) -> np.ndarray:
    """The element's SVG-user-units-to-viewport matrix [[a, c, e], [b, d, f]]."""
    a, b, c, d, e, f = page.evaluate(
        "(id) => { const m = document.querySelector(`[data-testid='${id}']`).getScreenCTM();"
        " return [m.a, m.b, m.c, m.d, m.e, m.f]; }",
        testid,
    )
    return np.array([[a, c, e], [b, d, f]])


def path_vertices(d: str | None) -> np.ndarray:
    """(k, 2) vertices of the page's ``M x y L x y ...`` paths."""
    assert d, "the path is empty"
    pairs = re.findall(r"[ML](-?\d+(?:\.\d+)?) (-?\d+(?:\.\d+)?)", d)
    assert len(pairs) == d.count("M") + d.count("L")
    return np.array(pairs, dtype=np.float64)


def drawn_on_screen(page: Any, testid: str) -> np.ndarray:
    vertices = path_vertices(page.get_by_test_id(testid).get_attribute("d"))
    matrix = screen_matrix(page, testid)
    return vertices @ matrix[:, :2].T + matrix[:, 2]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each of ``points`` (k, 2) to the polyline (m, 2)."""
    a = polyline[:-1][None]
    b = polyline[1:][None]
    p = points[:, None]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0, 1)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(p - closest, axis=-1), axis=1)


def count(page: Any, prefix: str) -> int:
    return int(page.evaluate("(p) => document.querySelectorAll(`[data-testid^='${p}-']`).length", prefix))


# -- Interpolation -------------------------------------------------------------
def test_interpolation_through_the_clicked_points(page: Any, tmp_path: Path) -> None:
    ready(page, "/#interpolation")
    curve = page.get_by_test_id("interp-curve")
    assert not curve.get_attribute("d")
    clicks = np.array(click_points(page, "interp-sketch", FIVE_POINTS, "interpolation"))
    assert count(page, "interp-point") == 5
    # The data points sit where the mouse clicked.
    for i, (x, y) in enumerate(clicks):
        centre = page.evaluate(
            "(id) => { const c = document.querySelector(`[data-testid='${id}']`); const m = c.getScreenCTM();"
            " return [m.a * c.cx.baseVal.value + m.c * c.cy.baseVal.value + m.e,"
            " m.b * c.cx.baseVal.value + m.d * c.cy.baseVal.value + m.f]; }",
            f"interp-point-{i}",
        )
        assert np.hypot(centre[0] - x, centre[1] - y) < 0.05
    drawn = {}
    for method in ("chord", "centripetal", "uniform"):
        with page.expect_response(lambda r: r.url.endswith("/v1/curves/interpolate")) as info:
            if method == "chord":
                page.get_by_test_id("interp-degree").select_option("2")
            else:
                page.get_by_test_id(f"interp-param-{method}").check()
        settle(page, "interpolation")
        request = info.value.request.post_data_json
        fit = info.value.json()
        assert request["parametrization"] == method and request["degree"] == 2
        # What the page shows is the API's fit, and the API's fit is the kernel's.
        expected = geometry.interpolate(request["points"], 2, method)
        np.testing.assert_allclose(fit["curve"]["control_points"], expected.control_points, rtol=0, atol=1e-12)
        shown = [float(v) for v in page.get_by_test_id("interp-parameters").text_content().split(",")]
        np.testing.assert_allclose(shown, geometry.parametrize(request["points"], method), rtol=1e-4, atol=1e-9)
        assert count(page, "interp-control-point") == 5
        polyline = drawn_on_screen(page, "interp-curve")
        distances = distance_to_polyline(clicks, polyline)
        assert distances.max() <= PIXEL, f"{method}: the curve misses a clicked point by {distances.max():.3f} px"
        drawn[method] = polyline
        screenshot(page, tmp_path, f"interpolation-{method}")
    # Switching the parametrization changed the drawn curve.
    for a, b in (("chord", "centripetal"), ("centripetal", "uniform"), ("chord", "uniform")):
        assert drawn[a].shape != drawn[b].shape or np.abs(drawn[a] - drawn[b]).max() > 2.0, (a, b)


# -- Approximation -------------------------------------------------------------
def test_approximation_shows_the_errors(page: Any, tmp_path: Path) -> None:
    ready(page, "/#approximation")
    click_points(page, "approx-sketch", NINE_POINTS, "approximation")
    assert count(page, "approx-point") == 9
    n_control = page.get_by_test_id("approx-n-control")
    with page.expect_response(lambda r: r.url.endswith("/v1/curves/approximate")) as info:
        n_control.fill("4")
    settle(page, "approximation")
    request = info.value.request.post_data_json
    fit = info.value.json()
    assert request["n_control"] == 4 and len(request["points"]) == 9
    expected = geometry.approximate(request["points"], 3, 4, "chord")
    assert fit["max_error"] == pytest.approx(expected.max_error, rel=1e-9, abs=1e-12)
    shown_max = float(page.get_by_test_id("approx-max-error").text_content())
    shown_mean = float(page.get_by_test_id("approx-mean-error").text_content())
    assert shown_max == pytest.approx(fit["max_error"], rel=1e-4)
    assert shown_mean == pytest.approx(fit["mean_error"], rel=1e-4)
    assert 0 < shown_mean <= shown_max
    assert count(page, "approx-control-point") == 4
    assert page.get_by_test_id("approx-curve").get_attribute("d")
    screenshot(page, tmp_path, "approximation")
    # More control points fit better.
    n_control.fill("7")
    settle(page, "approximation")
    assert float(page.get_by_test_id("approx-max-error").text_content()) < shown_max
    assert count(page, "approx-control-point") == 7


def test_approximation_from_a_pasted_list_and_its_errors(page: Any, page_errors: Any) -> None:
    ready(page, "/#approximation")
    text = page.get_by_test_id("approx-points-text")
    text.fill("1 1\n2 3\n3 2\n4 4\n5 1\n6 3")
    page.get_by_test_id("approx-points-apply").click()
    settle(page, "approximation")
    assert count(page, "approx-point") == 6
    assert page.get_by_test_id("approx-max-error").text_content() != "–"
    # A list that is not numbers: said next to the text field, nothing sent.
    text.fill("1 1\n2 x")
    page.get_by_test_id("approx-points-apply").click()
    error = page.get_by_test_id("approx-text-error")
    assert error.is_visible() and "line 2" in error.text_content()
    # Two equal consecutive points: the API refuses chord-length parameters; its message is shown next to the points.
    page_errors.allow(422)
    text.fill("1 1\n2 3\n2 3\n4 4\n5 1\n6 3")
    page.get_by_test_id("approx-points-apply").click()
    settle(page, "approximation")
    error = page.get_by_test_id("approx-points-error")
    assert error.is_visible(), page.content()
    assert error.get_attribute("data-field").startswith("points")
    assert page.get_by_test_id("approx-max-error").text_content() == "–"


# -- NURBS ---------------------------------------------------------------------
def test_nurbs_editor(page: Any, page_errors: Any, tmp_path: Path) -> None:
    ready(page)
    settle(page, "nurbs")
    assert page.get_by_test_id("nurbs-curve").get_attribute("d")
    assert count(page, "nurbs-control-point") == 6
    assert count(page, "nurbs-basis-N") == 6
    assert page.get_by_test_id("nurbs-rational-card").is_hidden()
    knots = page.get_by_test_id("nurbs-knots").input_value().split()
    np.testing.assert_allclose([float(k) for k in knots], geometry.open_uniform_knots(6, 3), rtol=0, atol=1e-11)

    # A weight that differs brings the rational basis R_i,p.
    with page.expect_response(lambda r: r.url.endswith("/v1/plots/basis/values")) as info:
        page.get_by_test_id("nurbs-weight-2").fill("4")
    settle(page, "nurbs")
    assert info.value.request.post_data_json["curve"]["weights"] == [1, 1, 4, 1, 1, 1]
    assert page.get_by_test_id("nurbs-rational-card").is_visible()
    assert count(page, "nurbs-basis-R") == 6
    screenshot(page, tmp_path, "nurbs")

    # Click to add a point: one more basis function and knot.
    click_points(page, "nurbs-sketch", [(0.8, 0.5)], "nurbs")
    assert count(page, "nurbs-control-point") == 7
    assert count(page, "nurbs-basis-N") == 7
    assert len(page.get_by_test_id("nurbs-knots").input_value().split()) == 11

    # Uniform knots: the domain is [p, n + 1].
    page.get_by_test_id("nurbs-knot-mode-uniform").check()
    settle(page, "nurbs")
    assert page.get_by_test_id("nurbs-knots").input_value().split() == [str(i) for i in range(11)]
    assert "[3, 7]" in page.get_by_test_id("nurbs-domain").text_content()
    page.get_by_test_id("nurbs-knot-mode-open-uniform").check()
    settle(page, "nurbs")

    # Knot insertion: one more control point, the same curve.
    before = path_vertices(page.get_by_test_id("nurbs-curve").get_attribute("d"))
    page.get_by_test_id("nurbs-insert-t").fill("0.3")
    page.get_by_test_id("nurbs-insert-knot").click()
    page.wait_for_function("() => document.querySelector(\"[data-testid='nurbs-insert-result']\").textContent !== ''")
    settle(page, "nurbs")
    assert count(page, "nurbs-control-point") == 8
    assert page.locator("circle.inserted").count() >= 1
    assert page.get_by_test_id("nurbs-previous-polygon").get_attribute("d")
    after = path_vertices(page.get_by_test_id("nurbs-curve").get_attribute("d"))
    assert after.shape == before.shape
    # 400 samples of one curve on one domain: the points agree to the 3 decimals (of 100 units per sketch unit) written.
    assert np.abs(after - before).max() <= 0.002
    assert page.get_by_test_id("nurbs-knot-mode-custom").is_checked()
    assert "0.3" in page.get_by_test_id("nurbs-knots").input_value().split()

    # Custom knots are validated live by the API; the error is shown next to the knot field.
    page_errors.allow(422)
    knot_field = page.get_by_test_id("nurbs-knots")
    good = knot_field.input_value()
    values = good.split()
    values[5], values[6] = values[6], values[5]
    knot_field.fill(" ".join(values))
    error = page.get_by_test_id("nurbs-knots-error")
    error.wait_for(state="visible")
    assert "non-decreasing" in error.text_content()
    assert error.get_attribute("data-field").startswith("curve.knots[")
    assert knot_field.get_attribute("aria-invalid") == "true"
    assert not page.get_by_test_id("nurbs-curve").get_attribute("d")
    knot_field.fill(good)
    error.wait_for(state="hidden")
    settle(page, "nurbs")
    assert page.get_by_test_id("nurbs-curve").get_attribute("d")
    # A weight the API refuses is shown next to the weights, its field marked.
    page.get_by_test_id("nurbs-weight-1").fill("-1")
    weights_error = page.get_by_test_id("nurbs-weights-error")
    weights_error.wait_for(state="visible")
    assert weights_error.get_attribute("data-field") == "curve.weights[1]"
    assert page.get_by_test_id("nurbs-weight-1").get_attribute("aria-invalid") == "true"
    page.get_by_test_id("nurbs-weight-1").fill("1")
    weights_error.wait_for(state="hidden")
    settle(page, "nurbs")

    # Drag a control point: it moves and the curve follows.
    point = page.get_by_test_id("nurbs-control-point-0")
    box = point.bounding_box()
    # Whole pixels: the browser's mouse events land on integer CSS pixels.
    x, y = round(box["x"] + box["width"] / 2), round(box["y"] + box["height"] / 2)
    before = page.get_by_test_id("nurbs-curve").get_attribute("d")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 40, y - 30, steps=5)
    page.mouse.up()
    settle(page, "nurbs")
    moved = point.bounding_box()
    # Centres (the box grows with the focus ring's stroke).
    assert moved["x"] + moved["width"] / 2 - x == pytest.approx(40 + box["x"] + box["width"] / 2 - x, abs=0.05)
    assert moved["y"] + moved["height"] / 2 - y == pytest.approx(-30 + box["y"] + box["height"] / 2 - y, abs=0.05)
    assert page.get_by_test_id("nurbs-curve").get_attribute("d") != before
    # Right-click deletes it.
    point.click(button="right")
    settle(page, "nurbs")
    assert count(page, "nurbs-control-point") == 7


def test_nurbs_plot_downloads(page: Any, tmp_path: Path) -> None:
    ready(page)
    settle(page, "nurbs")
    with page.expect_download() as info:
        page.get_by_test_id("nurbs-download-basis-svg").click()
    path = tmp_path / "basis.svg"
    info.value.save_as(path)
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    assert len([e for e in root.iter("{http://www.w3.org/2000/svg}path") if e.get("class") == "basis"]) == 6
    with page.expect_download() as info:
        page.get_by_test_id("nurbs-download-basis-png").click()
    path = tmp_path / "basis.png"
    info.value.save_as(path)
    assert Image.open(path).size == (800, 480)


# -- Revolve -------------------------------------------------------------------
def canvas_coverage(page: Any) -> float:
    """Share of the WebGL canvas's pixels that differ from its clear color (read back from the canvas)."""
    return float(page.evaluate(
        """() => {
            const canvas = document.querySelector("[data-testid='revolve-canvas']");
            const copy = document.createElement('canvas');
            copy.width = canvas.width; copy.height = canvas.height;
            const context = copy.getContext('2d');
            context.drawImage(canvas, 0, 0);
            const data = context.getImageData(0, 0, copy.width, copy.height).data;
            let differ = 0;
            for (let i = 0; i < data.length; i += 4) {
                const d = Math.abs(data[i] - 0xee) + Math.abs(data[i + 1] - 0xf1) + Math.abs(data[i + 2] - 0xf5);
                if (d > 30) differ++;
            }
            return differ / (data.length / 4);
        }"""
    ))


def test_revolve_shows_the_surface_and_downloads_read_back(page: Any, tmp_path: Path) -> None:
    from service.exchange import import_model

    ready(page)
    settle(page, "nurbs")
    page.get_by_test_id("tab-revolve").click()
    # Nothing is revolved until the user chooses the profile (issue 12).
    page.get_by_test_id("revolve-profile").select_option("nurbs")
    settle(page, "revolve", timeout=SLOW_MS)
    info = page.get_by_test_id("revolve-mesh-info")
    page.wait_for_function(
        "() => document.querySelector(\"[data-testid='revolve-mesh-info']\").textContent.includes('triangles')",
        timeout=SLOW_MS,
    )
    assert page.get_by_test_id("revolve-error").is_hidden()
    assert page.get_by_test_id("revolve-overlay").is_hidden()
    coverage = canvas_coverage(page)
    assert coverage > 0.02, f"the WebGL canvas is (nearly) empty: {coverage:.4f}"
    # The canvas as the user sees it, too (a screenshot of the element).
    shot = np.asarray(Image.open(io.BytesIO(page.get_by_test_id("revolve-canvas").screenshot())).convert("RGB"))
    assert np.count_nonzero(np.abs(shot.astype(int) - [0xEE, 0xF1, 0xF5]).sum(axis=2) > 30) > 0.02 * shot[..., 0].size
    coarse = int(page.get_by_test_id("revolve-canvas").get_attribute("data-triangles"))
    assert coarse > 0 and "triangles" in info.text_content()
    screenshot(page, tmp_path, "revolve")
    # A finer tolerance: more triangles.
    page.get_by_test_id("revolve-tolerance").fill("0")
    page.wait_for_function(
        "(n) => Number(document.querySelector(\"[data-testid='revolve-canvas']\").dataset.triangles) > n",
        arg=coarse, timeout=SLOW_MS,
    )
    # Downloads: files the service reads back.
    files = {}
    for fmt, extensions in (("step", (".step", ".stp")), ("iges", (".iges", ".igs")), ("stl", (".stl",)),
                            ("glb", (".glb",))):
        link = page.get_by_test_id(f"download-{fmt}")
        assert link.get_attribute("aria-disabled") == "false"
        with page.expect_download(timeout=SLOW_MS) as download:
            link.click()
        name = download.value.suggested_filename
        assert name.lower().endswith(extensions), name
        path = tmp_path / name
        download.value.save_as(path)
        files[fmt] = path.read_bytes()
    step = import_model(files["step"], "step")
    assert step.model.parts[0].brep is not None or step.model.parts[0].faces, "the STEP file has no faces"
    assert files["step"].startswith(b"ISO-10303-21;")
    iges = import_model(files["iges"], "iges")
    assert iges.model.parts[0].brep is not None or iges.model.parts[0].faces
    import trimesh

    mesh = trimesh.load(io.BytesIO(files["stl"]), file_type="stl")
    assert len(mesh.faces) > 0
    import pygltflib

    gltf = pygltflib.GLTF2.load_from_bytes(files["glb"])
    assert gltf.meshes and gltf.accessors


def test_revolve_errors_are_shown_next_to_the_control(page: Any, page_errors: Any) -> None:
    ready(page)
    settle(page, "nurbs")
    page.get_by_test_id("tab-revolve").click()
    page.get_by_test_id("revolve-profile").select_option("nurbs")
    settle(page, "revolve", timeout=SLOW_MS)
    page_errors.allow(422)
    page.get_by_test_id("revolve-axis").select_option("custom")
    page.get_by_test_id("revolve-direction-x").fill("0")
    page.get_by_test_id("revolve-direction-y").fill("0")
    error = page.get_by_test_id("revolve-axis-error")
    error.wait_for(state="visible", timeout=SLOW_MS)
    assert error.get_attribute("data-field").startswith("axis_direction")
    assert page.get_by_test_id("download-step").get_attribute("aria-disabled") == "true"
    page.get_by_test_id("revolve-direction-y").fill("1")
    error.wait_for(state="hidden", timeout=SLOW_MS)
    page.get_by_test_id("revolve-angle").fill("400")
    angle_error = page.get_by_test_id("revolve-angle-error")
    angle_error.wait_for(state="visible", timeout=SLOW_MS)
    assert angle_error.get_attribute("data-field") == "angle"
    # An empty profile tab: said next to the profile selector, nothing sent.
    page.get_by_test_id("revolve-angle").fill("180")
    page.get_by_test_id("revolve-profile").select_option("interpolation")
    profile_error = page.get_by_test_id("revolve-profile-error")
    profile_error.wait_for(state="visible")
    assert "no curve" in profile_error.text_content()


# -- keyboard and phone ----------------------------------------------------------
def test_keyboard(page: Any) -> None:
    ready(page)
    settle(page, "nurbs")
    page.get_by_test_id("tab-nurbs").focus()
    page.keyboard.press("ArrowRight")
    assert page.get_by_test_id("tab-interpolation").get_attribute("aria-selected") == "true"
    assert page.evaluate("() => document.activeElement.dataset.testid") == "tab-interpolation"
    assert page.get_by_test_id("panel-interpolation").is_visible()
    page.keyboard.press("End")
    assert page.get_by_test_id("tab-convert").get_attribute("aria-selected") == "true"
    page.keyboard.press("Home")
    assert page.get_by_test_id("tab-nurbs").get_attribute("aria-selected") == "true"
    # Tab from the tab list reaches the control points; arrows move one, Delete removes it.
    for _ in range(20):
        page.keyboard.press("Tab")
        if page.evaluate("() => document.activeElement.dataset.testid") == "nurbs-control-point-0":
            break
    else:
        pytest.fail("Tab never reached the first control point")
    point = page.get_by_test_id("nurbs-control-point-0")
    cx = float(point.get_attribute("cx"))
    before = page.get_by_test_id("nurbs-curve").get_attribute("d")
    page.keyboard.press("ArrowRight")
    settle(page, "nurbs")
    assert float(point.get_attribute("cx")) == pytest.approx(cx + 5.0, abs=1e-6)  # 0.05 sketch units
    assert page.get_by_test_id("nurbs-curve").get_attribute("d") != before
    page.keyboard.press("Delete")
    settle(page, "nurbs")
    assert count(page, "nurbs-control-point") == 5
    page.get_by_test_id("nurbs-add-point").focus()
    page.keyboard.press("Enter")
    settle(page, "nurbs")
    assert count(page, "nurbs-control-point") == 6
    # Points typed into the interpolation tab's list.
    page.get_by_test_id("tab-interpolation").click()
    page.get_by_test_id("interp-points-text").fill("1 1\n3 4\n5 2\n7 5\n9 1")
    page.get_by_test_id("interp-points-apply").focus()
    page.keyboard.press("Enter")
    settle(page, "interpolation")
    assert count(page, "interp-point") == 5 and page.get_by_test_id("interp-curve").get_attribute("d")


@pytest.mark.parametrize("viewport", [{"width": 390, "height": 844}])
def test_phone_layout(page: Any, tmp_path: Path) -> None:
    ready(page)
    settle(page, "nurbs")
    for tab in ("nurbs", "interpolation", "approximation", "revolve", "convert"):
        page.get_by_test_id(f"tab-{tab}").click()
        if tab == "revolve":
            settle(page, "revolve", timeout=SLOW_MS)
        width = page.evaluate("() => document.documentElement.scrollWidth")
        assert width <= 390, f"{tab}: the page is {width} px wide on a 390 px screen"
        sketch = {"nurbs": "nurbs-sketch", "interpolation": "interp-sketch", "approximation": "approx-sketch",
                  "revolve": "revolve-canvas", "convert": "convert-canvas"}[tab]
        box = page.get_by_test_id(sketch).bounding_box()
        assert box["width"] >= 300 and box["x"] >= 0 and box["x"] + box["width"] <= 390
        screenshot(page, tmp_path, f"phone-{tab}")
    # Tapping works on the phone too, and the interpolating curve still passes through the points.
    page.get_by_test_id("tab-interpolation").click()
    clicks = np.array(click_points(page, "interp-sketch", FIVE_POINTS[:4], "interpolation"))
    assert distance_to_polyline(clicks, drawn_on_screen(page, "interp-curve")).max() <= PIXEL
