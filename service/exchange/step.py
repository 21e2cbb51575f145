"""STEP (ISO 10303-21): AP203, AP214 (default) and AP242 assemblies through OpenCascade's XCAF.

Import reads with ``STEPCAFControl_Reader`` (names, colours, layers) into an
XCAF document and walks its assembly tree (:func:`service.occ.xcaf.read_xcaf`,
in the forked sandbox :mod:`service.occ.sandbox`); the document helper
(:mod:`service.exchange.documents`) makes it a :class:`service.model.Model`.
OpenCascade converts the file's length unit to millimetres; the unit the
file declares is recorded.

Export writes the document as an assembly through ``STEPCAFControl_Writer``
(:func:`service.occ.xcaf.write_xcaf`): each part once as a product, each
instance a component with its name, placement and colour. Kernel faces are
written as they are: ``B_SPLINE_SURFACE_WITH_KNOTS`` (``RATIONAL_B_SPLINE_SURFACE``
for NURBS) with the kernel's control points, knots and weights, reals printed
with 17 significant digits (:mod:`service.occ.text`), so they come back bit
for bit. The schema and the unit are OpenCascade statics, set under
:data:`service.occ.statics.STATICS_LOCK`; with a ``timestamp`` the header's
FILE_NAME time stamp is fixed, so two exports of one model give identical bytes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from service.errors import ExchangeError
from service.model import Model
from service.occ.bridge import BuiltShape
from service.occ.xcaf import XcafError, XDocument, read_xcaf, write_xcaf

from .documents import xdocument_from_model
from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions

_MAGIC = b"ISO-10303-21"


def check_header(data: bytes) -> None:
    """Refuse what is plainly not STEP text before OpenCascade sees it."""
    head = data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if not head:
        raise ExchangeError("the file is empty", "file")
    if not head.startswith(_MAGIC):
        raise ExchangeError("not a STEP file: it does not start with 'ISO-10303-21;'", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not a STEP file: it contains binary data", "file")


def read(data: bytes) -> XDocument:
    """Read STEP ``data`` into an XCAF document's tree (runs in the sandbox child)."""
    check_header(data)
    try:
        return read_xcaf(data, "step")
    except XcafError as exc:
        raise ExchangeError(exc.message, exc.field or "file") from None


def write_xcaf_file(fmt: str, parts: Mapping[str, BuiltShape], model: Model, options: ExportOptions) -> bytes:
    """STEP or IGES text of ``model`` as an assembly, its parts built (:func:`xdocument_from_model`)."""
    try:
        return write_xcaf(xdocument_from_model(model, parts), fmt, options.schema, options.unit, options.timestamp,
                          options.iges_mode)
    except XcafError as exc:
        field = "model" if exc.field in (None, "document", "file") else exc.field
        raise ExchangeError(f"OpenCascade could not write the model as {fmt.upper()}: {exc.message}", field) from None


def write_file(built: BuiltShape, parts: Mapping[str, BuiltShape], model: Model, options: ExportOptions) -> Written:
    """The document as a STEP assembly; the report gets the schema and unit written."""
    return Written(write_xcaf_file("step", parts, model, options), {"schema": options.schema, "unit": options.unit})


HANDLERS = {"step": Handler("brep", read=read, write=write_file)}
