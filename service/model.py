"""The service's model: a CAD document (a tree of nodes over parts), what a request, a job or a file holds.

A :class:`Model` IS the document, an immutable value validated once:

- :class:`Part` holds geometry, stored once however often it is placed
  (instancing), of exactly one kind: kernel ``faces`` / ``curves`` (untrimmed
  NURBS patches and wire curves), an imported exact B-rep (``brep``:
  OpenCascade's BREP text, so trimmed faces re-export exactly) or an imported
  triangle ``mesh``, or a kernel ``body`` (:class:`geometry.brep.BRepBody`:
  trimmed NURBS faces sharing edges, shells and solids; issue 14);
  :attr:`Part.kind` says which.
- :class:`Node` is an assembly (``children``: node ids) or an instance of one
  part (``part``: a part id), placed by its LOCAL ``transform`` relative to its
  parent: a (4, 4) matrix, rigid or uniformly scaled (``s R`` with ``R`` a
  rotation and ``s > 0``). A node's ``color`` overrides its part's.
- :class:`Model` holds the parts, the nodes, the ``root`` node id and the
  ``unit`` the source file declared (every length inside is millimetres).

The nodes form one tree from the root; a sub-assembly used N times in a file
is N subtrees of nodes (the expanded tree, as OpenCascade's
``RWGltf_CafWriter`` writes it), while a part used N times is stored once and
referenced by N leaf nodes. The model keeps its nodes in depth-first order
from the root (children in their own order) and its parts in the order they
are first placed, whatever order they were given in: two equal trees are equal
models with equal digests.

The effective colour of an instance follows OpenCascade's ``XCAFPrs`` styles:
the instance node's colour, else its part's, else the nearest assembly's above
it (:meth:`Model.instances`). Per-face colours (:attr:`Part.face_colors`) win
over all of these on their faces.

JSON (:func:`model_record` / :func:`model_from_json`), version 1::

    {"type": "document", "version": 1, "name": str, "unit": "mm" | ... | null, "root": "n0",
     "nodes": [{"id": "n0", "name": str, "transform": [16 numbers, row-major] (absent: identity),
                "color": [r, g, b] | "#rrggbb" | null, "layer": str | null, "product": str | null,
                "children": ["n1", ...]  |  "part": "p0"}, ...],
     "parts": [{"id": "p0", "name": str, "color": ..., "face_colors": [...], "layers": [str, ...],
                "faces": [bspline_surface, ...], "curves": [bspline_curve, ...],
                "mesh": {"vertices": [[x, y, z], ...], "triangles": [[i, j, k], ...]},
                "body": brep_body}, ...]}

A part has ``faces`` / ``curves``, ``mesh`` or ``body`` (the wire format of
:meth:`geometry.brep.BRepBody.to_dict`, ``BREP_BODY_SCHEMA``). :func:`model_from_json` also
reads the flat model of before (``{"type": "model", "name", "faces", "curves",
"color", "face_colors", "mesh"}``), a bare curve and a bare surface dict, each
as a one-part document (:meth:`Model.single`). Colours are sRGB in [0, 1].

This module imports the kernel and :mod:`service.mesh` only, never
OpenCascade: an imported B-rep stays BREP text here. The record of a model
(:func:`model_record`) marks a B-rep part by the sha256 of its text, which
storage keeps beside it (:func:`model_from_record` puts it back);
:func:`service.exchange.kernel_json.model_to_json` gives the public JSON, a
B-rep part's faces and free edges converted to NURBS (OpenCascade, in the
sandbox).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import unicodedata
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np

from geometry.curve import BSplineCurve
from geometry.errors import GeometryError
from service.mesh import vertex_normals

if TYPE_CHECKING:
    from geometry.brep import BRepBody
    from geometry.surface import BSplineSurface
    from geometry.tessellate import Mesh

Color = tuple[float, float, float]

#: What geometry a part holds (see :attr:`Part.kind`).
PartKind = Literal["geometry", "brep", "mesh", "body"]

_HEX = re.compile(r"^#([0-9a-fA-F]{6})$")
_MODEL_KEYS = {"type", "name", "faces", "curves", "color", "face_colors", "mesh"}
_DOCUMENT_KEYS = {"type", "version", "name", "unit", "root", "nodes", "parts"}
_NODE_KEYS = {"id", "name", "transform", "color", "layer", "product", "children", "part"}
_PART_KEYS = {"id", "name", "color", "face_colors", "layers", "faces", "curves", "mesh", "body"}
_ID = re.compile(r"^[A-Za-z0-9_.:-]{1,64}$")

#: The document JSON's version (``"version"``); a reader refuses any other.
DOCUMENT_VERSION = 1

#: Longest model, node, part, product or layer name (characters) kept; longer names are cut.
MAX_NAME_LENGTH = 200

#: The name of a model whose name has nothing printable in it.
DEFAULT_NAME = "model"

#: The name of a node or part without one (the importers give theirs a better one when they can).
DEFAULT_NODE_NAME = "node"
DEFAULT_PART_NAME = "part"

#: Most nodes a document may have (the expanded tree). A sub-assembly used twice at each of 20 levels
#: expands to a million instances from a few kilobytes of STEP; real assemblies (a car: some 30,000
#: instances) stay well below. The XCAF reader stops at its own equal limit while it expands.
MAX_NODES = 200_000

#: Most parts a document may have (each is placed at least once, so at most one per node).
MAX_PARTS = MAX_NODES

#: Most levels of nesting below the root (real product structures are a few tens of levels deep).
MAX_DEPTH = 64

#: Most layers one part may carry.
MAX_LAYERS = 64

#: A placement's linear part must be ``s R`` with ``R`` orthonormal to this (max |R^T R - I|):
#: placements printed with 7 significant digits (3MF and OBJ tools) are orthonormal to about 1e-7;
#: anything further off is a shear or a non-uniform scale. OpenCascade re-orthogonalizes what it gets.
ORTHONORMAL_TOLERANCE = 1e-6

#: A scale this close to 1 is 1 (the rounding of a rigid transform's determinant).
UNIT_SCALE_TOLERANCE = 1e-12

#: Length units a document may record as its source's (lengths inside are always mm).
UNITS = ("mm", "cm", "m", "um", "km", "inch", "ft")

#: The identity placement, shared and read-only: every identity transform of a node is this array.
IDENTITY = np.eye(4)
IDENTITY.setflags(write=False)
_IDENTITY_ROWS = IDENTITY.tolist()


def sanitize_name(name: str, fallback: str = DEFAULT_NAME) -> str:
    """``name`` as printable Unicode of bounded length: the one rule for every model name.

    NFC-normalised; every whitespace character (tab, newline, the line and
    paragraph separators, ...) becomes a space and runs of spaces one space;
    every other character that is not printable (Unicode categories C*:
    controls such as NUL, format characters such as the right-to-left
    marks and zero-width joiners, surrogates, private-use and unassigned code
    points) is dropped; the result is stripped and cut to
    :data:`MAX_NAME_LENGTH` characters; ``fallback`` when nothing is left.
    What is left is valid XML 1.0 character data and holds no line break, so
    each format's own escaping makes it safe (XML, STEP and IGES strings,
    OBJ and PLY lines, JSON). A sanitized name sanitizes to itself.

    Examples
    --------
    >>> sanitize_name("a\\x00b\\n c\\u200f")
    'ab c'
    >>> sanitize_name("\\x00\\x01")
    'model'
    """
    if not isinstance(name, str):
        raise ModelError(f"name must be a string, got {type(name).__name__}", "name")
    # Bound the work first: a name needs many dropped characters to pass 16 times the limit.
    text = unicodedata.normalize("NFC", name[: 16 * MAX_NAME_LENGTH])
    kept = "".join(" " if c.isspace() else c for c in text if c.isspace() or c.isprintable())
    return " ".join(kept.split())[:MAX_NAME_LENGTH].rstrip() or fallback


class ModelError(ValueError):
    """A model or its JSON is invalid; ``field`` names where (``"parts[1].faces[2].knots_u[3]"``)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


def _prefix_error(exc: ModelError, prefix: str) -> ModelError:
    return ModelError(exc.message, prefix if exc.field is None else f"{prefix}.{exc.field}")


def _check_id(value: Any, field: str) -> str:
    if not isinstance(value, str) or not _ID.match(value):
        raise ModelError(f"{field} must be 1 to 64 letters, digits or _.:- characters, got {value!r}", field)
    return value


def _optional_name(value: Any, field: str) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise ModelError(f"{field} must be a string or null, got {type(value).__name__}", field)
    cleaned = sanitize_name(value, "")
    return cleaned or None


# -- placements ---------------------------------------------------------------------
def similarity(matrix: Any, field: str = "transform") -> tuple[float, np.ndarray, np.ndarray]:
    """Split a rigid or uniformly scaled transform into ``(scale, rotation, translation)``.

    Parameters
    ----------
    matrix : (4, 4) array_like
        ``[[s R, t], [0, 0, 0, 1]]`` with ``R`` a rotation (det +1) and ``s > 0``.
    field : str
        Names the transform in errors.

    Returns
    -------
    scale : float
        ``s`` (exactly 1.0 within :data:`UNIT_SCALE_TOLERANCE`).
    rotation : (3, 3) float64
    translation : (3,) float64

    Raises
    ------
    ModelError
        A mirror, a shear, a non-uniform or zero scale, a non-finite entry or
        a last row other than ``[0, 0, 0, 1]``.
    """
    try:
        m = np.asarray(matrix, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelError(f"{field} must be a 4 x 4 matrix of numbers", field) from None
    if m.shape != (4, 4):
        raise ModelError(f"{field} must be a 4 x 4 matrix, got shape {m.shape}", field)
    # Python floats: a document checks up to MAX_NODES placements, and numpy's per-call cost is 5x this.
    rows = m.tolist()
    if not all(math.isfinite(x) for row in rows for x in row):
        raise ModelError(f"{field} has a non-finite entry", field)
    if rows[3] != [0.0, 0.0, 0.0, 1.0]:
        raise ModelError(f"{field}: the last row must be [0, 0, 0, 1], got {rows[3]}", field)
    (a0, a1, a2, _), (b0, b1, b2, _), (c0, c1, c2, _) = rows[0], rows[1], rows[2]
    determinant = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    if not determinant > 0.0:
        kind = "a mirror" if determinant < 0.0 else "degenerate"
        raise ModelError(f"{field} is {kind} (determinant {determinant:.6g}); only rotations, translations "
                         "and uniform scales > 0 are placements", field)
    scale = math.cbrt(determinant)
    if abs(scale - 1.0) <= UNIT_SCALE_TOLERANCE:
        scale = 1.0
    columns = ((a0, b0, c0), (a1, b1, c1), (a2, b2, c2))
    s2 = scale * scale
    error = max(abs((u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / s2 - (1.0 if i == j else 0.0))
                for i, u in enumerate(columns) for j, v in enumerate(columns) if j >= i)
    if not error <= ORTHONORMAL_TOLERANCE:
        raise ModelError(f"{field} is a shear or a non-uniform scale (|R^T R - I| = {error:.3g} after dividing "
                         f"by the scale {scale:.6g}); only rotations, translations and uniform scales are "
                         "placements", field)
    return scale, m[:3, :3] / scale, m[:3, 3].copy()


def placement(matrix: Any, field: str = "transform") -> np.ndarray:
    """``matrix`` as a read-only (4, 4) float64 placement (a copy), checked by :func:`similarity`.

    The identity is always the one shared identity matrix, so callers can skip it by ``is``.
    """
    if matrix is IDENTITY:
        return IDENTITY
    similarity(matrix, field)
    out = np.array(matrix, dtype=np.float64)
    if out.tolist() == _IDENTITY_ROWS:
        return IDENTITY
    out.setflags(write=False)
    return out


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """``outer @ inner`` as a read-only placement (the shared identity skipped)."""
    if outer is IDENTITY:
        return inner
    if inner is IDENTITY:
        return outer
    product = outer @ inner
    product.setflags(write=False)
    return product


def scale_of(matrix: np.ndarray) -> float:
    """The uniform scale ``s`` of a placement (:func:`similarity`'s, unchecked: ``cbrt(det)``)."""
    if matrix is IDENTITY:
        return 1.0
    scale = float(np.cbrt(np.linalg.det(matrix[:3, :3])))
    return 1.0 if abs(scale - 1.0) <= UNIT_SCALE_TOLERANCE else scale


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``points (n, 3)`` placed by the (4, 4) ``matrix``: ``points @ M[:3, :3].T + M[:3, 3]``."""
    return np.asarray(points, dtype=np.float64) @ matrix[:3, :3].T + matrix[:3, 3]


# -- parts and nodes ------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Part:
    """Geometry stored once, however often the document places it.

    Attributes
    ----------
    id : str
        Unique in its document (``"p0"``, ``"p1"``, ...): 1 to 64 letters, digits or ``_.:-``.
    name : str
        The product name (``nut``), made printable and bounded by :func:`sanitize_name`
        (``"part"`` when nothing is left).
    color : (r, g, b) in [0, 1] or None
    face_colors : tuple of (r, g, b) or None
        Empty, or one entry per face: per kernel face (``faces``), or, for an
        imported B-rep, per B-rep face in ``TopExp`` order (the order of
        :func:`service.occ.bridge.iter_faces` and of the faces of
        :func:`service.exchange.kernel_json.model_to_json`). A mesh part has none.
    faces : tuple of BSplineSurface
        Kernel NURBS faces (untrimmed patches); sewn into shells and solids on export.
    curves : tuple of BSplineCurve
        Wire-only geometry; each curve exports as an edge.
    brep : bytes or None
        An imported exact B-rep as OpenCascade BREP text, in millimetres.
    mesh : Mesh or None
        Imported triangles (``geometry.tessellate.Mesh``, see :func:`make_mesh`), millimetres.
    layers : tuple of str
        The layers the source file put the part's shape on (STEP and IGES keep them).
    body : BRepBody or None
        A kernel B-rep body (:class:`geometry.brep.BRepBody`): trimmed faces sharing edges, in
        millimetres; ``face_colors`` are then per body face.

    A part holds exactly one kind of geometry (:attr:`kind`): faces and/or
    curves, or ``brep``, or ``mesh``, or ``body``.

    Raises
    ------
    ModelError
        Naming the field (``"face_colors"``, ``"mesh"``, ...).
    """

    id: str
    name: str = DEFAULT_PART_NAME
    color: Color | None = None
    face_colors: tuple[Color | None, ...] = ()
    faces: tuple[BSplineSurface, ...] = ()
    curves: tuple[BSplineCurve, ...] = ()
    brep: bytes | None = None
    mesh: Mesh | None = None
    layers: tuple[str, ...] = ()
    body: BRepBody | None = None

    def __post_init__(self) -> None:
        _check_id(self.id, "id")
        object.__setattr__(self, "name", sanitize_name(self.name, DEFAULT_PART_NAME))
        object.__setattr__(self, "color", parse_color(self.color))
        object.__setattr__(self, "face_colors",
                           tuple(parse_color(c, f"face_colors[{i}]") for i, c in enumerate(self.face_colors)))
        object.__setattr__(self, "faces", tuple(self.faces))
        object.__setattr__(self, "curves", tuple(self.curves))
        layers = tuple(_optional_name(layer, f"layers[{i}]") for i, layer in enumerate(self.layers))
        if len(layers) > MAX_LAYERS:
            raise ModelError(f"a part has at most {MAX_LAYERS} layers, got {len(layers)}", "layers")
        object.__setattr__(self, "layers", tuple(dict.fromkeys(layer for layer in layers if layer)))
        kernel = bool(self.faces or self.curves)
        kinds = int(kernel) + int(self.brep is not None) + int(self.mesh is not None) + int(self.body is not None)
        if kinds == 0:
            raise ModelError("a part needs at least one face, curve, B-rep, mesh or body", "faces")
        if kinds > 1:
            where = "brep" if self.brep is not None else "mesh" if self.mesh is not None else "body"
            raise ModelError(
                "a part holds one kind of geometry: kernel faces and curves, a B-rep, a mesh or a body", where)
        if self.body is not None:
            from geometry.brep import BRepBody

            if not isinstance(self.body, BRepBody):
                raise ModelError(f"body must be a BRepBody, got {type(self.body).__name__}", "body")
            if self.body.n_faces == 0:
                raise ModelError("a body part needs at least one face", "body")
            if self.face_colors and len(self.face_colors) != self.body.n_faces:
                raise ModelError(f"face_colors must have one entry per body face ({self.body.n_faces}), "
                                 f"got {len(self.face_colors)}", "face_colors")
        if self.brep is not None and not isinstance(self.brep, bytes):
            raise ModelError(f"brep must be bytes (BREP text), got {type(self.brep).__name__}", "brep")
        if self.mesh is not None and self.face_colors:
            raise ModelError("a mesh part has no face_colors", "face_colors")
        if self.face_colors and self.brep is None and self.body is None and len(self.face_colors) != len(self.faces):
            raise ModelError(
                f"face_colors must have one entry per face ({len(self.faces)}), got {len(self.face_colors)}",
                "face_colors",
            )

    @property
    def kind(self) -> PartKind:
        """``"brep"`` (an imported B-rep), ``"mesh"`` (imported triangles), ``"body"`` (a kernel B-rep body) or
        ``"geometry"`` (kernel NURBS patches and curves)."""
        if self.brep is not None:
            return "brep"
        if self.body is not None:
            return "body"
        if self.mesh is not None:
            return "mesh"
        return "geometry"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Part):
            return NotImplemented
        if (self.id, self.name, self.color, self.face_colors, self.faces, self.curves, self.brep, self.layers) != (
                other.id, other.name, other.color, other.face_colors, other.faces, other.curves, other.brep,
                other.layers):
            return False
        if (self.body is None) != (other.body is None):
            return False
        if self.body is not None and other.body is not None and self.body.to_dict() != other.body.to_dict():
            return False
        if self.mesh is None or other.mesh is None:
            return self.mesh is other.mesh
        return bool(np.array_equal(self.mesh.vertices, other.mesh.vertices)
                    and np.array_equal(self.mesh.triangles, other.mesh.triangles))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Node:
    """One node of the document's tree: an assembly (``children``) or an instance of one part (``part``).

    Attributes
    ----------
    id : str
        Unique in its document (``"n0"`` is usually the root): 1 to 64 letters, digits or ``_.:-``.
    name : str
        The instance name (``nut_1``; the root's is the top product's), made
        printable by :func:`sanitize_name` (``"node"`` when nothing is left).
    transform : (4, 4) float64, read-only
        The LOCAL placement relative to the parent, rigid or uniformly scaled
        with scale > 0 (:func:`similarity`); identity by default.
    color : (r, g, b) in [0, 1] or None
        An instance colour, which overrides the part's (and, on an assembly,
        colours what below has no colour of its own).
    layer : str or None
    children : tuple of str
        The ids of an assembly's child nodes, in order.
    part : str or None
        The id of the part an instance places; None for an assembly.
    product : str or None
        An assembly's product name (STEP's ``PRODUCT``, ``rod-assembly``) when
        it differs from its instance name; None for instances (their part has it).

    Raises
    ------
    ModelError
        Naming the field (``"transform"``, ``"part"``, ...).
    """

    id: str
    name: str = DEFAULT_NODE_NAME
    transform: np.ndarray = field(default_factory=lambda: IDENTITY)
    color: Color | None = None
    layer: str | None = None
    children: tuple[str, ...] = ()
    part: str | None = None
    product: str | None = None

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Unpickled (a model handed back by a sandbox child), the identity must be the shared IDENTITY again, as
        # after construction: the document record, and so the model id, leaves identity placements out by ``is``.
        self.__dict__.update(state)
        object.__setattr__(self, "transform", placement(self.transform))

    def __post_init__(self) -> None:
        _check_id(self.id, "id")
        object.__setattr__(self, "name", sanitize_name(self.name, DEFAULT_NODE_NAME))
        object.__setattr__(self, "transform", placement(self.transform))
        object.__setattr__(self, "color", parse_color(self.color))
        object.__setattr__(self, "layer", _optional_name(self.layer, "layer"))
        object.__setattr__(self, "product", _optional_name(self.product, "product"))
        if isinstance(self.children, str):
            raise ModelError("children must be a list of node ids", "children")
        object.__setattr__(self, "children",
                           tuple(_check_id(c, f"children[{i}]") for i, c in enumerate(self.children)))
        if self.part is not None:
            _check_id(self.part, "part")
            if self.children:
                raise ModelError("a node is an assembly (children) or an instance (part), never both", "part")

    @property
    def is_assembly(self) -> bool:
        """True for an assembly node (it places no part)."""
        return self.part is None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Node):
            return NotImplemented
        return (self.id, self.name, self.color, self.layer, self.children, self.part, self.product) == (
            other.id, other.name, other.color, other.layer, other.children, other.part, other.product
        ) and bool(np.array_equal(self.transform, other.transform))

    __hash__ = None  # type: ignore[assignment]


class Instance(NamedTuple):
    """One placed part (see :meth:`Model.instances`).

    Attributes
    ----------
    path : tuple of str
        Node ids from the root to the instance node (its id is ``path[-1]``).
    part : Part
    transform : (4, 4) float64, read-only
        World placement: the product of the local transforms along ``path``, the root's included.
    color : (r, g, b) or None
        The effective colour (OpenCascade's ``XCAFPrs`` rule: node, else part, else nearest assembly).
    """

    path: tuple[str, ...]
    part: Part
    transform: np.ndarray
    color: Color | None


# -- the document ---------------------------------------------------------------------
def _by_id(items: Sequence[Any], kind: type[Node] | type[Part], field: str, what: str
           ) -> tuple[dict[str, Any], dict[str, int]]:
    """``items`` by id and each id's index, checked: every item a ``kind``, no id twice."""
    index: dict[str, Any] = {}
    position: dict[str, int] = {}
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise ModelError(f"{field}[{i}] must be a {kind.__name__}, got {type(item).__name__}", f"{field}[{i}]")
        if item.id in index:
            raise ModelError(f"{what} id {item.id!r} is used twice", f"{field}[{i}].id")
        index[item.id] = item
        position[item.id] = i
    return index, position


@dataclass(frozen=True)
class Model:
    """A CAD document: a tree of :class:`Node` over :class:`Part`, validated once (see the module docstring).

    Attributes
    ----------
    name : str
        The document's name, made printable and bounded by :func:`sanitize_name`.
    parts : tuple of Part
        In the order the depth-first walk from the root first places them.
    nodes : tuple of Node
        Depth first from the root (the root first), children in their order.
    root : str
        The id of the root node.
    unit : str or None
        The length unit the source file declared (one of :data:`UNITS`), recorded;
        every length inside is mm. None when the file declares none (STL, OBJ, PLY).

    Raises
    ------
    ModelError
        Unless ids are unique and valid, every reference exists, the nodes form
        one tree from ``root`` (each other node has exactly one parent, no
        cycle, all reachable), every part is placed at least once, and the
        counts and depth are within :data:`MAX_NODES`, :data:`MAX_PARTS` and
        :data:`MAX_DEPTH`. ``field`` names the node or part as given
        (``"nodes[3].children[1]"``, ``"parts[2]"``).
    """

    name: str
    parts: tuple[Part, ...]
    nodes: tuple[Node, ...]
    root: str = "n0"
    unit: str | None = "mm"
    _node_index: dict[str, Node] = field(init=False, repr=False, compare=False)
    _part_index: dict[str, Part] = field(init=False, repr=False, compare=False)
    _parent: dict[str, str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", sanitize_name(self.name))
        if self.unit is not None and self.unit not in UNITS:
            raise ModelError(f"unit must be one of {', '.join(UNITS)} or null, got {self.unit!r}", "unit")
        nodes = tuple(self.nodes)
        parts = tuple(self.parts)
        if not nodes:
            raise ModelError("a document needs at least one node", "nodes")
        if len(nodes) > MAX_NODES:
            raise ModelError(f"a document has at most {MAX_NODES:,} nodes, got {len(nodes):,}", "nodes")
        if len(parts) > MAX_PARTS:
            raise ModelError(f"a document has at most {MAX_PARTS:,} parts, got {len(parts):,}", "parts")
        if not parts:
            raise ModelError("a document needs at least one part", "parts")
        node_index, position = _by_id(nodes, Node, "nodes", "node")
        part_index, part_position = _by_id(parts, Part, "parts", "part")
        if self.root not in node_index:
            raise ModelError(f"root {self.root!r} is not the id of a node", "root")
        parent: dict[str, str] = {}
        used: set[str] = set()
        for i, node in enumerate(nodes):
            if node.part is not None:
                if node.part not in part_index:
                    raise ModelError(f"node {node.id!r} places part {node.part!r}, which does not exist",
                                     f"nodes[{i}].part")
                used.add(node.part)
            for k, child in enumerate(node.children):
                if child not in node_index:
                    raise ModelError(f"node {node.id!r} has child {child!r}, which does not exist",
                                     f"nodes[{i}].children[{k}]")
                if child == self.root or child in parent:
                    raise ModelError(f"node {child!r} has more than one parent (the nodes must form a tree)",
                                     f"nodes[{i}].children[{k}]")
                parent[child] = node.id
        for part in parts:
            if part.id not in used:
                raise ModelError(f"part {part.id!r} is not placed by any node", f"parts[{part_position[part.id]}]")
        # Depth first from the root: the canonical order of nodes and parts (a cycle is never reached).
        ordered: list[Node] = []
        part_order: dict[str, Part] = {}
        stack: list[tuple[str, int]] = [(self.root, 0)]
        while stack:
            node_id, depth = stack.pop()
            if depth > MAX_DEPTH:
                raise ModelError(f"the tree is more than {MAX_DEPTH} levels deep", f"nodes[{position[node_id]}]")
            node = node_index[node_id]
            ordered.append(node)
            if node.part is not None and node.part not in part_order:
                part_order[node.part] = part_index[node.part]
            stack.extend((child, depth + 1) for child in reversed(node.children))
        if len(ordered) != len(nodes):
            reached = {node.id for node in ordered}
            detached = next(i for i, node in enumerate(nodes) if node.id not in reached)
            raise ModelError(f"{len(nodes) - len(ordered)} node(s) are not reachable from the root (a cycle or a "
                             "detached subtree)", f"nodes[{detached}]")
        object.__setattr__(self, "nodes", tuple(ordered))
        object.__setattr__(self, "parts", tuple(part_order.values()))
        object.__setattr__(self, "_node_index", node_index)
        object.__setattr__(self, "_part_index", part_index)
        object.__setattr__(self, "_parent", parent)

    # -- construction
    @classmethod
    def single(
        cls,
        name: str,
        *,
        faces: Sequence[BSplineSurface] = (),
        curves: Sequence[BSplineCurve] = (),
        color: Color | None = None,
        face_colors: Sequence[Color | None] = (),
        brep: bytes | None = None,
        mesh: Mesh | None = None,
        layers: Sequence[str] = (),
        unit: str | None = "mm",
        body: BRepBody | None = None,
    ) -> Model:
        """A one-part document: root node ``n0`` named like the model, placing part ``p0`` (also so named).

        The part holds the geometry and the colours (see :class:`Part`).
        """
        cleaned = sanitize_name(name)
        part = Part("p0", cleaned, color, tuple(face_colors), tuple(faces), tuple(curves), brep, mesh, tuple(layers),
                    body)
        return cls(cleaned, (part,), (Node("n0", cleaned, part="p0"),), "n0", unit)

    def renamed(self, name: str) -> Model:
        """The document named ``name``, its root node too (the root is the top product); parts keep theirs."""
        root = self._node_index[self.root]
        cleaned = sanitize_name(name)
        top = Node(root.id, cleaned, root.transform, root.color, root.layer, root.children, root.part, root.product)
        return Model(cleaned, self.parts, (top, *self.nodes[1:]), self.root, self.unit)

    # -- lookups
    def node(self, node_id: str) -> Node:
        """The node with this id; :class:`ModelError` (field ``"node"``) when there is none."""
        try:
            return self._node_index[node_id]
        except (KeyError, TypeError):
            raise ModelError(f"no node {node_id!r} in the document", "node") from None

    def part(self, part_id: str) -> Part:
        """The part with this id; :class:`ModelError` (field ``"part"``) when there is none."""
        try:
            return self._part_index[part_id]
        except (KeyError, TypeError):
            raise ModelError(f"no part {part_id!r} in the document", "part") from None

    def parent(self, node_id: str) -> str | None:
        """The id of the node's parent; None for the root."""
        self.node(node_id)
        return self._parent.get(node_id)

    def path(self, node_id: str) -> tuple[str, ...]:
        """Node ids from the root down to ``node_id``."""
        self.node(node_id)
        path = [node_id]
        while path[-1] in self._parent:
            path.append(self._parent[path[-1]])
        return tuple(reversed(path))

    def world_transform(self, node_id: str) -> np.ndarray:
        """The node's placement in the document: the product of the local transforms from the root, (4, 4)."""
        world = IDENTITY
        for step in self.path(node_id):
            world = compose(world, self._node_index[step].transform)
        return world

    @property
    def is_single(self) -> bool:
        """True when the document is one node placing one part where it is (no transform, no own colour).

        Such a document writes exactly like its part alone (the flat model of before issue 13).
        """
        root = self._node_index[self.root]
        return len(self.nodes) == 1 and root.transform is IDENTITY and root.color is None

    # -- walks
    def instances(self) -> Iterator[Instance]:
        """Every placed part, depth first from the root, with its world transform and effective colour."""
        root = self._node_index[self.root]
        stack: list[tuple[Node, tuple[str, ...], np.ndarray, Color | None]] = [
            (root, (root.id,), root.transform, None)]
        while stack:
            node, path, world, inherited = stack.pop()
            if node.part is not None:
                part = self._part_index[node.part]
                yield Instance(path, part, world, node.color or part.color or inherited)
                continue
            color = node.color or inherited
            for child_id in reversed(node.children):
                child = self._node_index[child_id]
                stack.append((child, (*path, child_id), compose(world, child.transform), color))

    def subtree(self, node_id: str) -> Model:
        """The document of one sub-assembly or part instance, placed where it sits in this document.

        The node becomes the root, its world placement (:meth:`world_transform`)
        its transform, so an exported sub-assembly sits where it sat in the
        assembly; it carries the colour it inherited from the assemblies above
        (for an instance, only when its part has no colour of its own: the
        part's colour wins over an inherited one), so every instance keeps its
        effective colour. Ids, names and parts are kept; the name of the new
        document is the node's. The whole document for its root.

        Raises
        ------
        ModelError
            ``field="node"`` for an unknown node id.
        """
        node = self.node(node_id)
        if node_id == self.root:
            return self
        inherited: Color | None = None
        for step in self.path(node_id)[:-1]:
            inherited = self._node_index[step].color or inherited
        color = node.color
        if color is None and (node.part is None or self._part_index[node.part].color is None):
            color = inherited
        kept: list[Node] = []
        stack = [node_id]
        while stack:
            current = self._node_index[stack.pop()]
            kept.append(current)
            stack.extend(reversed(current.children))
        root = Node(node.id, node.name, self.world_transform(node_id), color, node.layer, node.children, node.part,
                    node.product)
        used = dict.fromkeys(n.part for n in kept if n.part is not None)
        return Model(node.name, tuple(self._part_index[p] for p in used if p is not None), (root, *kept[1:]),
                     node.id, self.unit)


def common_color(model: Model) -> Color | None:
    """The effective colour every instance shows when they all show the same one, else None.

    Per-face colours are not looked at: a writer that has one colour for the whole
    model (the flat mesh formats) writes this one.
    """
    colors = {instance.color for instance in model.instances()}
    return colors.pop() if len(colors) == 1 else None


# -- colors -------------------------------------------------------------------------
def parse_color(value: Any, field: str = "color") -> Color | None:
    """``None``, ``"#rrggbb"`` or ``[r, g, b]`` with components in [0, 1], as a float triple."""
    if value is None:
        return None
    if isinstance(value, str):
        match = _HEX.match(value.strip())
        if match is None:
            raise ModelError(f"{field} must be '#rrggbb' or [r, g, b], got {value!r}", field)
        digits = match.group(1)
        return (int(digits[0:2], 16) / 255.0, int(digits[2:4], 16) / 255.0, int(digits[4:6], 16) / 255.0)
    if isinstance(value, (list, tuple, np.ndarray)) and len(value) == 3:
        out = []
        for k, component in enumerate(value):
            if isinstance(component, (bool, np.bool_)) or not isinstance(component, (int, float, np.number)):
                raise ModelError(f"{field}[{k}] must be a number, got {component!r}", f"{field}[{k}]")
            number = float(component)
            if not (0.0 <= number <= 1.0):
                raise ModelError(f"{field}[{k}] must be in [0, 1], got {number}", f"{field}[{k}]")
            out.append(number)
        return (out[0], out[1], out[2])
    raise ModelError(f"{field} must be '#rrggbb' or [r, g, b], got {value!r}", field)


# -- JSON in ------------------------------------------------------------------------
def _prefixed(exc: GeometryError, prefix: str) -> ModelError:
    field = prefix if exc.field is None else f"{prefix}.{exc.field}"
    return ModelError(f"{prefix}: {exc.message}", field)


def _surface_from(data: Any, field: str) -> BSplineSurface:
    from geometry.surface import BSplineSurface

    try:
        return BSplineSurface.from_dict(data)
    except GeometryError as exc:
        raise _prefixed(exc, field) from None


def _curve_from(data: Any, field: str) -> BSplineCurve:
    try:
        return BSplineCurve.from_dict(data)
    except GeometryError as exc:
        raise _prefixed(exc, field) from None


def _list(data: Mapping[str, Any], key: str, where: str = "") -> list[Any]:
    value = data.get(key, [])
    if value is None:
        return []
    if not isinstance(value, list):
        raise ModelError(f"{where}{key} must be a list, got {type(value).__name__}", f"{where}{key}")
    return value


def _mesh_from(data: Any, field: str = "mesh") -> Mesh:
    if not isinstance(data, dict) or set(data) - {"vertices", "triangles"}:
        raise ModelError(f"{field} must be {{'vertices': [[x, y, z], ...], 'triangles': [[i, j, k], ...]}}", field)
    try:
        vertices = np.array(data.get("vertices"), dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelError(f"{field}.vertices must be a list of [x, y, z]", f"{field}.vertices") from None
    try:
        triangles = np.array(data.get("triangles"), dtype=np.int64)
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"{field}.triangles must be a list of [i, j, k] integers", f"{field}.triangles") from None
    return make_mesh(vertices, triangles, field)


def _body_from(data: Any, field: str) -> BRepBody:
    """A kernel body from its wire format (:meth:`geometry.brep.BRepBody.from_dict` checks every field)."""
    from geometry.brep import BRepBody

    try:
        return BRepBody.from_dict(data)
    except GeometryError as exc:
        raise _prefixed(exc, field) from None


def make_mesh(vertices: Any, triangles: Any, field: str = "mesh") -> Mesh:
    """A kernel ``Mesh`` holding imported triangles.

    Checked: finite vertices, indices in range. Normals are area-weighted
    from the triangles; ``uv``, ``corner_uv``, ``tolerance`` and
    ``max_deviation`` are NaN, since no exact surface lies behind the mesh.
    """
    from geometry.tessellate import Mesh

    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] == 0:
        raise ModelError(f"{field}.vertices must be a non-empty list of [x, y, z], got shape {v.shape}",
                         f"{field}.vertices")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"{field}.vertices must be finite", f"{field}.vertices")
    if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] == 0 or not np.issubdtype(t.dtype, np.integer):
        raise ModelError(f"{field}.triangles must be a non-empty list of [i, j, k] integers, got shape {t.shape}",
                         f"{field}.triangles")
    if t.min() < 0 or t.max() >= v.shape[0]:
        raise ModelError(f"{field}.triangles refer to vertices outside 0..{v.shape[0] - 1}", f"{field}.triangles")
    t = t.astype(np.int64)
    normals = vertex_normals(v, t)
    # No exact surface lies behind an imported mesh: no parameters, and no
    # tolerance or deviation to speak of (NaN, not a made-up 0).
    return Mesh(
        vertices=v,
        triangles=t,
        normals=normals,
        uv=np.full((v.shape[0], 2), np.nan),
        face_index=np.zeros(t.shape[0], dtype=np.int64),
        corner_uv=np.full((t.shape[0], 3, 2), np.nan),
        max_deviation=float("nan"),
        tolerance=float("nan"),
    )


def _document_name(data: Mapping[str, Any]) -> str:
    name = data.get("name", DEFAULT_NAME)
    if not isinstance(name, str) or not name.strip():
        raise ModelError("name must be a non-empty string", "name")
    return name


def _flat_model(data: Mapping[str, Any]) -> Model:
    unknown = sorted(set(data) - _MODEL_KEYS)
    if unknown:
        raise ModelError(f"{unknown[0]} is not a field of a model", unknown[0])
    name = _document_name(data)
    part = _part_geometry(data, "", "p0", name)
    return Model(name, (part,), (Node("n0", name, part="p0"),))


def _part_geometry(data: Mapping[str, Any], where: str, part_id: str, name: str, brep: bytes | None = None,
                   layers: Sequence[str] = ()) -> Part:
    """A part from the geometry keys of a flat model or a document's part (``where`` prefixes fields)."""
    faces = tuple(_surface_from(f, f"{where}faces[{i}]") for i, f in enumerate(_list(data, "faces", where)))
    curves = tuple(_curve_from(c, f"{where}curves[{i}]") for i, c in enumerate(_list(data, "curves", where)))
    color = parse_color(data.get("color"), f"{where}color")
    raw_colors = _list(data, "face_colors", where)
    face_colors = tuple(parse_color(c, f"{where}face_colors[{i}]") for i, c in enumerate(raw_colors))
    mesh = None if data.get("mesh") is None else _mesh_from(data["mesh"], f"{where}mesh")
    body = None if data.get("body") is None else _body_from(data["body"], f"{where}body")
    if brep is None and body is None and face_colors and len(face_colors) != len(faces):
        raise ModelError(f"face_colors must have one entry per face ({len(faces)}), got {len(face_colors)}",
                         f"{where}face_colors")
    if brep is not None:
        # The stored record of a B-rep part: its geometry is the BREP text, not these keys.
        faces, curves = (), ()
    elif not faces and not curves and mesh is None and body is None:
        raise ModelError("a model needs at least one face, curve, mesh or body", f"{where}faces")
    try:
        return Part(part_id, name, color, face_colors, faces, curves, brep, mesh, tuple(layers), body)
    except ModelError as exc:
        raise _prefix_error(exc, where.rstrip(".")) if where else exc from None


def _part_from(data: Any, where: str, breps: Mapping[str, bytes] | None) -> Part:
    if not isinstance(data, dict):
        raise ModelError(f"{where} must be an object, got {type(data).__name__}", where)
    keys = _PART_KEYS | ({"brep"} if breps is not None else set())
    unknown = sorted(set(data) - keys)
    if unknown:
        raise ModelError(f"{unknown[0]} is not a field of a part", f"{where}.{unknown[0]}")
    part_id = _check_id(data.get("id"), f"{where}.id")
    name = data.get("name", DEFAULT_PART_NAME)
    if not isinstance(name, str):
        raise ModelError("name must be a string", f"{where}.name")
    layers = _list(data, "layers", f"{where}.")
    if not all(isinstance(layer, str) for layer in layers):
        raise ModelError("layers must be a list of strings", f"{where}.layers")
    brep = None
    if breps is not None and data.get("brep") is not None:
        digest = data["brep"]
        if not isinstance(digest, str) or digest not in breps:
            raise ModelError(f"the B-rep {digest!r} of part {part_id!r} is not stored", f"{where}.brep")
        brep = breps[digest]
    return _part_geometry(data, f"{where}.", part_id, name, brep, layers)


def _transform_from(value: Any, where: str) -> np.ndarray:
    if value is None:
        return IDENTITY
    if not isinstance(value, list) or len(value) != 16:
        raise ModelError("transform must be 16 numbers (a 4 x 4 matrix, row-major)", where)
    for k, number in enumerate(value):
        if isinstance(number, bool) or not isinstance(number, (int, float)):
            raise ModelError(f"transform[{k}] must be a number, got {number!r}", f"{where}[{k}]")
    return placement(np.array(value, dtype=np.float64).reshape(4, 4), where)


def _node_from(data: Any, where: str) -> Node:
    if not isinstance(data, dict):
        raise ModelError(f"{where} must be an object, got {type(data).__name__}", where)
    unknown = sorted(set(data) - _NODE_KEYS)
    if unknown:
        raise ModelError(f"{unknown[0]} is not a field of a node", f"{where}.{unknown[0]}")
    node_id = _check_id(data.get("id"), f"{where}.id")
    if data.get("children") and data.get("part") is not None:
        raise ModelError("a node has children or a part, never both", f"{where}.part")
    children = _list(data, "children", f"{where}.")
    transform = _transform_from(data.get("transform"), f"{where}.transform")
    try:
        return Node(node_id, data.get("name", DEFAULT_NODE_NAME), transform,
                    parse_color(data.get("color"), "color"), data.get("layer"), tuple(children), data.get("part"),
                    data.get("product"))
    except ModelError as exc:
        raise _prefix_error(exc, where) from None


def _document(data: Mapping[str, Any], breps: Mapping[str, bytes] | None = None) -> Model:
    unknown = sorted(set(data) - _DOCUMENT_KEYS)
    if unknown:
        raise ModelError(f"{unknown[0]} is not a field of a document", unknown[0])
    version = data.get("version", DOCUMENT_VERSION)
    if version != DOCUMENT_VERSION or isinstance(version, bool):
        raise ModelError(f"version must be {DOCUMENT_VERSION}, got {version!r}", "version")
    name = _document_name(data)
    unit = data.get("unit", "mm")
    root = data.get("root", "n0")
    raw_nodes = _list(data, "nodes")
    raw_parts = _list(data, "parts")
    # Counted before anything is built: a hostile document is refused at its size.
    if len(raw_nodes) > MAX_NODES:
        raise ModelError(f"a document has at most {MAX_NODES:,} nodes, got {len(raw_nodes):,}", "nodes")
    if len(raw_parts) > MAX_PARTS:
        raise ModelError(f"a document has at most {MAX_PARTS:,} parts, got {len(raw_parts):,}", "parts")
    nodes = tuple(_node_from(n, f"nodes[{i}]") for i, n in enumerate(raw_nodes))
    parts = tuple(_part_from(p, f"parts[{i}]", breps) for i, p in enumerate(raw_parts))
    if not isinstance(root, str):
        raise ModelError(f"root must be a node id, got {root!r}", "root")
    return Model(name, parts, nodes, root, unit)


def model_from_json(data: Any) -> Model:
    """A model from a document, a flat model, a surface or a curve dict (see the module docstring).

    Raises
    ------
    ModelError
        Naming the field: ``"parts[1].faces[2].knots_u[3]"``, ``"nodes[4].transform"``, ``"color[1]"``, ...
    """
    if not isinstance(data, dict):
        raise ModelError(f"a model must be a JSON object, got {type(data).__name__}", None)
    kind = data.get("type")
    if kind == "document":
        return _document(data)
    if kind == "bspline_curve":
        return Model.single("curve", curves=(_curve_from(data, "curve"),))
    if kind == "bspline_surface":
        return Model.single("surface", faces=(_surface_from(data, "surface"),))
    if kind != "model":
        raise ModelError(
            f"type must be 'document', 'model', 'bspline_surface' or 'bspline_curve', got {kind!r}", "type")
    return _flat_model(data)


def model_from_record(record: Any, breps: Mapping[str, bytes]) -> Model:
    """A model from its stored record (:func:`model_record`), ``breps`` mapping each B-rep's sha256 to its text."""
    if isinstance(record, dict) and record.get("type") == "document":
        return _document(record, breps)
    return model_from_json(record)


# -- JSON out -----------------------------------------------------------------------
def _color_json(color: Color | None) -> list[float] | None:
    return None if color is None else [float(c) for c in color]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def node_record(node: Node) -> dict[str, Any]:
    """One node's JSON (see the module docstring); the transform is left out when it is the identity."""
    out: dict[str, Any] = {"id": node.id, "name": node.name}
    if node.transform is not IDENTITY:
        out["transform"] = [float(x) for x in node.transform.ravel()]
    out["color"] = _color_json(node.color)
    out["layer"] = node.layer
    if node.product is not None:
        out["product"] = node.product
    if node.part is not None:
        out["part"] = node.part
    else:
        out["children"] = list(node.children)
    return out


def part_record(part: Part, brep: Literal["omit", "digest"] = "omit") -> dict[str, Any]:
    """One part's JSON: kernel faces and curves, colours, layers, mesh.

    A B-rep part's geometry is its BREP text, which JSON does not hold: with
    ``brep="digest"`` (the stored record) the part carries ``"brep": sha256``
    of the text; with ``"omit"`` it has no faces (the exchange layer adds them
    as NURBS: :func:`service.exchange.kernel_json.model_to_json`).
    """
    out: dict[str, Any] = {
        "id": part.id,
        "name": part.name,
        "color": _color_json(part.color),
        "face_colors": [_color_json(c) for c in part.face_colors],
        "layers": list(part.layers),
        "faces": [f.to_dict() for f in part.faces],
        "curves": [c.to_dict() for c in part.curves],
    }
    if part.brep is not None and brep == "digest":
        out["brep"] = _sha(part.brep)
    if part.mesh is not None:
        out["mesh"] = {
            "vertices": np.asarray(part.mesh.vertices).tolist(),
            "triangles": np.asarray(part.mesh.triangles).tolist(),
        }
    if part.body is not None:
        out["body"] = part.body.to_dict()
    return out


def model_record(model: Model, brep: Literal["omit", "digest"] = "digest") -> dict[str, Any]:
    """The document's JSON (see the module docstring), nodes depth first and parts in first-use order.

    ``brep`` says how a B-rep part appears (:func:`part_record`): by default
    the sha256 of its BREP text, as storage keeps it beside the record
    (:func:`model_from_record` reads it back).
    """
    return {
        "type": "document",
        "version": DOCUMENT_VERSION,
        "name": model.name,
        "unit": model.unit,
        "root": model.root,
        "nodes": [node_record(node) for node in model.nodes],
        "parts": [part_record(part, brep) for part in model.parts],
    }


def model_digest(model: Model) -> str:
    """sha256 hex digest of a canonical serialization of the whole document (content-addressed ids).

    Canonical JSON (sorted keys, no spaces, floats in Python's shortest
    round-trip form) of :func:`model_record` (nodes depth first, parts in
    first-use order: the order the document was given in does not count),
    with each B-rep part's BREP text as its sha256 and each mesh's arrays
    (float64 / int64 little-endian bytes) as theirs. Two models with equal
    digests hold the same data; no B-rep is converted to compute it.
    """
    canonical = model_record(model, "digest")
    for record, part in zip(canonical["parts"], model.parts):
        if part.mesh is not None:
            vertices = np.ascontiguousarray(part.mesh.vertices, dtype="<f8")
            triangles = np.ascontiguousarray(part.mesh.triangles, dtype="<i8")
            record["mesh"] = {"vertices": _sha(vertices.tobytes()), "triangles": _sha(triangles.tobytes()),
                              "shape": [list(vertices.shape), list(triangles.shape)]}
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return _sha(text.encode("utf-8"))
