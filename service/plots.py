"""Pictures of curves and of their basis functions, as SVG or PNG.

For notebooks, documentation and the playground: a curve with its control
polygon, and the B-spline basis functions ``N_{i,p}(t)`` of its knot vector,
with the rational ``R_{i,p}(t) = w_i N_{i,p}(t) / sum_j w_j N_{j,p}(t)``
(The NURBS Book eq. 4.2) when the weights differ, drawn like the book's
figures 2.1-2.6 and 4.2.

Every number comes from the kernel (:func:`geometry.design_matrix`,
:meth:`geometry.BSplineCurve.evaluate`); this module only lays out and draws.
One layout, a :class:`Scene` of paths, markers and labels in pixel
coordinates, feeds two back-ends: SVG text built with ElementTree (so every
attribute and label is escaped) and PNG rasterized by Pillow.
"""

from __future__ import annotations

import io
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image, ImageDraw, ImageFont

from geometry import BSplineCurve, design_matrix
from geometry.curve import check_weights
from geometry.knots import check_degree, check_knots, distinct_knots

FloatArray = NDArray[np.float64]

#: Smallest and largest width or height of a picture, in pixels.
MIN_SIZE = 16
MAX_SIZE = 4096
#: Samples of the parameter per picture (knots are added to them).
MIN_SAMPLES = 2
MAX_SAMPLES = 20_000
#: Largest number of drawn basis functions (and of control points of a plotted curve).
MAX_FUNCTIONS = 1_000
#: Largest ``samples * functions`` of a basis computation: bounds memory (8 bytes each) and output size.
MAX_BASIS_VALUES = 500_000
#: A PNG is drawn this many times larger and downscaled (anti-aliasing), while the large image stays
#: under ``PNG_SUPERSAMPLE_PIXELS`` pixels.
PNG_SUPERSAMPLE = 3
PNG_SUPERSAMPLE_PIXELS = 24_000_000
#: Basis functions are labelled ``N_{i,p}`` when there are at most this many.
MAX_LABELS = 40

SVG_NS = "http://www.w3.org/2000/svg"
_COLOR = re.compile(r"#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6})")

#: Ten distinguishable colors (the "tab10" palette) for basis functions.
DEFAULT_PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)

BasisKind = Literal["auto", "bspline", "rational", "both"]


class PlotError(ValueError):
    """A plot option is wrong; ``field`` names it as the request does (``"style.curve_color"``)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


# -- options -----------------------------------------------------------------
def _check_color(value: object, where: str, allow_none: bool = True) -> str:
    if isinstance(value, str) and (_COLOR.fullmatch(value) or (allow_none and value == "none")):
        return value.lower()
    also = " or 'none'" if allow_none else ""
    raise PlotError(f"{where} must be a color '#rgb' or '#rrggbb'{also}, got {value!r}", where)


def _check_number(value: object, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PlotError(f"{where} must be a number, got {value!r}", where)
    number = float(value)
    if not (math.isfinite(number) and low <= number <= high):
        raise PlotError(f"{where} must be between {low:g} and {high:g}, got {value!r}", where)
    return number


def _check_int(value: object, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise PlotError(f"{where} must be an integer, got {value!r}", where)
    if not low <= int(value) <= high:
        raise PlotError(f"{where} must be between {low} and {high}, got {value}", where)
    return int(value)


@dataclass(frozen=True)
class PlotStyle:
    """Colors (``"#rrggbb"``, ``"#rgb"`` or ``"none"``) and sizes (pixels) of a picture.

    ``palette`` colors the basis functions in turn.
    """

    background: str = "#ffffff"
    curve_color: str = "#1f5fbf"
    curve_width: float = 2.0
    polygon_color: str = "#8a8a8a"
    polygon_width: float = 1.0
    point_color: str = "#d0342c"
    point_radius: float = 3.5
    knot_color: str = "#202020"
    knot_radius: float = 2.5
    basis_width: float = 1.6
    axis_color: str = "#404040"
    grid_color: str = "#e6e6e6"
    text_color: str = "#202020"
    font_size: float = 12.0
    palette: tuple[str, ...] = DEFAULT_PALETTE

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            where = f"style.{item.name}"
            if item.name == "palette":
                if isinstance(value, str) or not isinstance(value, Sequence) or not 1 <= len(value) <= 64:
                    raise PlotError(f"{where} must be a list of 1 to 64 colors", where)
                colors = tuple(_check_color(c, f"{where}[{i}]", False) for i, c in enumerate(value))
                object.__setattr__(self, "palette", colors)
            elif item.name == "font_size":
                object.__setattr__(self, item.name, _check_number(value, where, 4.0, 96.0))
            elif item.name.endswith(("_width", "_radius")):
                object.__setattr__(self, item.name, _check_number(value, where, 0.0, 64.0))
            else:
                object.__setattr__(self, item.name, _check_color(value, where))


def _check_picture(width: object, height: object, samples: object) -> tuple[int, int, int]:
    return (
        _check_int(width, "width", MIN_SIZE, MAX_SIZE),
        _check_int(height, "height", MIN_SIZE, MAX_SIZE),
        _check_int(samples, "samples", MIN_SAMPLES, MAX_SAMPLES),
    )


def _check_title(title: object) -> str | None:
    if title is None:
        return None
    if not isinstance(title, str) or len(title) > 200:
        raise PlotError("title must be a string of at most 200 characters", "title")
    # Control characters are not allowed in XML 1.0.
    return "".join(ch for ch in title if ch >= " " or ch == "\t") or None


# -- the scene ---------------------------------------------------------------
@dataclass(frozen=True)
class Path:
    """An open polyline through ``points`` (k, 2) pixels."""

    points: FloatArray
    color: str
    width: float
    css_class: str
    data: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class Markers:
    """Filled circles of ``radius`` pixels at ``centers`` (k, 2)."""

    centers: FloatArray
    radius: float
    color: str
    css_class: str


@dataclass(frozen=True)
class Label:
    """Text at ``(x, y)`` (the baseline), anchored at its start, middle or end, with an optional subscript."""

    x: float
    y: float
    text: str
    size: float
    color: str
    anchor: Literal["start", "middle", "end"] = "middle"
    subscript: str = ""
    css_class: str = "label"


Item = Path | Markers | Label


@dataclass(frozen=True)
class Scene:
    """What a picture shows, in pixels with y downwards; render with :meth:`to_svg` or :meth:`to_png`."""

    width: int
    height: int
    background: str
    title: str | None
    items: tuple[Item, ...]

    def to_svg(self) -> str:
        """The picture as a standalone SVG 1.1 document."""
        return render_svg(self)

    def to_png(self) -> bytes:
        """The picture as PNG bytes of ``width x height`` pixels (RGBA when the background is ``"none"``)."""
        return render_png(self)


def _format_points(points: FloatArray) -> str:
    pairs = np.char.add(np.char.add(np.char.mod("%.2f", points[:, 0]), ","), np.char.mod("%.2f", points[:, 1]))
    return "M" + " L".join(pairs.tolist())


def render_svg(scene: Scene) -> str:
    """SVG text of ``scene``; shapes carry ``class`` (and ``data-*``) attributes for styling and tests."""
    root = ET.Element(
        "svg",
        {
            "xmlns": SVG_NS,
            "version": "1.1",
            "width": str(scene.width),
            "height": str(scene.height),
            "viewBox": f"0 0 {scene.width} {scene.height}",
            "font-family": "DejaVu Sans, Helvetica, Arial, sans-serif",
        },
    )
    if scene.title:
        ET.SubElement(root, "title").text = scene.title
    if scene.background != "none":
        ET.SubElement(
            root, "rect", {"class": "background", "x": "0", "y": "0", "width": "100%", "height": "100%",
                           "fill": scene.background},
        )
    for item in scene.items:
        if isinstance(item, Path):
            if item.points.shape[0] < 2 or item.color == "none" or item.width <= 0:
                continue
            attributes = {
                "class": item.css_class,
                "d": _format_points(item.points),
                "fill": "none",
                "stroke": item.color,
                "stroke-width": f"{item.width:g}",
                "stroke-linejoin": "round",
                "stroke-linecap": "round",
            }
            attributes.update({f"data-{k}": v for k, v in item.data})
            ET.SubElement(root, "path", attributes)
        elif isinstance(item, Markers):
            if item.color == "none" or item.radius <= 0:
                continue
            group = ET.SubElement(root, "g", {"class": item.css_class, "fill": item.color})
            for x, y in item.centers:
                ET.SubElement(group, "circle", {"cx": f"{x:.2f}", "cy": f"{y:.2f}", "r": f"{item.radius:g}"})
        else:
            text = ET.SubElement(
                root,
                "text",
                {
                    "class": item.css_class,
                    "x": f"{item.x:.2f}",
                    "y": f"{item.y:.2f}",
                    "font-size": f"{item.size:g}",
                    "fill": item.color,
                    "text-anchor": item.anchor,
                },
            )
            text.text = item.text
            if item.subscript:
                shift = {"dy": f"{0.3 * item.size:.2f}", "font-size": f"{0.72 * item.size:g}"}
                sub = ET.SubElement(text, "tspan", shift)
                sub.text = item.subscript
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode")


def _rgba(color: str) -> tuple[int, int, int, int]:
    if color == "none":
        return (0, 0, 0, 0)
    digits = color[1:]
    if len(digits) == 3:
        digits = "".join(ch * 2 for ch in digits)
    return (int(digits[0:2], 16), int(digits[2:4], 16), int(digits[4:6], 16), 255)


def _font(size: float) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=max(1.0, size))


def render_png(scene: Scene) -> bytes:
    """PNG of ``scene``, drawn ``PNG_SUPERSAMPLE`` times larger and downscaled with a Lanczos filter."""
    scale = PNG_SUPERSAMPLE
    while scale > 1 and scene.width * scene.height * scale * scale > PNG_SUPERSAMPLE_PIXELS:
        scale -= 1
    mode = "RGBA" if scene.background == "none" else "RGB"
    big = Image.new("RGBA", (scene.width * scale, scene.height * scale), _rgba(scene.background))
    draw = ImageDraw.Draw(big)
    for item in scene.items:
        if isinstance(item, Path):
            if item.points.shape[0] < 2 or item.color == "none" or item.width <= 0:
                continue
            xy = [(float(x), float(y)) for x, y in item.points * scale]
            draw.line(xy, fill=_rgba(item.color), width=max(1, round(item.width * scale)), joint="curve")
        elif isinstance(item, Markers):
            if item.color == "none" or item.radius <= 0:
                continue
            r = item.radius * scale
            for x, y in item.centers * scale:
                draw.ellipse((x - r, y - r, x + r, y + r), fill=_rgba(item.color))
        else:
            font = _font(item.size * scale)
            sub_font = _font(0.72 * item.size * scale)
            main_width = draw.textlength(item.text, font=font)
            sub_width = draw.textlength(item.subscript, font=sub_font) if item.subscript else 0.0
            total = main_width + sub_width
            x = item.x * scale - {"start": 0.0, "middle": total / 2, "end": total}[item.anchor]
            y = item.y * scale
            draw.text((x, y), item.text, fill=_rgba(item.color), font=font, anchor="ls")
            if item.subscript:
                draw.text((x + main_width, y + 0.3 * item.size * scale), item.subscript, fill=_rgba(item.color),
                          font=sub_font, anchor="ls")
    image = big.resize((scene.width, scene.height), Image.Resampling.LANCZOS) if scale > 1 else big
    buffer = io.BytesIO()
    image.convert(mode).save(buffer, format="PNG", optimize=False)
    return buffer.getvalue()


def _drawable(items: Sequence[Item], field: str, what: str) -> tuple[Item, ...]:
    """The items, after checking every coordinate is finite (extreme magnitudes overflow the pixel mapping)."""
    for item in items:
        if isinstance(item, Path):
            ok = bool(np.isfinite(item.points).all())
        elif isinstance(item, Markers):
            ok = bool(np.isfinite(item.centers).all())
        else:
            ok = math.isfinite(item.x) and math.isfinite(item.y)
        if not ok:
            raise PlotError(f"{field}: the {what} cannot be drawn, its coordinates are too large or too close "
                            "together for a picture", field)
    return tuple(items)


# -- axes --------------------------------------------------------------------
def nice_ticks(low: float, high: float, count: int = 6) -> FloatArray:
    """About ``count`` round tick values inside ``[low, high]``: multiples of 1, 2 or 5 times a power of ten.

    The step is the round value nearest (in ratio) to ``(high - low) / (count - 1)``.
    """
    span = high - low
    if not (math.isfinite(span) and span > 0):
        return np.array([low])
    raw = span / max(count - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = min((m * power for m in (1.0, 2.0, 5.0, 10.0)), key=lambda s: abs(math.log(s / raw)))
    if not (math.isfinite(low / step) and math.isfinite(high / step)) or (high - low) / step > 10 * count:
        return np.array([low, high])  # steps below double resolution (denormal spans)
    first = math.ceil(low / step - 1e-9)
    last = math.floor(high / step + 1e-9)
    ticks: FloatArray = np.arange(first, last + 1, dtype=np.float64) * step
    ticks[np.abs(ticks) < 1e-12 * step] = 0.0
    return ticks


def _tick_text(value: float) -> str:
    return f"{value:.6g}"


@dataclass(frozen=True)
class _Frame:
    """Maps data ``(x, y)`` into the pixel box ``left..right``, ``top..bottom`` (y up in data)."""

    left: float
    right: float
    top: float
    bottom: float
    x0: float
    x1: float
    y0: float
    y1: float

    def __call__(self, xy: FloatArray) -> FloatArray:
        out = np.empty_like(xy, dtype=np.float64)
        # Extreme data overflow here; the scene is checked for finite coordinates afterwards (_drawable).
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            out[:, 0] = self.left + (xy[:, 0] - self.x0) * (self.right - self.left) / (self.x1 - self.x0)
            out[:, 1] = self.bottom - (xy[:, 1] - self.y0) * (self.bottom - self.top) / (self.y1 - self.y0)
        return out


def _axes_items(frame: _Frame, xticks: FloatArray, yticks: FloatArray, style: PlotStyle,
                xlabels: Sequence[str] | None = None) -> list[Item]:
    items: list[Item] = []
    size = style.font_size
    for x in xticks:
        px = frame(np.array([[x, frame.y0]]))[0, 0]
        items.append(Path(np.array([[px, frame.top], [px, frame.bottom]]), style.grid_color, 1.0, "grid"))
    for y in yticks:
        py = frame(np.array([[frame.x0, y]]))[0, 1]
        items.append(Path(np.array([[frame.left, py], [frame.right, py]]), style.grid_color, 1.0, "grid"))
    box = np.array([[frame.left, frame.top], [frame.left, frame.bottom], [frame.right, frame.bottom]])
    items.append(Path(box, style.axis_color, 1.0, "axis"))
    labels = [_tick_text(x) for x in xticks] if xlabels is None else list(xlabels)
    last_end = -math.inf
    for x, text in zip(xticks, labels):
        px = frame(np.array([[x, frame.y0]]))[0, 0]
        half = 0.3 * size * len(text)
        if px - half < last_end + 0.5 * size:
            continue  # would overlap the previous label
        items.append(Path(np.array([[px, frame.bottom], [px, frame.bottom + 4]]), style.axis_color, 1.0, "tick"))
        items.append(Label(px, frame.bottom + 6 + size, text, size, style.text_color, "middle", "", "tick-label"))
        last_end = px + half
    for y in yticks:
        py = frame(np.array([[frame.x0, y]]))[0, 1]
        items.append(Path(np.array([[frame.left - 4, py], [frame.left, py]]), style.axis_color, 1.0, "tick"))
        items.append(Label(frame.left - 6, py + 0.35 * size, _tick_text(y), size, style.text_color, "end", "",
                           "tick-label"))
    return items


def _margins(style: PlotStyle, width: int, height: int, title: str | None) -> tuple[float, float, float, float]:
    size = style.font_size
    left = min(4.5 * size + 8, 0.3 * width)
    bottom = min(2.0 * size + 12, 0.3 * height)
    top = min((2.2 * size if title else 0.0) + 12, 0.3 * height)
    right = min(16.0, 0.1 * width)
    return left, width - right, top, height - bottom


def _title_items(title: str | None, width: int, style: PlotStyle) -> list[Item]:
    if not title:
        return []
    return [Label(width / 2, 1.4 * style.font_size + 4, title, 1.2 * style.font_size, style.text_color, "middle",
                  "", "title")]


# -- sampling ----------------------------------------------------------------
def sample_parameters(knots: FloatArray, degree: int, samples: int) -> FloatArray:
    """``samples`` equally spaced parameters over the domain, with the distinct knots inside it added.

    Returns
    -------
    (k,) float64, strictly increasing, ``samples <= k <= samples + len(knots)``
    """
    n = knots.size - degree - 2
    start, end = float(knots[degree]), float(knots[n + 1])
    uniform = np.linspace(start, end, samples)
    inside = knots[(knots > start) & (knots < end)]
    return np.unique(np.concatenate((uniform, inside)))


# -- basis functions ---------------------------------------------------------
@dataclass(frozen=True)
class BasisValues:
    """Basis functions sampled over the domain.

    Attributes
    ----------
    degree : int
    knots : (n + degree + 2,) float64
    domain : (float, float)
    t : (k,) float64
        Parameters (equally spaced, plus the knots inside the domain).
    basis : (n + 1, k) float64
        ``basis[i, j] = N_{i,degree}(t[j])`` (The NURBS Book A2.2).
    rational : (n + 1, k) float64 or None
        ``R_{i,degree}(t[j])`` (eq. 4.2) when the weights differ, else None.
    weights : (n + 1,) float64 or None
    """

    degree: int
    knots: FloatArray
    domain: tuple[float, float]
    t: FloatArray
    basis: FloatArray
    rational: FloatArray | None
    weights: FloatArray | None = field(default=None)


def weights_differ(weights: FloatArray | None) -> bool:
    """True when ``R_{i,p} != N_{i,p}``: there are weights and not all of them are equal."""
    return weights is not None and bool(np.any(weights != weights[0]))


def check_basis_input(degree: object, knots: ArrayLike, weights: ArrayLike | None) -> tuple[int, FloatArray,
                                                                                                FloatArray | None]:
    """Validate a degree, a full knot vector and optional weights (one per basis function)."""
    p = check_degree(degree)
    try:
        count = int(np.size(np.asarray(knots, dtype=np.float64))) - p - 1
    except (TypeError, ValueError):
        raise PlotError("knots must be a list of numbers", "knots") from None
    if count < p + 1:
        raise PlotError(
            f"knots: a degree {p} basis needs at least 2 * (degree + 1) = {2 * p + 2} knots, got {count + p + 1}",
            "knots",
        )
    if count > MAX_FUNCTIONS:
        raise PlotError(f"knots: {count} basis functions exceed the limit of {MAX_FUNCTIONS}", "knots")
    knot_vector = check_knots(knots, p, count)
    return p, np.array(knot_vector), check_weights(weights, count)


def basis_values(degree: object, knots: ArrayLike, weights: ArrayLike | None = None,
                 samples: int = 256) -> BasisValues:
    """Sample every basis function ``N_{i,p}`` (and ``R_{i,p}`` when the weights differ) over the domain.

    Parameters
    ----------
    degree : int
    knots : (n + degree + 2,) float
        Full knot vector with repeats.
    weights : (n + 1,) float, optional
    samples : int
        Equally spaced parameters; the distinct knots inside the domain are added.
    """
    p, knot_vector, w = check_basis_input(degree, knots, weights)
    samples = _check_int(samples, "samples", MIN_SAMPLES, MAX_SAMPLES)
    n_functions = knot_vector.size - p - 1
    if (samples + knot_vector.size) * n_functions > MAX_BASIS_VALUES:
        raise PlotError(
            f"samples: {samples} samples of {n_functions} basis functions exceed the limit of "
            f"{MAX_BASIS_VALUES} values",
            "samples",
        )
    t = sample_parameters(knot_vector, p, samples)
    matrix = design_matrix(knot_vector, p, t)
    basis = matrix.toarray().T
    rational = None
    if w is not None and weights_differ(w):
        # Scaling the weights leaves R unchanged and keeps the sums finite.
        weighted = basis * (w / w.max())[:, None]
        with np.errstate(invalid="ignore", divide="ignore", under="ignore"):
            rational = weighted / weighted.sum(axis=0, keepdims=True)
        if not np.isfinite(rational).all():
            raise PlotError("weights: their ratio is too large for the rational basis to be computed", "weights")
    if not np.isfinite(t).all():
        raise PlotError("knots: the domain is too large to sample", "knots")
    n = knot_vector.size - p - 2
    for array in (knot_vector, t, basis, rational, w):
        if array is not None:
            array.setflags(write=False)
    return BasisValues(p, knot_vector, (float(knot_vector[p]), float(knot_vector[n + 1])), t, basis, rational, w)


def basis_plot(
    degree: object,
    knots: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    width: int = 640,
    height: int = 320,
    samples: int = 512,
    kind: BasisKind = "auto",
    labels: bool = True,
    title: str | None = None,
    style: PlotStyle | None = None,
) -> Scene:
    """The basis functions of a knot vector, one panel per family.

    ``kind``: ``"bspline"`` draws ``N_{i,p}``; ``"rational"`` draws
    ``R_{i,p}``; ``"both"`` draws both panels, one above the other;
    ``"auto"`` draws ``N_{i,p}`` and adds the ``R_{i,p}`` panel when the
    weights differ. Each function is drawn over its support
    ``[u_i, u_{i+p+1}]`` (it is zero elsewhere), as an SVG ``path`` of class
    ``"basis"`` with ``data-family`` (``N`` or ``R``) and ``data-index``.
    """
    style = PlotStyle() if style is None else style
    width, height, samples = _check_picture(width, height, samples)
    title = _check_title(title)
    if kind not in ("auto", "bspline", "rational", "both"):
        raise PlotError(f"kind must be one of auto, bspline, rational, both; got {kind!r}", "kind")
    values = basis_values(degree, knots, weights, samples)
    families: list[tuple[str, FloatArray]] = []
    if kind in ("auto", "bspline", "both"):
        families.append(("N", values.basis))
    if kind in ("rational", "both") or (kind == "auto" and values.rational is not None):
        if values.rational is not None:
            families.append(("R", values.rational))
        else:
            families.append(("R", values.basis))  # equal or no weights: R_{i,p} = N_{i,p}
    left, right, top, bottom = _margins(style, width, height, title)
    gap = 2.5 * style.font_size + 10
    panel = (bottom - top - gap * (len(families) - 1)) / len(families)
    if panel < 8:
        raise PlotError(f"height: {height} pixels is too small for {len(families)} panels", "height")
    distinct, multiplicities = distinct_knots(values.knots)
    a, b = values.domain
    shown = (distinct >= a) & (distinct <= b)
    xticks = distinct[shown]
    xlabels = [_tick_text(v) + (f"({m})" if m > 1 else "") for v, m in zip(xticks, multiplicities[shown])]
    p = values.degree
    # Room above 1 for the labels of functions that reach 1.
    headroom = min(0.5, 1.6 * style.font_size / panel) if labels else 0.05
    items: list[Item] = _title_items(title, width, style)
    n_functions = values.basis.shape[0]
    for k, (family, table) in enumerate(families):
        panel_top = top + k * (panel + gap)
        frame = _Frame(left, right, panel_top, panel_top + panel, a, b, 0.0, 1.0 + headroom)
        items.extend(_axes_items(frame, xticks, np.array([0.0, 0.5, 1.0]), style, xlabels))
        for i in range(n_functions):
            support = (values.t >= values.knots[i]) & (values.t <= values.knots[i + p + 1])
            xy = np.column_stack((values.t[support], table[i, support]))
            color = style.palette[i % len(style.palette)]
            items.append(Path(frame(xy), color, style.basis_width, "basis",
                              (("family", family), ("index", str(i)))))
            if labels and n_functions <= MAX_LABELS and xy.shape[0]:
                peak = int(np.argmax(xy[:, 1]))
                x, y = (float(v) for v in frame(xy[peak:peak + 1])[0])
                # A peak at an end of the domain gets its label inside the panel, clear of the axis.
                anchor: Literal["start", "middle", "end"] = "middle"
                if x - left < 2 * style.font_size:
                    anchor, x = "start", x + 4
                elif right - x < 2 * style.font_size:
                    anchor, x = "end", x - 4
                items.append(Label(x, y - 4, family, style.font_size, color, anchor, f"{i},{p}", "basis-label"))
    return Scene(width, height, style.background, title, _drawable(items, "knots", "basis"))


# -- curves ------------------------------------------------------------------
def _check_axes(axes: object, dim: int) -> tuple[int, int]:
    if isinstance(axes, str) or not isinstance(axes, Sequence) or len(axes) != 2:
        raise PlotError(f"axes must be two coordinate indices, got {axes!r}", "axes")
    if dim == 1:
        return 0, 0  # a function is drawn as (t, x(t)); axes do not apply
    checked = tuple(_check_int(v, f"axes[{i}]", 0, max(dim - 1, 0)) for i, v in enumerate(axes))
    if checked[0] == checked[1]:
        raise PlotError(f"axes must be two different coordinates, got {list(checked)}", "axes")
    return checked[0], checked[1]


def _fit_equal_aspect(points: FloatArray, left: float, right: float, top: float, bottom: float) -> _Frame:
    """A frame showing ``points`` (k, 2) with one scale on both axes, centred, 4 % padding."""
    low = points.min(axis=0)
    high = points.max(axis=0)
    extent = high - low
    size = float(extent.max())
    if size <= 0:
        size = max(1.0, float(np.abs(low).max()))
    extent = np.maximum(extent, 1e-9 * size) * 1.08
    scale = min((right - left) / extent[0], (bottom - top) / extent[1])
    centre = (low + high) / 2
    half_x = (right - left) / scale / 2
    half_y = (bottom - top) / scale / 2
    return _Frame(left, right, top, bottom, centre[0] - half_x, centre[0] + half_x, centre[1] - half_y,
                  centre[1] + half_y)


def _fit_box(points: FloatArray, left: float, right: float, top: float, bottom: float) -> _Frame:
    """A frame showing ``points`` (k, 2) with independent axis scales, 4 % padding."""
    low = points.min(axis=0)
    high = points.max(axis=0)
    extent = high - low
    pad = np.where(extent > 0, 0.04 * extent, np.maximum(np.abs(low), 1.0) * 0.5)
    return _Frame(left, right, top, bottom, low[0] - pad[0], high[0] + pad[0], low[1] - pad[1], high[1] + pad[1])


def greville_abscissae(knots: FloatArray, degree: int) -> FloatArray:
    """``t*_i = (u_{i+1} + ... + u_{i+p}) / p``: where control value ``i`` of a function is plotted.

    Returns
    -------
    (n + 1,) float64
    """
    sums = np.concatenate(([0.0], np.cumsum(knots)))
    n_control = knots.size - degree - 1
    i = np.arange(n_control)
    return (sums[i + degree + 1] - sums[i + 1]) / degree


def curve_plot(
    curve: BSplineCurve,
    *,
    width: int = 640,
    height: int = 480,
    samples: int = 512,
    axes: Sequence[int] = (0, 1),
    control_polygon: bool = True,
    control_points: bool = True,
    knots: bool = True,
    title: str | None = None,
    style: PlotStyle | None = None,
) -> Scene:
    """A curve with its control polygon, control points and the points at its knots.

    A curve of dimension 2 or more is drawn in the plane of coordinates
    ``axes`` with one scale on both axes; a curve of dimension 1 (a function)
    is drawn as ``(t, C(t))`` with its control values at the Greville
    abscissae. Shapes have the classes ``curve``, ``control-polygon``,
    ``control-point`` and ``knot``.
    """
    style = PlotStyle() if style is None else style
    width, height, samples = _check_picture(width, height, samples)
    title = _check_title(title)
    if curve.n_control > MAX_FUNCTIONS:
        raise PlotError(f"curve: {curve.n_control} control points exceed the plot limit of {MAX_FUNCTIONS}",
                        "curve.control_points")
    ax, ay = _check_axes(axes, curve.dim)
    t = sample_parameters(curve.knots, curve.degree, samples)
    values = curve.evaluate(t)
    a, b = curve.domain
    knot_values = np.unique(curve.knots[(curve.knots >= a) & (curve.knots <= b)])
    at_knots = curve.evaluate(knot_values)
    left, right, top, bottom = _margins(style, width, height, title)
    if curve.dim == 1:
        drawn = np.column_stack((t, values[:, 0]))
        polygon = np.column_stack((greville_abscissae(curve.knots, curve.degree), curve.control_points[:, 0]))
        knot_points = np.column_stack((knot_values, at_knots[:, 0]))
        frame = _fit_box(np.vstack((drawn, polygon)), left, right, top, bottom)
    else:
        drawn = values[:, [ax, ay]]
        polygon = curve.control_points[:, [ax, ay]]
        knot_points = at_knots[:, [ax, ay]]
        frame = _fit_equal_aspect(np.vstack((drawn, polygon)), left, right, top, bottom)
    items: list[Item] = _title_items(title, width, style)
    items.extend(_axes_items(frame, nice_ticks(frame.x0, frame.x1), nice_ticks(frame.y0, frame.y1), style))
    if control_polygon:
        items.append(Path(frame(polygon), style.polygon_color, style.polygon_width, "control-polygon"))
    items.append(Path(frame(drawn), style.curve_color, style.curve_width, "curve"))
    if knots:
        items.append(Markers(frame(knot_points), style.knot_radius, style.knot_color, "knot"))
    if control_points:
        items.append(Markers(frame(polygon), style.point_radius, style.point_color, "control-point"))
    return Scene(width, height, style.background, title, _drawable(items, "curve.control_points", "curve"))
