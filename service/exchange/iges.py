"""IGES 5.3 through OpenCascade's XDE: faces mode (trimmed surfaces) or BRep mode (solids).

``write.iges.brep.mode`` 0 writes each face as a trimmed surface (entity 144
over 128 for B-spline surfaces, 126 curves); 1 writes a B-rep (186
manifold solids over 514 shells and 510 faces). The unit
(``write.iges.unit``) is read when the writer is constructed, so both
statics are set under the statics lock before the writer used is created
(see :func:`service.occ.statics.configured`). A fixed ``timestamp`` sets the
global section's file and modification dates (``YYYYMMDD.HHNNSS``).

OpenCascade's IGES reader has no working stream input (``ReadStream``
returns a failure here), so import writes the bytes to a private temporary
file inside the sandbox child.
"""

from __future__ import annotations

import io
import os
import tempfile
from datetime import datetime
from typing import TYPE_CHECKING, Any

import numpy as np
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.IGESCAFControl import IGESCAFControl_Reader, IGESCAFControl_Writer
from OCP.IGESData import IGESData_IGESWriter
from OCP.IGESSelect import IGESSelect_WorkLibrary
from OCP.Standard import Standard_Failure
from OCP.TCollection import TCollection_HAsciiString

from service.errors import ExchangeError
from service.model import Model
from service.occ.bridge import BuiltShape, brep_to_bytes
from service.occ.statics import configured
from service.occ.text import exact_reals

from . import _xde
from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions

#: ``write.iges.unit`` values for our unit names.
UNIT_NAMES = {"mm": "MM", "cm": "CM", "m": "M", "inch": "INCH"}

#: ``write.iges.brep.mode`` values.
MODES = {"faces": 0, "brep": 1}

#: IGES global-section unit names (field 15) to ours.
_FILE_UNITS = {"MM": "mm", "CM": "cm", "M": "m", "IN": "inch", "INCH": "inch", "FT": "ft", "UM": "um", "KM": "km"}


def iges_date(timestamp: str) -> str:
    """``YYYYMMDD.HHNNSS`` for an ISO 8601 timestamp."""
    return datetime.fromisoformat(timestamp).strftime("%Y%m%d.%H%M%S")


def write(built: BuiltShape, model: Model, mode: str, unit: str, timestamp: str | None) -> bytes:
    """IGES text of ``built.shape`` in ``mode`` ("faces" or "brep") and ``unit``, with name and colors."""
    # IGES strings are bytes (Hollerith counts): the name goes in as its UTF-8 (see _xde.document_for).
    document = _xde.document_for(built.shape, model.name, built.color, built.faces, built.face_colors, as_bytes=True)
    with configured(IGESCAFControl_Writer, {"write.iges.brep.mode": MODES[mode]},
                    {"write.iges.unit": UNIT_NAMES[unit]}) as writer:
        writer.SetNameMode(True)
        writer.SetColorMode(True)
        try:
            ok = writer.Transfer(document)
            writer.ComputeModel()
        except Standard_Failure as exc:
            raise ExchangeError(f"OpenCascade could not translate the model to IGES: {exc}", "model") from None
        if not ok:
            raise ExchangeError("OpenCascade could not translate the model to IGES", "model")
        if timestamp is not None:
            iges_model = writer.Model()
            section = iges_model.GlobalSection()
            date = TCollection_HAsciiString(iges_date(timestamp))
            section.SetDate(date)
            section.SetLastChangeDate(date)
            section.SetFileName(TCollection_HAsciiString(f"{model.name}.igs"))
            iges_model.SetGlobalSection(section)
        # What IGESControl_Writer::Write does, with reals printed exactly (see service.occ.text).
        text = IGESData_IGESWriter(writer.Model())
        exact_reals(text.FloatWriter())
        text.SendModel(IGESSelect_WorkLibrary.DefineProtocol_s())
        stream = io.BytesIO()
        if not text.Print(stream):
            raise ExchangeError("OpenCascade's IGES writer failed", "model")
    return stream.getvalue()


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


def _sew_free_faces(shape: Any) -> tuple[Any, bool]:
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


def read(data: bytes) -> dict[str, Any]:
    """Read IGES ``data`` (runs in the sandbox child); same keys as :func:`service.exchange.step.read`."""
    check_header(data)
    with tempfile.TemporaryDirectory(prefix="knotwork-iges-") as directory:
        path = os.path.join(directory, "input.igs")
        with open(path, "wb") as handle:
            handle.write(data)
        reader = IGESCAFControl_Reader()
        reader.SetNameMode(True)
        reader.SetColorMode(True)
        try:
            status = reader.ReadFile(path)
        except Standard_Failure as exc:
            raise ExchangeError(f"not a readable IGES file: {exc}", "file") from None
        if status != IFSelect_ReturnStatus.IFSelect_RetDone:
            raise ExchangeError("not a readable IGES file (truncated or malformed)", "file")
        if reader.NbRootsForTransfer() == 0:
            raise ExchangeError("the IGES file contains no shape", "file")
        document = _xde.new_document()
        try:
            ok = reader.Transfer(document)
        except Standard_Failure as exc:
            raise ExchangeError(f"OpenCascade could not translate the IGES file: {exc}", "file") from None
        if not ok:
            raise ExchangeError("OpenCascade could not translate the IGES file", "file")
        content = _xde.read_document(document)
        if content.shape.IsNull():
            raise ExchangeError("the IGES file contains no shape", "file")
        shape, sewn = _sew_free_faces(content.shape)
        unit_name = reader.IGESModel().GlobalSection().UnitName()
        unit = unit_name.ToCString() if unit_name is not None else None
    return {
        "brep": brep_to_bytes(shape),
        "name": content.name,
        "color": content.color,
        "face_colors": () if sewn else content.face_colors,
        "sewn": sewn,
        "file_unit": None if unit is None else _FILE_UNITS.get(unit.upper(), unit),
        "schema": None,
    }


def write_file(built: BuiltShape, model: Model, options: ExportOptions) -> Written:
    """:func:`write` with the export options; the report gets the mode and unit written."""
    data = write(built, model, options.iges_mode, options.unit, options.timestamp)
    return Written(data, {"iges_mode": options.iges_mode, "unit": options.unit})


HANDLERS = {"iges": Handler("brep", read=read, write=write_file)}
