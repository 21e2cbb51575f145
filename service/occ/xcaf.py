"""STEP and IGES assemblies in and out of OpenCascade's XCAF documents, as plain Python data.

A CAD file holds a tree: assemblies whose components place other assemblies
or parts, each with a name, a colour and layers. OpenCascade's readers
(``STEPCAFControl_Reader`` / ``IGESCAFControl_Reader`` with colour, name and
layer modes) put it into an XCAF document (a ``TDocStd_Document``); this
module turns that document into an :class:`XDocument` and back, so the rest
of the service never touches OCAF labels. The document helper maps an
:class:`XDocument` to and from :class:`service.model.Model`.

The neutral form
----------------
:class:`XDocument` holds ``nodes`` and ``parts`` addressed by index, and the
index of the ``root`` node. A node is either an assembly (``children``) or an
instance of one part (``part``); its ``transform`` is its placement relative
to its parent. All lengths are millimetres: OpenCascade's readers convert the
file's unit to the session unit (mm) themselves; ``unit`` records what the
file declared. Colours are sRGB triples in [0, 1] (what ``#rrggbb`` means).

Reading
-------
The free shapes of the document (``XCAFDoc_ShapeTool.GetFreeShapes``) are
walked depth first; nodes are numbered in that order, so the root is 0.

- An assembly label becomes a node whose children are its components
  (``GetComponents_s``); a component is a reference label with a location
  (``GetLocation_s``) to a prototype (``GetReferredShape_s``).
- A prototype that is a simple shape becomes ONE part, shared by every
  component that refers to it (instancing); a sub-assembly used N times is
  expanded into N node subtrees (the tree OpenCascade's ``RWGltf_CafWriter``
  writes: 28 nodes for the CAx-IF as1 assembly).
- One free shape: it is the root (a simple shape gives a one-node document, as
  ``RWGltf_CafWriter`` writes one node for it). Several free shapes: a root
  assembly node (no name) with one child per free shape.
- Names (``TDataStd_Name``): a node takes its component's name (the instance
  name, ``nut_1``); a part and the ``product`` of an assembly node take the
  prototype's name (the product name, ``nut``). A component without a name of
  its own carries OpenCascade's placeholder ``=>[0:1:1:3]`` (the entry of its
  prototype); such a node takes the product name instead. An empty name is None.
- Colours (``XCAFDoc_ColorTool``, the surface colour ``XCAFDoc_ColorSurf``,
  else the generic ``XCAFDoc_ColorGen``): of a part's prototype -> the part's
  ``color``; of a component -> the node's ``color`` (an instance override); of
  an assembly's prototype -> its node's ``color`` when the component has none;
  of the prototype's sub-shape labels (faces, shells, solids) -> the part's
  ``face_colors``, one per face in ``TopExp.MapShapes`` order (a finer
  sub-shape's colour wins over a coarser one's); a compound part without a
  colour of its own whose solids (else shells) all carry one and the same
  colour has that colour (OpenCascade's STEP writer puts a compound's colour
  on its solids). A part without faces (a
  wireframe) falls back to the curve colour ``XCAFDoc_ColorCurv``.
- Layers (``XCAFDoc_LayerTool.GetLayers``): a part gets its prototype's layers;
  a node its component's first layer (an assembly node: its prototype's first
  layer when the component has none). Layers of faces and edges are not kept.
- The effective colour of an instance (:meth:`XDocument.instances`) follows
  OpenCascade's ``XCAFPrs`` styles: the node's colour, else the part's, else
  the nearest assembly's above it.

A hostile file is refused before OpenCascade's recursive transfer runs (it
overflows the C++ stack on a chain of about 10,000 nested assemblies,
measured on 7.9.3): :func:`check_assembly_graph` reads the parsed STEP
model's ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` graph and refuses cycles, more than
:data:`MAX_DEPTH` levels and more than :data:`MAX_NODES` expanded nodes. The
walk counts nodes as it expands them and stops at :data:`MAX_NODES` too
(IGES has no such graph before the transfer). Production runs the readers in
:func:`service.occ.sandbox.isolated`, which turns a crash into an error.

Writing
-------
:func:`write_xcaf` builds an XCAF document: each part once
(``AddShape(shape, False)``, its name, colour, layers and face colours on
sub-shape labels), assemblies with ``NewShape`` + ``AddComponent`` (instance
names, colours and layers on the component labels), then
``UpdateAssemblies``, and writes it with ``STEPCAFControl_Writer`` or
``IGESCAFControl_Writer``.

- Assembly colours: an assembly component without a colour is written with
  the one it inherits when an instance below shows it, because OpenCascade's
  writer drops an assembly's colour on the way to an instance two or more
  levels below whose part is also placed elsewhere (measured on 7.9.3).
  Instances show the same colours; reading back, a sub-assembly may carry the
  colour it inherited, and a sub-assembly placed below two differently
  coloured parents whose colour shows is written as two products.
- Re-sharing: the reader expands a sub-assembly used N times into N equal
  subtrees; the writer writes one product for all of them and N instances.
  Two assembly nodes share a product when their ``product`` names and their
  children (names, transforms bit for bit, colours, layers and, recursively,
  their contents) are equal; the node's own name, transform, colour and layer
  belong to its instance, not to the product. The product is named
  ``product``, else the name of its first instance.
- STEP has no placement for the top product: a root transform is folded into
  the root's children (or into the shape of a one-node document), so every
  instance keeps its world placement. A one-node document writes its part as
  the single free shape, named like the node, coloured with the node's colour
  else the part's.
- A STEP or IGES placement is rigid. An instance scaled by ``s`` (allowed:
  transforms are rigid or uniformly scaled) is written as a rigid placement
  of a copy of the part's shape scaled by the accumulated ``s``
  (``BRepBuilderAPI_Transform``), so world geometry is kept; translations
  below a scaled assembly are scaled with it.
- What OpenCascade's STEP writer keeps (measured on 7.9.3): colours in every
  schema, AP203 included (it adds ``SHAPE_APPEARANCE_LAYER_MIM``); an
  instance's colour is written as a style of the shapes it colours, so an
  assembly's colour that no instance below shows (each has its own or its
  part's) is not written, while every instance's effective colour is. The
  layers of parts are written (a ``PRESENTATION_LAYER_ASSIGNMENT`` of the
  part's shape), those of components and assemblies are not: a node's layer
  does not survive STEP. A wireframe part (an edge compound) is written as
  one product per edge in AP203, and without its curve colour in AP214 and
  AP242. The tests hold canaries for these.
- ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` ids are numbered 1, 2, ... per file
  (OpenCascade counts them per process, so two exports would differ). An
  instance name without any printable ASCII character ("漢字") is also
  written as its usage's id: OpenCascade's reader ignores such a name and
  reads the id instead (``UsefullLength``). Files from other systems with
  such names read as their usage ids: a limit of OpenCascade's reader. A
  node or part without a name is written with an empty one (OpenCascade
  would write ``Open CASCADE STEP translator 7.9 1``) and reads back as None.
- IGES has no product structure the way STEP has: ``IGESCAFControl_Writer``
  writes every instance's geometry again, in place (no 124 transformation or
  308/408 subfigure entities; for as1: 160 trimmed surfaces in faces mode, 18
  solids in B-rep mode, with 402 groups and 406 names), and OpenCascade's
  IGES reader reads that back as one shape named like the root. The colours
  of parts and instances are on the faces (read back as that part's
  ``face_colors``); instances, transforms and layers are not kept.

Colours are sRGB. ``Quantity_Color`` holds linear RGB in single precision:
colours go in with ``Quantity_TOC_sRGB`` and come out with it, rounded to
:data:`COLOR_DECIMALS` decimals (0.8 comes back as 0.8000000108774858
otherwise). OpenCascade's STEP writer writes a colour within
``Quantity_Color::Epsilon()`` (1e-4 in linear RGB) of black, white, red,
green, blue, yellow, cyan or magenta as that ``DRAUGHTING_PRE_DEFINED_COLOUR``,
so such a colour comes back as the corner itself (up to 1.3e-3 off in sRGB
near 0, a third of an 8-bit step). Names are written as OpenCascade needs them per format: STEP takes
the characters (with the ISO 10303-21 escaping of :mod:`service.occ.text`),
IGES the UTF-8 bytes one per character (its writer keeps only the low byte).
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, NamedTuple

import numpy as np
from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
from OCP.gp import gp_Trsf
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.IGESCAFControl import IGESCAFControl_Reader, IGESCAFControl_Writer
from OCP.IGESData import IGESData_IGESWriter
from OCP.IGESSelect import IGESSelect_WorkLibrary
from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
from OCP.StepAP214 import StepAP214
from OCP.StepBasic import StepBasic_Product
from OCP.STEPCAFControl import STEPCAFControl_Reader, STEPCAFControl_Writer
from OCP.STEPControl import STEPControl_AsIs
from OCP.StepData import StepData_StepModel, StepData_StepWriter
from OCP.StepRepr import StepRepr_NextAssemblyUsageOccurrence
from OCP.TCollection import TCollection_AsciiString, TCollection_ExtendedString, TCollection_HAsciiString
from OCP.TColStd import TColStd_SequenceOfAsciiString
from OCP.TDataStd import TDataStd_Name
from OCP.TDF import TDF_Label, TDF_LabelSequence, TDF_Tool
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_FACE, TopAbs_ShapeEnum
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Shape
from OCP.TopTools import TopTools_IndexedMapOfShape
from OCP.XCAFDoc import XCAFDoc_ColorTool, XCAFDoc_ColorType, XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

from service.model import ModelError
from service.model import similarity as model_similarity
from service.occ.failures import OCC_FAILURES
from service.occ.statics import configured
from service.occ.text import BACKSLASH_STAND_IN, ascii_strings, exact_reals

#: An sRGB colour, each channel in [0, 1].
Color = tuple[float, float, float]

#: Most nodes a document may have once its shared sub-assemblies are expanded. A sub-assembly used
#: twice at each of 20 levels expands to a million instances from a few kilobytes of STEP; real
#: assemblies (a car: some 30,000 instances) stay well below. Each node costs about 1 kB here.
MAX_NODES = 200_000

#: Most levels of nesting below the root. Real product structures are a few tens of levels deep;
#: OpenCascade's transfer recurses per level and overflows the C++ stack on about 10,000.
MAX_DEPTH = 64

#: Decimals a colour channel is rounded to when read: ``Quantity_Color`` stores linear RGB as
#: float32, so an sRGB 0.8 comes back 1.1e-8 off; 6 decimals is far finer than 8-bit channels (1/255).
COLOR_DECIMALS = 6

#: ``write.step.schema`` values (OpenCascade's XSTEP resource: 3 AP203, 4 AP214IS, 5 AP242DIS).
STEP_SCHEMAS = {"AP203": 3, "AP214": 4, "AP242": 5}

#: ``write.step.unit`` / ``write.iges.unit`` values for our unit names.
UNITS = {"mm": "MM", "cm": "CM", "m": "M", "inch": "INCH"}

#: ``write.iges.brep.mode`` values: trimmed faces (144) or B-rep solids (186).
IGES_MODES = {"faces": 0, "brep": 1}

#: File length units (STEP's SI and conversion-based names, IGES's global section) to ours.
_FILE_UNITS = {
    "millimetre": "mm", "millimeter": "mm", "mm": "mm", "centimetre": "cm", "centimeter": "cm", "cm": "cm",
    "metre": "m", "meter": "m", "m": "m", "inch": "inch", "in": "inch", "foot": "ft", "feet": "ft", "ft": "ft",
    "micrometre": "um", "micrometer": "um", "um": "um", "kilometre": "km", "kilometer": "km", "km": "km",
}  # fmt: skip

#: OpenCascade's name for a component that has none: ``=>`` and the entry of its prototype.
_PLACEHOLDER_NAME = re.compile(r"=>\[\d+(?::\d+)*\]")

#: The name OpenCascade's STEP writer gives a product without one (its version, then a counter).
_DEFAULT_PRODUCT_NAME = re.compile(r"Open CASCADE STEP translator \d+(?:\.\d+)* \d+(?:\.\d+)*")

#: Sub-shape kinds whose colour colours faces, coarse to fine (a finer one's colour wins).
_FACE_CARRIERS = (
    TopAbs_ShapeEnum.TopAbs_COMPOUND,
    TopAbs_ShapeEnum.TopAbs_COMPSOLID,
    TopAbs_ShapeEnum.TopAbs_SOLID,
    TopAbs_ShapeEnum.TopAbs_SHELL,
    TopAbs_ShapeEnum.TopAbs_FACE,
)

_SURFACE_KINDS = (XCAFDoc_ColorType.XCAFDoc_ColorSurf, XCAFDoc_ColorType.XCAFDoc_ColorGen)
_IDENTITY = np.eye(4)
_IDENTITY.setflags(write=False)


class XcafError(ValueError):
    """A file, a document or an option the XCAF layer refuses.

    ``message`` says what, ``field`` names where: ``"file"`` (the input bytes),
    ``"document"`` (an :class:`XDocument` given to the writer), ``"format"``,
    or an option name (``"schema"``, ``"unit"``, ``"iges_mode"``). The
    signature is the one :func:`service.occ.sandbox.isolated` re-raises.
    """

    def __init__(self, message: str, field: str | None = "file") -> None:
        super().__init__(message)
        self.message = message
        self.field = field


# -- transforms and colours ---------------------------------------------------------------------


def matrix_of(trsf: gp_Trsf) -> np.ndarray:
    """The (4, 4) float64 matrix of ``trsf`` (its scale factor included), read-only."""
    matrix = np.eye(4)
    for row in range(3):
        for col in range(4):
            matrix[row, col] = trsf.Value(row + 1, col + 1)
    matrix.setflags(write=False)
    return matrix


def similarity(matrix: np.ndarray, where: str = "transform") -> tuple[float, np.ndarray, np.ndarray]:
    """Split a rigid or uniformly scaled transform into ``(scale, rotation, translation)``.

    :func:`service.model.similarity` (the one placement check), its refusal raised as an
    :class:`XcafError` on ``"document"`` naming ``where``.
    """
    try:
        return model_similarity(matrix, where)
    except ModelError as exc:
        raise XcafError(exc.message, "document") from None


def rigid_trsf(rotation: np.ndarray, translation: np.ndarray) -> gp_Trsf:
    """A ``gp_Trsf`` of a rotation (3, 3) and a translation (3,) (OpenCascade re-orthogonalizes it)."""
    trsf = gp_Trsf()
    r, t = rotation, translation
    trsf.SetValues(float(r[0, 0]), float(r[0, 1]), float(r[0, 2]), float(t[0]),
                   float(r[1, 0]), float(r[1, 1]), float(r[1, 2]), float(t[1]),
                   float(r[2, 0]), float(r[2, 1]), float(r[2, 2]), float(t[2]))
    return trsf


def similarity_trsf(scale: float, rotation: np.ndarray, translation: np.ndarray) -> gp_Trsf:
    """The ``gp_Trsf`` of ``x -> scale * rotation @ x + translation``."""
    trsf = rigid_trsf(rotation, translation)
    if scale != 1.0:
        trsf.SetScaleFactor(scale)
    return trsf


def scaled_shape(shape: TopoDS_Shape, scale: float) -> TopoDS_Shape:
    """A copy of ``shape`` scaled by ``scale`` about the origin (its geometry transformed)."""
    trsf = gp_Trsf()
    trsf.SetScaleFactor(scale)
    # copy=True: the geometry itself is transformed (BRepTools_TrsfModification), never a located shape.
    return BRepBuilderAPI_Transform(shape, trsf, True).Shape()


def _quantity(color: Color) -> Quantity_Color:
    r, g, b = (float(c) for c in color)
    return Quantity_Color(r, g, b, Quantity_TypeOfColor.Quantity_TOC_sRGB)


def _srgb(color: Quantity_Color) -> Color:
    r, g, b = color.Values(Quantity_TypeOfColor.Quantity_TOC_sRGB)
    return (round(float(r), COLOR_DECIMALS), round(float(g), COLOR_DECIMALS), round(float(b), COLOR_DECIMALS))


def _check_color(value: Any, where: str) -> Color | None:
    if value is None:
        return None
    try:
        rgb = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise XcafError(f"{where} must be three numbers in [0, 1], got {value!r}", "document") from None
    if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
        raise XcafError(f"{where} must be three numbers in [0, 1], got {value!r}", "document")
    return (rgb[0], rgb[1], rgb[2])


# -- the neutral document -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class XNode:
    """One node of the tree: an assembly (``children``) or an instance of one part (``part``).

    Attributes
    ----------
    name : str or None
        The instance name (``nut_1``); the root's is the top product's name.
    transform : (4, 4) float64, read-only
        Placement relative to the parent (rigid or uniformly scaled; checked by the writer).
    color : sRGB triple or None
        The instance's colour, which overrides its part's.
    layer : str or None
    children : tuple of int
        Indices of the child nodes of an assembly (in file order).
    part : int or None
        Index of the part an instance places; None for an assembly.
    product : str or None
        An assembly's product name (``rod-assembly``); the writer names the
        shared product after it. None for instances (their part has the name).
    """

    name: str | None
    transform: np.ndarray = field(default_factory=lambda: _IDENTITY)
    color: Color | None = None
    layer: str | None = None
    children: tuple[int, ...] = ()
    part: int | None = None
    product: str | None = None

    def __post_init__(self) -> None:
        matrix = np.asarray(self.transform, dtype=np.float64)
        if matrix.shape != (4, 4):
            raise XcafError(f"a node's transform must be 4 x 4, got shape {matrix.shape}", "document")
        if not np.all(np.isfinite(matrix)) or not np.array_equal(matrix[3], [0.0, 0.0, 0.0, 1.0]):
            raise XcafError("a node's transform must be finite with the last row [0, 0, 0, 1]", "document")
        if matrix is not self.transform or matrix.flags.writeable:
            matrix = matrix.copy()
            matrix.setflags(write=False)
        object.__setattr__(self, "transform", matrix)
        object.__setattr__(self, "color", _check_color(self.color, "a node's color"))
        object.__setattr__(self, "children", tuple(int(c) for c in self.children))
        if self.part is not None:
            object.__setattr__(self, "part", int(self.part))
            if self.children:
                raise XcafError("a node is an assembly (children) or an instance (part), never both", "document")

    @property
    def is_assembly(self) -> bool:
        """True for an assembly node (it has no part)."""
        return self.part is None

    @classmethod
    def _unchecked(cls, name: str | None, transform: np.ndarray, color: Color | None, layer: str | None,
                   children: tuple[int, ...], part: int | None, product: str | None) -> XNode:
        """A node from values already valid (the reader's: a read-only matrix, rounded colours)."""
        node = object.__new__(cls)
        for key, value in (("name", name), ("transform", transform), ("color", color), ("layer", layer),
                           ("children", children), ("part", part), ("product", product)):
            object.__setattr__(node, key, value)
        return node


@dataclass(frozen=True, eq=False)
class XPart:
    """A part: one OpenCascade shape (millimetres), stored once however often it is placed.

    Attributes
    ----------
    name : str or None
        The product name (``nut``).
    shape : TopoDS_Shape
    color : sRGB triple or None
    face_colors : tuple of (sRGB triple or None)
        One per face of ``shape`` in ``TopExp.MapShapes`` order, None where a
        face has no colour of its own; empty when no face has one.
    layers : tuple of str
    """

    name: str | None
    shape: TopoDS_Shape
    color: Color | None = None
    face_colors: tuple[Color | None, ...] = ()
    layers: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.shape, TopoDS_Shape):
            raise XcafError(f"a part's shape must be a TopoDS_Shape, got {type(self.shape).__name__}", "document")
        object.__setattr__(self, "color", _check_color(self.color, "a part's color"))
        object.__setattr__(self, "face_colors",
                           tuple(_check_color(c, f"face_colors[{i}]") for i, c in enumerate(self.face_colors)))
        object.__setattr__(self, "layers", tuple(str(layer) for layer in self.layers))


@dataclass(frozen=True)
class XInstance:
    """One placed part (see :meth:`XDocument.instances`).

    Attributes
    ----------
    path : tuple of int
        Node indices from the root to the instance node.
    part : int
    transform : (4, 4) float64
        World placement (the product of the local transforms along ``path``).
    color : sRGB triple or None
        The effective colour (OpenCascade's ``XCAFPrs`` rule: node, else part, else nearest assembly).
    """

    path: tuple[int, ...]
    part: int
    transform: np.ndarray = field(compare=False)
    color: Color | None


@dataclass(frozen=True, eq=False)
class XDocument:
    """A CAD document: a tree of :class:`XNode` over :class:`XPart`, validated once.

    Attributes
    ----------
    nodes : tuple of XNode
    parts : tuple of XPart
    root : int
        Index of the root node (0 for what :func:`read_xcaf` gives).
    unit : str or None
        The length unit the file declared (``"mm"``, ``"inch"``, ...); lengths here are mm.
    schema : str or None
        The STEP schema the file declared (``"AP203"``, ``"AP214"``, ``"AP242"`` or its own identifier).

    Raises
    ------
    XcafError
        Unless the nodes form one tree from ``root`` (each other node has
        exactly one parent, no cycle, all reachable), every index exists,
        every part is placed at least once, and the counts and depth are
        within :data:`MAX_NODES` and :data:`MAX_DEPTH`.
    """

    nodes: tuple[XNode, ...]
    parts: tuple[XPart, ...]
    root: int = 0
    unit: str | None = None
    schema: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "parts", tuple(self.parts))
        count = len(self.nodes)
        if count == 0:
            raise XcafError("a document needs at least one node", "document")
        if count > MAX_NODES:
            raise XcafError(f"a document has at most {MAX_NODES:,} nodes, got {count:,}", "document")
        if not 0 <= self.root < count:
            raise XcafError(f"root {self.root} is not a node index (0..{count - 1})", "document")
        parents = [-1] * count
        used = [False] * len(self.parts)
        for index, node in enumerate(self.nodes):
            if not isinstance(node, XNode):
                raise XcafError(f"nodes[{index}] is not an XNode", "document")
            if node.part is not None:
                if not 0 <= node.part < len(self.parts):
                    raise XcafError(f"nodes[{index}] refers to part {node.part}, which does not exist", "document")
                used[node.part] = True
            for child in node.children:
                if not 0 <= child < count:
                    raise XcafError(f"nodes[{index}] has child {child}, which does not exist", "document")
                if child == self.root or parents[child] != -1:
                    raise XcafError(f"node {child} has more than one parent (the nodes must form a tree)", "document")
                parents[child] = index
        for index, part in enumerate(self.parts):
            if not isinstance(part, XPart):
                raise XcafError(f"parts[{index}] is not an XPart", "document")
            if not used[index]:
                raise XcafError(f"part {index} is not placed by any node", "document")
        reached = 0
        stack = [(self.root, 0)]
        while stack:
            index, depth = stack.pop()
            reached += 1
            if depth > MAX_DEPTH:
                raise XcafError(f"the tree is more than {MAX_DEPTH} levels deep", "document")
            stack.extend((child, depth + 1) for child in self.nodes[index].children)
        if reached != count:
            raise XcafError(f"{count - reached} node(s) are not reachable from the root (a cycle or a detached "
                            "subtree)", "document")

    def instances(self) -> Iterator[XInstance]:
        """Every placed part, depth first from the root, with its world transform and effective colour."""
        stack: list[tuple[int, tuple[int, ...], np.ndarray, Color | None]] = [
            (self.root, (self.root,), self.nodes[self.root].transform, None)]
        while stack:
            index, path, world, inherited = stack.pop()
            node = self.nodes[index]
            if node.part is not None:
                part = self.parts[node.part]
                color = node.color or part.color or inherited
                yield XInstance(path, node.part, world, color)
                continue
            color = node.color or inherited
            for child in reversed(node.children):
                stack.append((child, (*path, child), world @ self.nodes[child].transform, color))


# -- reading ------------------------------------------------------------------------------------


def read_xcaf(data: bytes, fmt: str) -> XDocument:
    """Read STEP or IGES ``data`` into an :class:`XDocument` through an XCAF document.

    Parameters
    ----------
    data : bytes
        The file's bytes (hostile: run this in :func:`service.occ.sandbox.isolated`).
    fmt : {"step", "iges"}

    Raises
    ------
    XcafError
        The file is empty, unreadable, holds no shape, or its assembly
        structure is cyclic, too deep or too large.
    """
    if fmt == "step":
        document, unit, schema = _read_step(data)
    elif fmt == "iges":
        document, unit = _read_iges(data)
        schema = None
    else:
        raise XcafError(f"unknown XCAF format {fmt!r}; expected 'step' or 'iges'", "format")
    return _Walk(document).document(unit, schema)


def new_document() -> TDocStd_Document:
    """An empty XCAF document (its shape, colour and layer tools are made on first use)."""
    return TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))


def _reader(cls: Any) -> Any:
    """A ``STEPCAFControl_Reader`` or ``IGESCAFControl_Reader`` with colour, name and layer modes."""
    reader = cls()
    reader.SetColorMode(True)
    reader.SetNameMode(True)
    reader.SetLayerMode(True)
    return reader


def _transfer(reader: Any, what: str) -> TDocStd_Document:
    """The XCAF document of a reader that has parsed its file."""
    if reader.NbRootsForTransfer() == 0:
        raise XcafError(f"the {what} file contains no shape")
    document = new_document()
    try:
        ok = reader.Transfer(document)
    except OCC_FAILURES as exc:
        raise XcafError(f"OpenCascade could not translate the {what} file: {exc}") from None
    if not ok:
        raise XcafError(f"OpenCascade could not translate the {what} file")
    return document


def _read_step(data: bytes) -> tuple[TDocStd_Document, str | None, str | None]:
    if not data or data.isspace():
        raise XcafError("the file is empty")
    reader = _reader(STEPCAFControl_Reader)
    try:
        status = reader.ReadStream("file.step", io.BytesIO(data))
    except OCC_FAILURES as exc:
        raise XcafError(f"not a readable STEP file: {exc}") from None
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise XcafError("not a readable STEP file: the STEP parser stopped on a syntax error (truncated or "
                        "malformed file)")
    model = reader.ChangeReader().StepModel()
    check_assembly_graph(model)
    document = _transfer(reader, "STEP")
    lengths, angles, solid_angles = (TColStd_SequenceOfAsciiString() for _ in range(3))
    reader.ChangeReader().FileUnits(lengths, angles, solid_angles)
    unit = _unit_name(lengths.Value(1).ToCString()) if lengths.Length() else None
    header = APIHeaderSection_MakeHeader(model)
    schema = _schema_name(header.SchemaIdentifiersValue(1).ToCString()) if header.NbSchemaIdentifiers() else None
    return document, unit, schema


def _read_iges(data: bytes) -> tuple[TDocStd_Document, str | None]:
    if not data or data.isspace():
        raise XcafError("the file is empty")
    reader = _reader(IGESCAFControl_Reader)
    # OpenCascade's IGES reader has no working stream input (ReadStream fails): a private temporary file.
    with tempfile.TemporaryDirectory(prefix="knotwork-xcaf-") as directory:
        path = os.path.join(directory, "input.igs")
        with open(path, "wb") as handle:
            handle.write(data)
        try:
            status = reader.ReadFile(path)
        except OCC_FAILURES as exc:
            raise XcafError(f"not a readable IGES file: {exc}") from None
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise XcafError("not a readable IGES file (truncated or malformed)")
    document = _transfer(reader, "IGES")
    unit_name = reader.IGESModel().GlobalSection().UnitName()
    unit = _unit_name(unit_name.ToCString()) if unit_name is not None else None
    return document, unit


def check_assembly_graph(model: StepData_StepModel) -> None:
    """Refuse a parsed STEP model whose product structure is cyclic, too deep or too large.

    The graph is the file's ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` entities
    (parent product definition -> child), read from OpenCascade's parsed
    model before its recursive transfer runs. Product definitions are told
    apart by their Python wrappers: pybind11 hands out the same wrapper for the
    same C++ object while one is alive, and every wrapper is kept alive here
    (``StepData_StepModel.Number`` returns 0 for these handles on OCP 7.9.3).

    Raises
    ------
    XcafError
        A cycle (an assembly that contains itself), more than
        :data:`MAX_DEPTH` levels, or more than :data:`MAX_NODES` nodes once
        shared sub-assemblies are expanded.
    """
    entities = model.Entities()
    entities.SelectType(StepRepr_NextAssemblyUsageOccurrence.get_type_descriptor_s(), True)
    alive: list[Any] = []
    children: dict[int, list[int]] = {}
    used: set[int] = set()
    while entities.More():
        usage = entities.Value()
        parent, child = usage.RelatingProductDefinition(), usage.RelatedProductDefinition()
        entities.Next()
        if parent is None or child is None:
            continue
        alive += (parent, child)
        children.setdefault(id(parent), []).append(id(child))
        children.setdefault(id(child), [])
        used.add(id(child))
    if not children:
        return
    # Iterative depth-first search: colours find cycles; post-order gives depth and expanded size.
    depth: dict[int, int] = {}
    size: dict[int, int] = {}
    on_path: set[int] = set()
    roots = [node for node in children if node not in used] or [next(iter(children))]
    for root in roots:
        stack: list[tuple[int, int]] = [(root, 0)]
        while stack:
            node, position = stack.pop()
            if position == 0:
                if node in depth:
                    continue
                on_path.add(node)
            kids = children[node]
            if position < len(kids):
                stack.append((node, position + 1))
                kid = kids[position]
                if kid in on_path:
                    raise XcafError("the STEP file's assembly contains itself (a cycle in its "
                                    "NEXT_ASSEMBLY_USAGE_OCCURRENCE structure)")
                if kid not in depth:
                    if len(on_path) > MAX_DEPTH:
                        raise XcafError(f"the STEP file's assemblies are nested more than {MAX_DEPTH} levels deep")
                    stack.append((kid, 0))
                continue
            on_path.discard(node)
            depth[node] = 1 + max((depth[k] for k in kids), default=-1)
            size[node] = 1 + sum(size[k] for k in kids)
            if depth[node] > MAX_DEPTH:
                raise XcafError(f"the STEP file's assemblies are nested more than {MAX_DEPTH} levels deep")
            if size[node] > MAX_NODES:
                raise XcafError(f"the STEP file's assembly expands to more than {MAX_NODES:,} nodes")
    if len(depth) < len(children):
        raise XcafError("the STEP file's assembly contains itself (a cycle in its NEXT_ASSEMBLY_USAGE_OCCURRENCE "
                        "structure)")
    if sum(size[root] for root in roots) > MAX_NODES:
        raise XcafError(f"the STEP file's assembly expands to more than {MAX_NODES:,} nodes")


class _Component(NamedTuple):
    """What one component label holds: its own name (None: unnamed or a placeholder), colour, layer, placement."""

    name: str | None
    color: Color | None
    layer: str | None
    transform: np.ndarray
    referred: TDF_Label
    entry: str


class _Prototype(NamedTuple):
    """What one prototype label holds (read once, however often it is placed)."""

    label: TDF_Label
    product: str | None
    color: Color | None
    layer: str | None
    assembly: bool
    components: tuple[_Component, ...]


class _Walk:
    """The walk of one XCAF document's free shapes into nodes and parts (see the module notes).

    Each label is read once (a sub-assembly used N times is expanded N times
    from the same record), so the walk costs a few microseconds per node.
    """

    def __init__(self, document: TDocStd_Document) -> None:
        main = document.Main()
        self.shapes = XCAFDoc_DocumentTool.ShapeTool_s(main)
        self.layer_tool = XCAFDoc_DocumentTool.LayerTool_s(main)
        self.nodes: list[XNode | None] = []
        self.parts: list[XPart] = []
        self.part_of: dict[str, int] = {}
        self.prototypes: dict[str, _Prototype] = {}

    def document(self, unit: str | None, schema: str | None) -> XDocument:
        free = TDF_LabelSequence()
        self.shapes.GetFreeShapes(free)
        labels = [free.Value(i) for i in range(1, free.Length() + 1)]
        labels = [label for label in labels if not XCAFDoc_ShapeTool.GetShape_s(label).IsNull()]
        if not labels:
            raise XcafError("the file contains no shape")
        if len(labels) == 1:
            self._free(labels[0], 0)
        else:
            self.nodes.append(None)
            self.nodes[0] = XNode(None, children=tuple(self._free(label, 1) for label in labels))
        nodes = tuple(node for node in self.nodes if node is not None)
        assert len(nodes) == len(self.nodes), "every node visited is filled in"
        return XDocument(nodes, tuple(self.parts), 0, unit, schema)

    def _free(self, label: TDF_Label, depth: int) -> int:
        entry = _entry(label)
        prototype = self._prototype(label, entry)
        return self._visit(prototype, entry, prototype.product, None, None, _IDENTITY, depth, frozenset())

    def _prototype(self, label: TDF_Label, entry: str) -> _Prototype:
        found = self.prototypes.get(entry)
        if found is not None:
            return found
        assembly = bool(XCAFDoc_ShapeTool.IsAssembly_s(label))
        components = []
        if assembly:
            sequence = TDF_LabelSequence()
            XCAFDoc_ShapeTool.GetComponents_s(label, sequence, False)
            for i in range(1, sequence.Length() + 1):
                component = sequence.Value(i)
                referred = TDF_Label()
                if not XCAFDoc_ShapeTool.GetReferredShape_s(component, referred):
                    continue  # a component without a prototype places nothing
                own = _name(component)
                components.append(_Component(
                    None if own is None or _PLACEHOLDER_NAME.fullmatch(own) else own, _color(component),
                    self._first_layer(component),
                    matrix_of(XCAFDoc_ShapeTool.GetLocation_s(component).Transformation()), referred,
                    _entry(referred)))
        found = _Prototype(label, _name(label), _color(label), self._first_layer(label), assembly, tuple(components))
        self.prototypes[entry] = found
        return found

    def _visit(self, prototype: _Prototype, entry: str, name: str | None, color: Color | None, layer: str | None,
               transform: np.ndarray, depth: int, ancestry: frozenset[str]) -> int:
        """Add the node placing ``prototype`` (with its instance's name, colour, layer); its index."""
        if len(self.nodes) >= MAX_NODES:
            raise XcafError(f"the file's assembly expands to more than {MAX_NODES:,} nodes")
        if depth > MAX_DEPTH:
            raise XcafError(f"the file's assemblies are nested more than {MAX_DEPTH} levels deep")
        if entry in ancestry:
            raise XcafError("the file's assembly contains itself (a cycle)")
        index = len(self.nodes)
        self.nodes.append(None)
        if prototype.assembly:
            inner = ancestry | {entry}
            children = []
            for component in prototype.components:
                child = self._prototype(component.referred, component.entry)
                children.append(self._visit(child, component.entry, component.name or child.product, component.color,
                                            component.layer, component.transform, depth + 1, inner))
            self.nodes[index] = XNode._unchecked(name, transform, color or prototype.color, layer or prototype.layer,
                                                 tuple(children), None, prototype.product)
        else:
            self.nodes[index] = XNode._unchecked(name, transform, color, layer, (), self._part(prototype, entry), None)
        return index

    def _part(self, prototype: _Prototype, entry: str) -> int:
        found = self.part_of.get(entry)
        if found is not None:
            return found
        shape = XCAFDoc_ShapeTool.GetShape_s(prototype.label)
        color = prototype.color
        if color is None and not TopExp_Explorer(shape, TopAbs_FACE).More():
            color = _color(prototype.label, (XCAFDoc_ColorType.XCAFDoc_ColorCurv,))
        if color is None:
            color = _common_body_color(prototype.label, shape)
        part = XPart(prototype.product, shape, color, _face_colors(prototype.label, shape),
                     self._layers(prototype.label))
        self.parts.append(part)
        self.part_of[entry] = len(self.parts) - 1
        return len(self.parts) - 1

    def _layers(self, label: TDF_Label) -> tuple[str, ...]:
        found = self.layer_tool.GetLayers(label)
        return tuple(str(found.Value(i).ToExtString()) for i in range(1, found.Length() + 1))

    def _first_layer(self, label: TDF_Label) -> str | None:
        layers = self._layers(label)
        return layers[0] if layers else None


def _entry(label: TDF_Label) -> str:
    text = TCollection_AsciiString()
    TDF_Tool.Entry_s(label, text)
    return str(text.ToCString())


def _name(label: TDF_Label) -> str | None:
    """The ``TDataStd_Name`` of ``label``, None when it has none or it is empty."""
    guid = TDataStd_Name.GetID_s()
    # FindAttribute on a label WITHOUT the attribute crashes the process on OCP 7.9.3 (SIGSEGV,
    # measured): ask IsAttribute first.
    if not label.IsAttribute(guid):
        return None
    attribute = TDataStd_Name()
    if not label.FindAttribute(guid, attribute):
        return None
    text = str(attribute.Get().ToExtString())
    return text or None


def _color(label: TDF_Label, kinds: Sequence[XCAFDoc_ColorType] = _SURFACE_KINDS) -> Color | None:
    found = Quantity_Color()
    for kind in kinds:
        if XCAFDoc_ColorTool.GetColor_s(label, kind, found):
            return _srgb(found)
    return None


def _common_body_color(prototype: TDF_Label, shape: TopoDS_Shape) -> Color | None:
    """The one colour every solid (else every shell) of a compound part carries on its sub-shape label.

    OpenCascade's STEP writer puts a compound part's colour on each of its
    solids (a compound has no representation item to style), so it reads back
    as sub-shape colours: when they cover every solid (or shell) and agree,
    that is the part's colour.
    """
    if shape.ShapeType() not in (TopAbs_ShapeEnum.TopAbs_COMPOUND, TopAbs_ShapeEnum.TopAbs_COMPSOLID):
        return None
    subs = TDF_LabelSequence()
    XCAFDoc_ShapeTool.GetSubShapes_s(prototype, subs)
    for kind in (TopAbs_ShapeEnum.TopAbs_SOLID, TopAbs_ShapeEnum.TopAbs_SHELL):
        bodies = TopTools_IndexedMapOfShape()
        TopExp.MapShapes_s(shape, kind, bodies)
        if bodies.Size() == 0:
            continue
        found: dict[int, Color] = {}
        for i in range(1, subs.Length() + 1):
            sub_shape = XCAFDoc_ShapeTool.GetShape_s(subs.Value(i))
            if sub_shape.IsNull() or sub_shape.ShapeType() != kind:
                continue
            color = _color(subs.Value(i))
            index = bodies.FindIndex(sub_shape)
            if color is not None and index:
                found[index] = color
        if len(found) == bodies.Size() and len(set(found.values())) == 1:
            return next(iter(found.values()))
        return None
    return None


def _face_colors(prototype: TDF_Label, shape: TopoDS_Shape) -> tuple[Color | None, ...]:
    """Colours of ``shape``'s faces from the sub-shape labels of ``prototype`` (empty when none has one)."""
    subs = TDF_LabelSequence()
    XCAFDoc_ShapeTool.GetSubShapes_s(prototype, subs)
    coloured = []
    for i in range(1, subs.Length() + 1):
        sub = subs.Value(i)
        color = _color(sub)
        if color is None:
            continue
        sub_shape = XCAFDoc_ShapeTool.GetShape_s(sub)
        if sub_shape.IsNull() or sub_shape.ShapeType() not in _FACE_CARRIERS:
            continue
        coloured.append((_FACE_CARRIERS.index(sub_shape.ShapeType()), i, sub_shape, color))
    if not coloured:
        return ()
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    colors: list[Color | None] = [None] * faces.Size()
    for _, _, sub_shape, color in sorted(coloured, key=lambda item: item[:2]):
        own = TopTools_IndexedMapOfShape()
        TopExp.MapShapes_s(sub_shape, TopAbs_FACE, own)
        for k in range(1, own.Size() + 1):
            index = faces.FindIndex(own.FindKey(k))
            if index:
                colors[index - 1] = color
    return tuple(colors) if any(c is not None for c in colors) else ()


def _unit_name(unit: str | None) -> str | None:
    if unit is None or not unit.strip():
        return None
    return _FILE_UNITS.get(unit.strip().lower(), unit.strip())


def _schema_name(identifier: str) -> str:
    """``AP203`` / ``AP214`` / ``AP242`` for a FILE_SCHEMA identifier (the identifier itself when unknown).

    AP203 is ``CONFIG_CONTROL_DESIGN`` (edition 1) or
    ``CONFIGURATION_CONTROL_3D_DESIGN_ED2_MIM_LF`` (edition 2, ISO 10303-403).
    """
    upper = identifier.strip().upper()
    if upper.startswith(("CONFIG_CONTROL_DESIGN", "CONFIGURATION_CONTROL_3D_DESIGN")) or "AP203" in upper:
        return "AP203"
    if upper.startswith("AUTOMOTIVE_DESIGN") or "AP214" in upper:
        return "AP214"
    if "AP242" in upper:
        return "AP242"
    return identifier.strip()


# -- writing ------------------------------------------------------------------------------------


def write_xcaf(
    document: XDocument,
    fmt: str,
    schema: str = "AP214",
    unit: str = "mm",
    timestamp: str | None = None,
    iges_mode: str = "faces",
) -> bytes:
    """STEP or IGES text of ``document``, its products, instances, names, colours and layers.

    Parameters
    ----------
    document : XDocument
    fmt : {"step", "iges"}
    schema : {"AP203", "AP214", "AP242"}
        STEP schema (ignored for IGES).
    unit : {"mm", "cm", "m", "inch"}
        Length unit of the file; OpenCascade converts from millimetres.
    timestamp : str or None
        ISO 8601 time written in the header (STEP's FILE_NAME, IGES's global
        section dates), so two exports give identical bytes; None: now.
    iges_mode : {"faces", "brep"}
        IGES: trimmed faces (entity 144) or B-rep solids (186).

    Raises
    ------
    XcafError
        An unknown option, a transform that is not a similarity, face
        colours that do not match a part's faces, or OpenCascade failing.
    """
    if fmt not in ("step", "iges"):
        raise XcafError(f"unknown XCAF format {fmt!r}; expected 'step' or 'iges'", "format")
    if schema not in STEP_SCHEMAS:
        raise XcafError(f"unknown STEP schema {schema!r}; expected one of {', '.join(STEP_SCHEMAS)}", "schema")
    if unit not in UNITS:
        raise XcafError(f"unknown unit {unit!r}; expected one of {', '.join(UNITS)}", "unit")
    if iges_mode not in IGES_MODES:
        raise XcafError(f"unknown IGES mode {iges_mode!r}; expected one of {', '.join(IGES_MODES)}", "iges_mode")
    if timestamp is not None:
        try:
            datetime.fromisoformat(timestamp)
        except (TypeError, ValueError):
            raise XcafError(f"timestamp must be ISO 8601, got {timestamp!r}", "timestamp") from None
    built = _Build(document, utf8_bytes=fmt == "iges")
    if fmt == "step":
        return _write_step(built.document, built.title, schema, unit, timestamp)
    return _write_iges(built.document, built.title, iges_mode, unit, timestamp)


class _Build:
    """An XCAF document made from an :class:`XDocument` (see the module notes on writing)."""

    def __init__(self, source: XDocument, utf8_bytes: bool) -> None:
        self.source = source
        self.utf8_bytes = utf8_bytes
        self.document = new_document()
        main = self.document.Main()
        self.shapes = XCAFDoc_DocumentTool.ShapeTool_s(main)
        self.colors = XCAFDoc_DocumentTool.ColorTool_s(main)
        self.layer_tool = XCAFDoc_DocumentTool.LayerTool_s(main)
        self.part_labels: dict[tuple[int, float], TDF_Label] = {}
        self.products: dict[int, TDF_Label] = {}
        self.keys: dict[tuple[int, float, Color | None], int] = {}
        self.interned: dict[tuple[Any, ...], int] = {}
        self.splits: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}
        self.inherits: dict[int, bool] = {}
        root = source.nodes[source.root]
        self.title = root.name or (source.parts[root.part].name if root.part is not None else root.product) or ""
        if root.part is not None:
            self._single(root)
        else:
            self._assembly(source.root, 1.0, None, outer=root.transform)
        self.shapes.UpdateAssemblies()

    def _split(self, index: int) -> tuple[float, np.ndarray, np.ndarray]:
        found = self.splits.get(index)
        if found is None:
            found = similarity(self.source.nodes[index].transform, f"the transform of node {index}")
            self.splits[index] = found
        return found

    def _single(self, root: XNode) -> None:
        """A one-node document: its part is the single free shape, moved to the root's placement.

        The placement is applied to a copy of the geometry: a located free shape would be written
        as an assembly of one component.
        """
        assert root.part is not None
        part = self.source.parts[root.part]
        shape = part.shape
        if not np.array_equal(root.transform, _IDENTITY):
            trsf = similarity_trsf(*similarity(root.transform, "the root's transform"))
            shape = BRepBuilderAPI_Transform(shape, trsf, True).Shape()
        label = self._add_part(part, shape, root.part, root.name)
        if root.color is not None:
            self.colors.SetColor(label, _quantity(root.color), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
        if root.layer is not None:
            self.layer_tool.SetLayer(label, TCollection_ExtendedString(root.layer))

    def _part_label(self, index: int, scale: float) -> TDF_Label:
        found = self.part_labels.get((index, scale))
        if found is None:
            part = self.source.parts[index]
            shape = part.shape if scale == 1.0 else scaled_shape(part.shape, scale)
            found = self._add_part(part, shape, index, None)
            self.part_labels[(index, scale)] = found
        return found

    def _add_part(self, part: XPart, shape: TopoDS_Shape, index: int, name: str | None) -> TDF_Label:
        label = self.shapes.AddShape(shape, False)
        self._set_name(label, name or part.name)
        if part.color is not None:
            self.colors.SetColor(label, _quantity(part.color), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
        for layer in part.layers:
            self.layer_tool.SetLayer(label, TCollection_ExtendedString(layer))
        if part.face_colors:
            faces = TopTools_IndexedMapOfShape()
            TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
            if faces.Size() != len(part.face_colors):
                raise XcafError(f"part {index} has {len(part.face_colors)} face colours for {faces.Size()} faces",
                                "document")
            for k, color in enumerate(part.face_colors, start=1):
                if color is None:
                    continue
                sub = self.shapes.AddSubShape(label, faces.FindKey(k))
                if not sub.IsNull():
                    self.colors.SetColor(sub, _quantity(color), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
        return label

    def _written_color(self, child: int, here: Color | None) -> Color | None:
        """The colour a child's component gets: its own; an assembly without one may get its parent's.

        OpenCascade's STEP writer drops an assembly's colour on the way to an
        instance two or more levels below when that instance's part is placed
        elsewhere too (measured on 7.9.3); one level down it is kept. So an
        assembly component without a colour carries the one it inherits when
        some instance below shows it (OpenCascade's ``XCAFPrs`` rule: an
        instance without a colour of its own or of its part shows the nearest
        assembly's), never a leaf (a part's own colour beats an inherited one).
        Where no instance shows it, nothing is added, so equal sub-assemblies
        below differently coloured parents still share one product.
        """
        item = self.source.nodes[child]
        if item.part is not None or item.color is not None or not self._shows_inherited(child):
            return item.color
        return here

    def _shows_inherited(self, index: int) -> bool:
        """Whether an instance at or below node ``index`` shows a colour inherited from above it."""
        found = self.inherits.get(index)
        if found is None:
            node = self.source.nodes[index]
            if node.color is not None:
                found = False
            elif node.part is not None:
                found = self.source.parts[node.part].color is None
            else:
                found = any(self._shows_inherited(child) for child in node.children)
            self.inherits[index] = found
        return found

    def _key(self, index: int, scale: float, inherited: Color | None) -> int:
        """An id shared by the nodes whose products are equal (hash-consing, bottom up)."""
        found = self.keys.get((index, scale, inherited))
        if found is not None:
            return found
        node = self.source.nodes[index]
        if node.part is not None:
            key: tuple[Any, ...] = ("part", node.part, scale)
        else:
            here = node.color or inherited
            children = []
            for child in node.children:
                item = self.source.nodes[child]
                children.append((item.name, item.transform.tobytes(), self._written_color(child, here), item.layer,
                                 self._key(child, scale * self._split(child)[0], here)))
            key = ("assembly", node.product, scale, tuple(children))
        found = self.interned.setdefault(key, len(self.interned))
        self.keys[(index, scale, inherited)] = found
        return found

    def _assembly(self, index: int, scale: float, inherited: Color | None, outer: np.ndarray | None = None
                  ) -> TDF_Label:
        """The product of assembly node ``index`` under accumulated ``scale``, made once per key.

        ``inherited`` is the colour it gets from above; ``outer`` (the root
        only) is folded into the children's placements.
        """
        key = None
        if outer is None:
            key = self._key(index, scale, inherited)
            if key in self.products:
                return self.products[key]
        node = self.source.nodes[index]
        here = node.color or inherited
        label = self.shapes.NewShape()
        self._set_name(label, node.product or node.name)
        if outer is not None:  # the root: its own colour and layer have no component to sit on
            if node.color is not None:
                self.colors.SetColor(label, _quantity(node.color), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
            if node.layer is not None:
                self.layer_tool.SetLayer(label, TCollection_ExtendedString(node.layer))
        for child in node.children:
            item = self.source.nodes[child]
            if outer is None:
                child_scale, rotation, translation = self._split(child)
            else:
                child_scale, rotation, translation = similarity(outer @ item.transform,
                                                                f"the transform of node {child} in the root")
            inner = scale * child_scale
            if item.part is not None:
                target = self._part_label(item.part, inner)
            else:
                target = self._assembly(child, inner, here)
            placement = TopLoc_Location(rigid_trsf(rotation, scale * translation))
            component = self.shapes.AddComponent(label, target, placement)
            self._set_name(component, item.name)
            color = self._written_color(child, here)
            if color is not None:
                self.colors.SetColor(component, _quantity(color), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
            if item.layer is not None:
                self.layer_tool.SetLayer(component, TCollection_ExtendedString(item.layer))
        if key is not None:
            self.products[key] = label
        return label

    def _set_name(self, label: TDF_Label, name: str | None) -> None:
        text = name or ""
        if self.utf8_bytes:
            # IGES strings are bytes (Hollerith counts) and OpenCascade's IGES writer keeps the low byte of
            # each character: one character per UTF-8 byte, which its reader decodes back.
            TDataStd_Name.Set_s(label, TCollection_ExtendedString(text, False))
        else:
            # A backslash goes in as a stand-in and comes out doubled (service.occ.text.ascii_strings):
            # OpenCascade would keep "\X2\00E9\X0\" in a name as a directive.
            TDataStd_Name.Set_s(label, TCollection_ExtendedString(text.replace("\\", BACKSLASH_STAND_IN), True))


def _write_step(document: TDocStd_Document, title: str, schema: str, unit: str, timestamp: str | None) -> bytes:
    with configured(STEPCAFControl_Writer, {"write.step.schema": STEP_SCHEMAS[schema]},
                    {"write.step.unit": UNITS[unit]}) as writer:
        writer.ChangeWriter().Model(True)
        writer.SetNameMode(True)
        writer.SetColorMode(True)
        writer.SetLayerMode(True)
        try:
            ok = writer.Transfer(document, STEPControl_AsIs)
        except OCC_FAILURES as exc:
            raise XcafError(f"OpenCascade could not translate the document to STEP: {exc}", "document") from None
        if not ok:
            raise XcafError("OpenCascade could not translate the document to STEP", "document")
        model = writer.ChangeWriter().Model()
        _number_usages(model)
        _unname_defaults(model)
        header = APIHeaderSection_MakeHeader(model)
        header.SetName(TCollection_HAsciiString(title.replace("\\", BACKSLASH_STAND_IN)))
        if timestamp is not None:
            header.SetTimeStamp(TCollection_HAsciiString(timestamp))
        # What STEPControl_Writer::WriteStream does, with reals printed exactly (service.occ.text).
        text = StepData_StepWriter(model)
        exact_reals(text.FloatWriter())
        text.SendModel(StepAP214.Protocol_s(), False)
        stream = io.BytesIO()
        if not text.Print(stream):
            raise XcafError("OpenCascade's STEP writer failed", "document")
    return ascii_strings(stream.getvalue())


def _number_usages(model: StepData_StepModel) -> None:
    """Give the model's ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` entities the ids 1, 2, ... in file order.

    OpenCascade numbers them from a counter global to the process, so two
    exports of one document would differ. A usage whose name has no
    printable ASCII character keeps its name as its id as well: OpenCascade's
    reader takes a usage's name only when ``UsefullLength() > 0`` (it counts
    up to the last ASCII graphic character, so "é" or "漢字" count 0) and
    falls back to the id, which then holds the same name.
    """
    usages = model.Entities()
    usages.SelectType(StepRepr_NextAssemblyUsageOccurrence.get_type_descriptor_s(), True)
    number = 0
    while usages.More():
        usage = usages.Value()
        usages.Next()
        number += 1
        name = usage.Name()
        if name is not None and name.UsefullLength() == 0:  # an empty name too: its id is empty, not a number
            usage.SetId(name)
        else:
            usage.SetId(TCollection_HAsciiString(str(number)))


def _unname_defaults(model: StepData_StepModel) -> None:
    """Write a product without a name with an empty name, as it was given.

    OpenCascade's writer names a product whose label has no (or an empty)
    name ``Open CASCADE STEP translator 7.9 1.1`` (its version and a counter).
    """
    products = model.Entities()
    products.SelectType(StepBasic_Product.get_type_descriptor_s(), True)
    while products.More():
        product = products.Value()
        products.Next()
        name = product.Name()
        if name is not None and _DEFAULT_PRODUCT_NAME.fullmatch(name.ToCString()):
            product.SetName(TCollection_HAsciiString(""))
            product.SetId(TCollection_HAsciiString(""))


def _write_iges(document: TDocStd_Document, title: str, mode: str, unit: str, timestamp: str | None) -> bytes:
    with configured(IGESCAFControl_Writer, {"write.iges.brep.mode": IGES_MODES[mode]},
                    {"write.iges.unit": UNITS[unit]}) as writer:
        writer.SetNameMode(True)
        writer.SetColorMode(True)
        writer.SetLayerMode(True)
        try:
            ok = writer.Transfer(document)
            writer.ComputeModel()
        except OCC_FAILURES as exc:
            raise XcafError(f"OpenCascade could not translate the document to IGES: {exc}", "document") from None
        if not ok:
            raise XcafError("OpenCascade could not translate the document to IGES", "document")
        if timestamp is not None:
            model = writer.Model()
            section = model.GlobalSection()
            date = TCollection_HAsciiString(datetime.fromisoformat(timestamp).strftime("%Y%m%d.%H%M%S"))
            section.SetDate(date)
            section.SetLastChangeDate(date)
            section.SetFileName(TCollection_HAsciiString(f"{title}.igs"))
            model.SetGlobalSection(section)
        # What IGESControl_Writer::Write does, with reals printed exactly (service.occ.text).
        text = IGESData_IGESWriter(writer.Model())
        exact_reals(text.FloatWriter())
        text.SendModel(IGESSelect_WorkLibrary.DefineProtocol_s())
        stream = io.BytesIO()
        if not text.Print(stream):
            raise XcafError("OpenCascade's IGES writer failed", "document")
    return stream.getvalue()
