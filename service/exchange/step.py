"""STEP (ISO 10303-21): AP203, AP214 (default) and AP242 through OpenCascade's XDE.

Export goes through an XCAF document and ``STEPCAFControl_Writer`` so the
product name and the model and face colors survive. Kernel faces are written
as they are: ``B_SPLINE_SURFACE_WITH_KNOTS`` (``RATIONAL_B_SPLINE_SURFACE``
for NURBS) with the kernel's control points, knots and weights. The schema
(``write.step.schema``: AP203 = 3, AP214 = 4, AP242 = 5) and the length unit
(``write.step.unit``) are process-global statics, set under
:data:`service.occ.statics.STATICS_LOCK` and restored afterwards. With a
``timestamp`` the header's FILE_NAME time stamp is fixed, so two exports of
one model give identical bytes.

OpenCascade's STEP writer prints reals with 12 significant digits; the model
is written with 17 instead (:mod:`service.occ.text`), so control
points, knots and weights come back bit for bit.

Import reads with ``STEPCAFControl_Reader`` (names and colors) in a forked
sandbox (:mod:`service.occ.sandbox`); OpenCascade converts the file's length
unit to millimetres.
"""

from __future__ import annotations

import io
import re
from typing import TYPE_CHECKING, Any

from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.Standard import Standard_Failure
from OCP.StepAP214 import StepAP214
from OCP.STEPCAFControl import STEPCAFControl_Reader, STEPCAFControl_Writer
from OCP.STEPControl import STEPControl_AsIs
from OCP.StepData import StepData_StepWriter
from OCP.TCollection import TCollection_HAsciiString
from OCP.TColStd import TColStd_SequenceOfAsciiString

from service.errors import ExchangeError
from service.model import Model
from service.occ.bridge import BuiltShape, brep_to_bytes
from service.occ.statics import configured
from service.occ.text import BACKSLASH_STAND_IN, ascii_strings, exact_reals

from . import _xde
from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions

#: ``write.step.schema`` values (OpenCascade's XSTEP resource: 3 AP203, 4 AP214IS, 5 AP242DIS).
SCHEMA_CODES = {"AP203": 3, "AP214": 4, "AP242": 5}

#: ``write.step.unit`` values for our unit names.
UNIT_NAMES = {"mm": "MM", "cm": "CM", "m": "M", "inch": "INCH"}

_SCHEMA_PATTERN = re.compile(rb"FILE_SCHEMA\s*\(\s*\(\s*'([^']*)'", re.IGNORECASE)
_MAGIC = b"ISO-10303-21"

def schema_name(identifier: str) -> str:
    """Our schema name for a FILE_SCHEMA identifier (the identifier itself when unknown).

    AP203 is ``CONFIG_CONTROL_DESIGN`` (edition 1) or
    ``CONFIGURATION_CONTROL_3D_DESIGN_ED2_MIM_LF`` (edition 2, ISO 10303-403).
    """
    upper = identifier.upper()
    if upper.startswith(("CONFIG_CONTROL_DESIGN", "CONFIGURATION_CONTROL_3D_DESIGN")) or "AP203" in upper:
        return "AP203"
    if upper.startswith("AUTOMOTIVE_DESIGN") or "AP214" in upper:
        return "AP214"
    if upper.startswith("AP242") or "AP242" in upper:
        return "AP242"
    return identifier


def file_schema(data: bytes) -> str | None:
    """The schema named in the header of STEP text ``data`` (see :func:`schema_name`)."""
    match = _SCHEMA_PATTERN.search(data[:65536])
    if match is None:
        return None
    return schema_name(match.group(1).decode("latin-1").strip())


def write(built: BuiltShape, model: Model, schema: str, unit: str, timestamp: str | None) -> bytes:
    """STEP text of ``built.shape`` as one part named ``model.name`` with the built shape's colors.

    Parameters
    ----------
    built : BuiltShape
        The shape, its colour and, for its ``face_colors``, its faces in that order.
    schema : {"AP203", "AP214", "AP242"}
    unit : {"mm", "cm", "m", "inch"}
        Length unit of the file; coordinates are converted from millimetres.
    timestamp : str or None
        FILE_NAME time stamp (ISO 8601); None lets OpenCascade write the current time.
    """
    # OpenCascade keeps a backslash that starts what looks like a control directive (a name holding
    # "\X2\00E9\X0\" would read back as "é"): a name's backslashes go in as a stand-in and come out
    # doubled (see ascii_strings).
    name = model.name.replace("\\", BACKSLASH_STAND_IN)
    document = _xde.document_for(built.shape, name, built.color, built.faces, built.face_colors)
    with configured(STEPCAFControl_Writer, {"write.step.schema": SCHEMA_CODES[schema]},
                    {"write.step.unit": UNIT_NAMES[unit]}) as writer:
        writer.ChangeWriter().Model(True)
        writer.SetNameMode(True)
        writer.SetColorMode(True)
        try:
            ok = writer.Transfer(document, STEPControl_AsIs)
        except Standard_Failure as exc:
            raise ExchangeError(f"OpenCascade could not translate the model to STEP: {exc}", "model") from None
        if not ok:
            raise ExchangeError("OpenCascade could not translate the model to STEP", "model")
        step_model = writer.ChangeWriter().Model()
        header = APIHeaderSection_MakeHeader(step_model)
        header.SetName(TCollection_HAsciiString(name))
        if timestamp is not None:
            header.SetTimeStamp(TCollection_HAsciiString(timestamp))
        # What STEPControl_Writer::WriteStream does, with reals printed exactly (see service.occ.text).
        text = StepData_StepWriter(step_model)
        exact_reals(text.FloatWriter())
        text.SendModel(StepAP214.Protocol_s(), False)
        stream = io.BytesIO()
        if not text.Print(stream):
            raise ExchangeError("OpenCascade's STEP writer failed", "model")
    return ascii_strings(stream.getvalue())


def check_header(data: bytes) -> None:
    """Refuse what is plainly not STEP text before OpenCascade sees it."""
    head = data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if not head:
        raise ExchangeError("the file is empty", "file")
    if not head.startswith(_MAGIC):
        raise ExchangeError("not a STEP file: it does not start with 'ISO-10303-21;'", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not a STEP file: it contains binary data", "file")


def read(data: bytes) -> dict[str, Any]:
    """Read STEP ``data`` (runs in the sandbox child).

    Returns
    -------
    dict with ``brep`` (BREP text of the shape, mm), ``name``, ``color``,
    ``face_colors``, ``file_unit`` and ``schema``.
    """
    check_header(data)
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    reader.SetColorMode(True)
    try:
        status = reader.ReadStream("file.step", io.BytesIO(data))
    except Standard_Failure as exc:
        raise ExchangeError(f"not a readable STEP file: {exc}", "file") from None
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise ExchangeError("not a readable STEP file: the STEP parser stopped on a syntax error "
                            "(truncated or malformed file)", "file")
    if reader.NbRootsForTransfer() == 0:
        raise ExchangeError("the STEP file contains no shape", "file")
    document = _xde.new_document()
    try:
        ok = reader.Transfer(document)
    except Standard_Failure as exc:
        raise ExchangeError(f"OpenCascade could not translate the STEP file: {exc}", "file") from None
    if not ok:
        raise ExchangeError("OpenCascade could not translate the STEP file", "file")
    content = _xde.read_document(document)
    if content.shape.IsNull():
        raise ExchangeError("the STEP file contains no shape", "file")
    lengths, angles, solid_angles = (TColStd_SequenceOfAsciiString() for _ in range(3))
    reader.ChangeReader().FileUnits(lengths, angles, solid_angles)
    unit = lengths.Value(1).ToCString() if lengths.Length() else None
    return {
        "brep": brep_to_bytes(content.shape),
        "name": content.name,
        "color": content.color,
        "face_colors": content.face_colors,
        "file_unit": _unit_name(unit),
        "schema": file_schema(data),
    }


def _unit_name(unit: str | None) -> str | None:
    if unit is None:
        return None
    names = {"millimetre": "mm", "millimeter": "mm", "mm": "mm", "centimetre": "cm", "centimeter": "cm",
             "cm": "cm", "metre": "m", "meter": "m", "m": "m", "inch": "inch", "in": "inch",
             "foot": "ft", "ft": "ft"}
    return names.get(unit.strip().lower(), unit)


def write_file(built: BuiltShape, model: Model, options: ExportOptions) -> Written:
    """:func:`write` with the export options; the report gets the schema and unit written."""
    data = write(built, model, options.schema, options.unit, options.timestamp)
    return Written(data, {"schema": options.schema, "unit": options.unit})


HANDLERS = {"step": Handler("brep", read=read, write=write_file)}
