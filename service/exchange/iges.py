"""IGES 5.3 through OpenCascade's XCAF: faces mode (trimmed surfaces) or BRep mode (solids), with colours.

``write.iges.brep.mode`` 0 writes each face as a trimmed surface (entity 144
over 128 for B-spline surfaces, 126 curves); 1 writes a B-rep (186
manifold solids over 514 shells and 510 faces). IGES has no product
structure the way STEP has: ``IGESCAFControl_Writer`` writes every
instance's geometry in place, with the colours of parts and instances on
its faces and the names as 406 entities (:func:`service.occ.xcaf.write_xcaf`);
reading back gives one shape. A fixed ``timestamp`` sets the global
section's file and modification dates.

Import goes through ``IGESCAFControl_Reader`` (:func:`service.occ.xcaf.read_xcaf`,
which writes the bytes to a private temporary file inside the sandbox child:
OpenCascade's IGES reader has no working stream input). Faces-mode files hold
loose trimmed surfaces: a part of loose faces is sewn into shells and solids
(its face colours, which the sewing renumbers, are then dropped).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from service.errors import ExchangeError
from service.model import Model
from service.occ.bridge import BuiltShape
from service.occ.xcaf import XcafError, XDocument, XPart, read_xcaf

from .registry import Handler, Written
from .step import write_xcaf_file

if TYPE_CHECKING:
    from .formats import ExportOptions


def check_header(data: bytes) -> None:
    """Refuse what is plainly not IGES before OpenCascade sees it (fixed 80-column records, S/G/D/P/T)."""
    head = data[:4096]
    if not head.strip():
        raise ExchangeError("the file is empty", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not an IGES file: it contains binary data", "file")
    first = head.splitlines()[0] if head.splitlines() else b""
    if len(first) < 73 or first[72:73] not in (b"S", b"G"):
        raise ExchangeError("not an IGES file: the first record has no start-section marker in column 73", "file")


def sew_free_faces(shape: Any) -> tuple[Any, bool]:
    """Faces-mode IGES holds loose trimmed surfaces: sew them into shells and solids.

    Returns the shape (unchanged when it already has shells or no faces) and
    whether it was sewn.
    """
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL

    from service.occ.bridge import count, iter_faces, sew_faces, sewing_tolerance
    from service.occ.properties import bounding_box

    if count(shape, TopAbs_FACE) == 0 or count(shape, TopAbs_SHELL) > 0:
        return shape, False
    box = bounding_box(shape)
    corners = np.array([box["min"], box["max"]]) if box is not None else np.zeros((0, 3))
    return sew_faces(iter_faces(shape), max(sewing_tolerance(corners), 1e-6)).shape, True


def read(data: bytes) -> XDocument:
    """Read IGES ``data`` into an XCAF document's tree (runs in the sandbox child); loose faces are sewn."""
    check_header(data)
    try:
        document = read_xcaf(data, "iges")
    except XcafError as exc:
        raise ExchangeError(exc.message, exc.field or "file") from None
    parts = []
    for part in document.parts:
        shape, sewn = sew_free_faces(part.shape)
        parts.append(XPart(part.name, shape, part.color, (), part.layers) if sewn else part)
    return XDocument(document.nodes, tuple(parts), document.root, document.unit, document.schema)


def write_file(built: BuiltShape, parts: Mapping[str, BuiltShape], model: Model, options: ExportOptions) -> Written:
    """The document as IGES (every instance in place, coloured); the report gets the mode and unit written."""
    data = write_xcaf_file("iges", parts, model, options)
    return Written(data, {"iges_mode": options.iges_mode, "unit": options.unit})


HANDLERS = {"iges": Handler("brep", read=read, write=write_file)}
