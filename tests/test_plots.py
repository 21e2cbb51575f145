"""Plots of curves and basis functions (``service.plots``): the numbers against oracles, the pictures parsed back.

Oracles: the recursive Cox-de Boor definition (``oracles.naive_basis``) and
the NURBS definition R_i = w_i N_i / sum_j w_j N_j for the sampled values;
partition of unity; the drawn SVG coordinates mapped back through the
picture's affine frame onto ``curve.evaluate``; PNGs decoded by Pillow.
"""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracles import naive_basis
from PIL import Image
from strategies import curves

import geometry
from service import plots

SVG = "{http://www.w3.org/2000/svg}"
#: SVG coordinates are written with 2 decimals: half a unit in the last place, plus float slack.
SVG_ROUNDING = 0.006
#: Against the recursive definition (as tests/test_basis.py).
NAIVE_ATOL = 1e-13


def parse_svg(text: str) -> ET.Element:
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    root = ET.fromstring(text.encode("utf-8"))
    assert root.tag == f"{SVG}svg"
    return root


def path_points(d: str) -> np.ndarray:
    """(k, 2) vertices of an ``M x,y L x,y ...`` path."""
    assert d.startswith("M")
    pairs = re.findall(r"[ML](-?\d+(?:\.\d+)?),(-?\d+(?:\.\d+)?)", d)
    assert len(pairs) == d.count("M") + d.count("L")
    return np.array(pairs, dtype=np.float64)


def paths(root: ET.Element, css_class: str) -> list[ET.Element]:
    return [e for e in root.iter(f"{SVG}path") if e.get("class") == css_class]


def circles(root: ET.Element, css_class: str) -> np.ndarray:
    groups = [g for g in root.iter(f"{SVG}g") if g.get("class") == css_class]
    assert len(groups) == 1
    return np.array([[float(c.get("cx")), float(c.get("cy"))] for c in groups[0].iter(f"{SVG}circle")])


def affine_fit(data: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-axis ``pixels = scale * data + offset`` by least squares; returns scale, offset, max residual."""
    scale = np.empty(2)
    offset = np.empty(2)
    residual = 0.0
    for axis in range(2):
        design = np.column_stack((data[:, axis], np.ones(len(data))))
        (s, o), *_ = np.linalg.lstsq(design, pixels[:, axis], rcond=None)
        scale[axis], offset[axis] = s, o
        residual = max(residual, float(np.max(np.abs(design @ [s, o] - pixels[:, axis]))))
    return scale, offset, residual


# -- the numbers ---------------------------------------------------------------
@given(curves(max_degree=6, dims=(2,), clamped=None), st.integers(2, 40))
def test_basis_values_match_the_recursive_definition(curve: geometry.BSplineCurve, samples: int) -> None:
    values = plots.basis_values(curve.degree, curve.knots, curve.weights, samples)
    a, b = curve.domain
    assert values.domain == (a, b)
    assert values.t[0] == a and values.t[-1] == b
    assert np.all(np.diff(values.t) > 0)
    inside = curve.knots[(curve.knots > a) & (curve.knots < b)]
    assert np.isin(inside, values.t).all(), "every knot inside the domain is sampled"
    assert values.basis.shape == (curve.n_control, values.t.size)
    naive = np.array([naive_basis(curve.degree, curve.knots, curve.n_control, float(t)) for t in values.t]).T
    np.testing.assert_allclose(values.basis, naive, rtol=0, atol=NAIVE_ATOL)
    np.testing.assert_allclose(values.basis.sum(axis=0), 1.0, rtol=0, atol=1e-14)
    assert values.basis.min() >= -1e-15
    if curve.weights is not None and np.any(curve.weights != curve.weights[0]):
        assert values.rational is not None
        w = curve.weights[:, None]
        expected = w * naive / (w * naive).sum(axis=0, keepdims=True)
        np.testing.assert_allclose(values.rational, expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(values.rational.sum(axis=0), 1.0, rtol=0, atol=1e-14)
    else:
        assert values.rational is None


def test_equal_weights_give_no_rational_basis() -> None:
    knots = geometry.open_uniform_knots(5, 2)
    assert plots.basis_values(2, knots, [2.0] * 5).rational is None
    assert plots.basis_values(2, knots, None).rational is None
    assert plots.basis_values(2, knots, [1, 1, 1.5, 1, 1]).rational is not None


def test_basis_values_are_read_only() -> None:
    values = plots.basis_values(3, geometry.open_uniform_knots(6, 3), [1, 2, 1, 1, 1, 1], 16)
    for array in (values.t, values.basis, values.rational, values.knots):
        assert array is not None and not array.flags.writeable


def test_rational_curve_is_the_rational_basis_times_the_points(rng: np.random.Generator) -> None:
    # C(t) = sum_i R_i(t) P_i: the sampled R reproduce the kernel's NURBS evaluation.
    points = rng.uniform(-5, 5, (7, 2))
    weights = rng.uniform(0.3, 4.0, 7)
    curve = geometry.BSplineCurve(3, geometry.open_uniform_knots(7, 3), points, weights)
    values = plots.basis_values(3, curve.knots, weights, 50)
    assert values.rational is not None
    np.testing.assert_allclose(values.rational.T @ points, curve.evaluate(values.t), rtol=0, atol=1e-12)


def test_greville_abscissae() -> None:
    knots = np.array([0, 0, 0, 0, 1, 3, 3, 3, 3], dtype=float)
    np.testing.assert_allclose(plots.greville_abscissae(knots, 3), [0, 1 / 3, 4 / 3, 7 / 3, 3], rtol=0, atol=1e-15)


def test_nice_ticks() -> None:
    np.testing.assert_allclose(plots.nice_ticks(0.0, 1.0, 6), [0, 0.2, 0.4, 0.6, 0.8, 1.0], atol=1e-15)
    np.testing.assert_allclose(plots.nice_ticks(-3.2, 7.9, 6), [-2, 0, 2, 4, 6], atol=1e-15)
    assert plots.nice_ticks(5.0, 5.0).tolist() == [5.0]


# -- SVG -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("weights", "kind", "families"),
    [
        (None, "auto", "N"),
        ([1, 1, 1, 1, 1, 1, 1], "auto", "N"),
        ([1, 2, 1, 0.5, 1, 3, 1], "auto", "NR"),
        ([1, 2, 1, 0.5, 1, 3, 1], "bspline", "N"),
        ([1, 2, 1, 0.5, 1, 3, 1], "rational", "R"),
        (None, "both", "NR"),
    ],
)
def test_basis_svg_has_one_path_per_function(weights: list[float] | None, kind: plots.BasisKind,
                                              families: str) -> None:
    knots = geometry.open_uniform_knots(7, 3)
    root = parse_svg(plots.basis_plot(3, knots, weights, width=500, height=420, kind=kind).to_svg())
    drawn = paths(root, "basis")
    assert len(drawn) == 7 * len(families)
    for family in families:
        indices = sorted(int(e.get("data-index")) for e in drawn if e.get("data-family") == family)
        assert indices == list(range(7))


@pytest.mark.parametrize(("width", "height"), [(320, 200), (640, 320), (1000, 700), (97, 61)])
def test_sizes_are_respected(width: int, height: int) -> None:
    curve = geometry.BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], [[0, 0], [1, 2], [3, 2], [4, 0]])
    for scene in (plots.curve_plot(curve, width=width, height=height),
                  plots.basis_plot(2, curve.knots, width=width, height=height)):
        root = parse_svg(scene.to_svg())
        assert root.get("width") == str(width) and root.get("height") == str(height)
        assert root.get("viewBox") == f"0 0 {width} {height}"
        for element in root.iter(f"{SVG}path"):
            xy = path_points(element.get("d"))
            assert xy[:, 0].min() >= -1e-9 and xy[:, 0].max() <= width + 1e-9
            assert xy[:, 1].min() >= -1e-9 and xy[:, 1].max() <= height + 1e-9


def scene_paths(scene: plots.Scene, css_class: str) -> list[plots.Path]:
    return [item for item in scene.items if isinstance(item, plots.Path) and item.css_class == css_class]


def scene_markers(scene: plots.Scene, css_class: str) -> np.ndarray:
    (markers,) = [item for item in scene.items if isinstance(item, plots.Markers) and item.css_class == css_class]
    return markers.centers


def assert_svg_matches_scene(scene: plots.Scene) -> None:
    """The SVG's path vertices are the scene's, rounded to 2 decimals."""
    drawn = [item for item in scene.items if isinstance(item, plots.Path) and item.points.shape[0] >= 2]
    elements = list(parse_svg(scene.to_svg()).iter(f"{SVG}path"))
    assert len(elements) == len(drawn)
    for item, element in zip(drawn, elements):
        assert element.get("class") == item.css_class
        np.testing.assert_allclose(path_points(element.get("d")), item.points, rtol=0, atol=SVG_ROUNDING)


#: The frame maps data to pixels exactly up to double rounding of a few operations on numbers of ~1e3.
FRAME_ATOL = 1e-9


def test_basis_paths_are_the_sampled_values(rng: np.random.Generator) -> None:
    # Every basis path maps back, through one affine frame per panel, onto basis_values.
    knots = np.array([0, 0, 0, 0.2, 0.2, 0.5, 0.7, 1, 1, 1], dtype=float)
    weights = rng.uniform(0.5, 3.0, 7)
    samples = 101
    values = plots.basis_values(2, knots, weights, samples)
    scene = plots.basis_plot(2, knots, weights, samples=samples, kind="both", height=600)
    assert_svg_matches_scene(scene)
    assert values.rational is not None
    for family, table in (("N", values.basis), ("R", values.rational)):
        data, pixels = [], []
        for item in scene_paths(scene, "basis"):
            if dict(item.data)["family"] != family:
                continue
            i = int(dict(item.data)["index"])
            support = (values.t >= knots[i]) & (values.t <= knots[i + 3])
            assert item.points.shape[0] == np.count_nonzero(support)
            data.append(np.column_stack((values.t[support], table[i, support])))
            pixels.append(item.points)
        scale, _, residual = affine_fit(np.vstack(data), np.vstack(pixels))
        assert residual <= FRAME_ATOL
        assert scale[0] > 0 and scale[1] < 0  # t to the right, values up


@given(curves(max_degree=5, dims=(2, 3)))
def test_curve_svg_draws_the_curve_with_equal_scales(curve: geometry.BSplineCurve) -> None:
    samples = 64
    scene = plots.curve_plot(curve, samples=samples, width=600, height=450)
    assert_svg_matches_scene(scene)
    centres = scene_markers(scene, "control-point")
    scale, offset, residual = affine_fit(curve.control_points[:, :2], centres)
    assert residual <= FRAME_ATOL
    assert scale[0] > 0
    assert scale[0] == pytest.approx(-scale[1], rel=1e-9), "one scale on both axes, y up"
    # The curve's path, mapped back, is the kernel's evaluation at the sampled parameters.
    (curve_path,) = scene_paths(scene, "curve")
    t = plots.sample_parameters(curve.knots, curve.degree, samples)
    np.testing.assert_allclose(curve_path.points, curve.evaluate(t)[:, :2] * scale + offset, rtol=0, atol=FRAME_ATOL)
    (polygon,) = scene_paths(scene, "control-polygon")
    np.testing.assert_allclose(polygon.points, centres, rtol=0, atol=0)
    a, b = curve.domain
    knot_values = np.unique(curve.knots[(curve.knots >= a) & (curve.knots <= b)])
    np.testing.assert_allclose(scene_markers(scene, "knot"), curve.evaluate(knot_values)[:, :2] * scale + offset,
                               rtol=0, atol=FRAME_ATOL)
    # Everything drawn fits in the picture.
    for item in scene_paths(scene, "curve") + scene_paths(scene, "control-polygon"):
        assert item.points[:, 0].min() >= 0 and item.points[:, 0].max() <= 600
        assert item.points[:, 1].min() >= 0 and item.points[:, 1].max() <= 450


def test_curve_svg_other_axes_and_functions() -> None:
    curve3 = geometry.BSplineCurve(1, [0, 0, 1, 1], [[0, 5, 1], [2, 7, 4]])
    scene = plots.curve_plot(curve3, axes=(1, 2))
    scale, _, residual = affine_fit(curve3.control_points[:, 1:], scene_markers(scene, "control-point"))
    assert residual <= FRAME_ATOL and scale[0] == pytest.approx(-scale[1], rel=1e-9)
    # A function (dim 1) is drawn as (t, x(t)), its control values at the Greville abscissae.
    function = geometry.BSplineCurve(2, [0, 0, 0, 1, 2, 2, 2], [[0.0], [3.0], [-1.0], [2.0]])
    scene = plots.curve_plot(function, samples=30)
    assert_svg_matches_scene(scene)
    greville = np.column_stack((plots.greville_abscissae(function.knots, 2), function.control_points[:, 0]))
    scale, offset, residual = affine_fit(greville, scene_markers(scene, "control-point"))
    assert residual <= FRAME_ATOL
    (curve_path,) = scene_paths(scene, "curve")
    t = plots.sample_parameters(function.knots, 2, 30)
    expected = np.column_stack((t, function.evaluate(t)[:, 0])) * scale + offset
    np.testing.assert_allclose(curve_path.points, expected, rtol=0, atol=FRAME_ATOL)


def test_options_turn_elements_off() -> None:
    curve = geometry.BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0, 0], [1, 1], [2, 0]])
    root = parse_svg(plots.curve_plot(curve, control_polygon=False, control_points=False, knots=False).to_svg())
    assert not paths(root, "control-polygon")
    assert not [g for g in root.iter(f"{SVG}g") if g.get("class") in ("control-point", "knot")]
    assert len(paths(root, "curve")) == 1
    root = parse_svg(plots.basis_plot(2, curve.knots, labels=False).to_svg())
    assert not [t for t in root.iter(f"{SVG}text") if t.get("class") == "basis-label"]
    root = parse_svg(plots.basis_plot(2, curve.knots, labels=True).to_svg())
    labels = [t for t in root.iter(f"{SVG}text") if t.get("class") == "basis-label"]
    assert ["".join(t.itertext()) for t in labels] == ["N0,2", "N1,2", "N2,2"]


def test_style_is_applied() -> None:
    curve = geometry.BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0, 0], [1, 1], [2, 0]])
    style = plots.PlotStyle(curve_color="#00AA00", curve_width=5, background="none", palette=("#123456",))
    root = parse_svg(plots.curve_plot(curve, style=style).to_svg())
    (curve_path,) = paths(root, "curve")
    assert curve_path.get("stroke") == "#00aa00" and curve_path.get("stroke-width") == "5"
    assert not [r for r in root.iter(f"{SVG}rect") if r.get("class") == "background"]
    root = parse_svg(plots.basis_plot(2, curve.knots, style=style).to_svg())
    assert {e.get("stroke") for e in paths(root, "basis")} == {"#123456"}


def test_title_is_escaped() -> None:
    curve = geometry.BSplineCurve(1, [0, 0, 1, 1], [[0, 0], [1, 1]])
    title = '<script>alert("x")</script> & "quotes"\x07'
    text = plots.curve_plot(curve, title=title).to_svg()
    root = parse_svg(text)
    assert "<script>" not in text
    assert not list(root.iter(f"{SVG}script"))
    assert root.find(f"{SVG}title").text == '<script>alert("x")</script> & "quotes"'


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"width": 8}, "width"),
        ({"height": 5000}, "height"),
        ({"width": 100.5}, "width"),
        ({"samples": 1}, "samples"),
        ({"title": "x" * 201}, "title"),
        ({"axes": (0, 0)}, "axes"),
        ({"axes": (0, 2)}, "axes[1]"),
        ({"axes": "xy"}, "axes"),
    ],
)
def test_bad_curve_plot_options_name_the_field(options: dict[str, object], field: str) -> None:
    curve = geometry.BSplineCurve(1, [0, 0, 1, 1], [[0, 0], [1, 1]])
    with pytest.raises(plots.PlotError) as info:
        plots.curve_plot(curve, **options)  # type: ignore[arg-type]
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("style", "field"),
    [
        ({"curve_color": "red"}, "style.curve_color"),
        ({"background": "#12345"}, "style.background"),
        ({"point_color": '#fff" onload="x'}, "style.point_color"),
        ({"curve_width": -1}, "style.curve_width"),
        ({"font_size": float("nan")}, "style.font_size"),
        ({"palette": ()}, "style.palette"),
        ({"palette": ("#000", "none")}, "style.palette[1]"),
        ({"knot_radius": True}, "style.knot_radius"),
    ],
)
def test_bad_styles_name_the_field(style: dict[str, object], field: str) -> None:
    with pytest.raises(plots.PlotError) as info:
        plots.PlotStyle(**style)  # type: ignore[arg-type]
    assert info.value.field == field


@pytest.mark.parametrize(
    ("degree", "knots", "weights", "field", "error"),
    [
        (2, [0, 0, 0, 1, 0.5, 1, 1], None, "knots[4]", geometry.KnotVectorError),
        (2, [0, 0, 0, 1, 1], None, "knots", plots.PlotError),
        (0, [0, 1], None, "degree", geometry.DegreeError),
        (2, [0, 0, 0, 1, 1, 1], [1, -1, 1], "weights[1]", geometry.WeightsError),
        (2, [0, 0, 0, 1, 1, 1], [1, 1], "weights", geometry.WeightsError),
    ],
)
def test_bad_basis_input_names_the_field(degree: int, knots: list[float], weights: list[float] | None, field: str,
                                         error: type[Exception]) -> None:
    with pytest.raises(error) as info:
        plots.basis_plot(degree, knots, weights)
    assert info.value.field == field


def test_limits_on_basis_size() -> None:
    knots = geometry.open_uniform_knots(plots.MAX_FUNCTIONS + 1, 1)
    with pytest.raises(plots.PlotError) as info:
        plots.basis_values(1, knots, None, 10)
    assert info.value.field == "knots"
    knots = geometry.open_uniform_knots(1000, 1)
    with pytest.raises(plots.PlotError) as info:
        plots.basis_values(1, knots, None, plots.MAX_SAMPLES)
    assert info.value.field == "samples"


# -- PNG -----------------------------------------------------------------------
def test_png_decodes_at_the_asked_size() -> None:
    curve = geometry.BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0, 0], [1, 2], [2, 0]])
    for width, height in ((200, 150), (640, 480), (33, 77)):
        image = Image.open(io.BytesIO(plots.curve_plot(curve, width=width, height=height).to_png()))
        image.load()
        assert image.format == "PNG" and image.size == (width, height) and image.mode == "RGB"
        image = Image.open(io.BytesIO(plots.basis_plot(2, curve.knots, width=width, height=height).to_png()))
        assert image.size == (width, height)


def test_png_draws_what_the_svg_says() -> None:
    # The control points' markers in the SVG are disks of the point color at the same pixels of the PNG.
    curve = geometry.BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0, 0], [1, 2], [2, 0]])
    style = plots.PlotStyle(point_color="#ff0000", point_radius=6, background="#ffffff")
    scene = plots.curve_plot(curve, width=300, height=240, style=style)
    image = np.asarray(Image.open(io.BytesIO(scene.to_png())).convert("RGB")).astype(int)
    centres = circles(parse_svg(scene.to_svg()), "control-point")
    for x, y in centres:
        assert np.abs(image[int(round(y)), int(round(x))] - [255, 0, 0]).max() <= 12
    # and the corners are background
    assert image[0, 0].tolist() == [255, 255, 255]
    # The curve's vertices lie on pixels of the curve color (a 3 px line; knot and point markers cover a few).
    curve_style = plots.PlotStyle(curve_width=3)
    scene = plots.curve_plot(curve, width=300, height=240, style=curve_style, knots=False, control_points=False,
                             control_polygon=False)
    image = np.asarray(Image.open(io.BytesIO(scene.to_png())).convert("RGB")).astype(int)
    (curve_path,) = paths(parse_svg(scene.to_svg()), "curve")
    xy = np.rint(path_points(curve_path.get("d"))).astype(int)
    colors = image[xy[:, 1], xy[:, 0]]
    close = np.abs(colors - [0x1F, 0x5F, 0xBF]).max(axis=1) <= 60
    assert close.mean() >= 0.95


def test_transparent_png() -> None:
    curve = geometry.BSplineCurve(1, [0, 0, 1, 1], [[0, 0], [1, 1]])
    image = Image.open(io.BytesIO(plots.curve_plot(curve, style=plots.PlotStyle(background="none")).to_png()))
    assert image.mode == "RGBA"
    assert image.getpixel((0, 0))[3] == 0
    alpha = np.asarray(image)[..., 3]
    assert np.count_nonzero(alpha) > 100


# The kernel accepts control points whose homogeneous form (w * P) overflows; the plot then refuses them.
@pytest.mark.filterwarnings("ignore:overflow encountered in multiply:RuntimeWarning")
@given(
    st.lists(st.floats(-1e308, 1e308, allow_nan=False), min_size=6, max_size=6),
    st.lists(st.floats(1e-300, 1e300), min_size=3, max_size=3),
    st.floats(1e-300, 1e308),
)
def test_extreme_values_plot_or_say_why(coordinates: list[float], weights: list[float], end: float) -> None:
    # Finite but extreme input never crashes: a picture of finite numbers, or a PlotError naming the field.
    try:
        curve = geometry.BSplineCurve(2, [0, 0, 0, end, end, end], np.reshape(coordinates, (3, 2)), weights)
    except geometry.GeometryError:
        return
    for make in (lambda: plots.curve_plot(curve, samples=20), lambda: plots.basis_plot(2, curve.knots, weights)):
        try:
            scene = make()
        except plots.PlotError as exc:
            assert exc.field in ("curve.control_points", "knots", "weights")
            continue
        root = parse_svg(scene.to_svg())
        for element in root.iter(f"{SVG}path"):
            assert np.isfinite(path_points(element.get("d"))).all()
        assert Image.open(io.BytesIO(scene.to_png())).size == (scene.width, scene.height)
