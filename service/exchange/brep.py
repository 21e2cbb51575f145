"""OpenCascade's native BREP text (``BRepTools``): exact, no units (millimetres), no names or colors.

Import checks the text's structure before OpenCascade parses it, because
OpenCascade's BREP reader does not stop at the end of a truncated stream
(measured: half of a valid file, or ``Locations 99999999999`` over an
empty body, kept it reading for good): the ``CASCADE Topology`` header,
the eight sections in order, each count no larger than the lines left, and
as many shape records as the ``TShapes`` count declares.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import TYPE_CHECKING

from service.errors import ExchangeError
from service.model import Model
from service.occ.bridge import BridgeError, BuiltShape, brep_from_bytes, brep_to_bytes
from service.occ.xcaf import XDocument, XNode, XPart

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions

_HEADER = re.compile(rb"^CASCADE Topology V[1-9]", re.MULTILINE)
_SECTIONS = ("Locations", "Curve2ds", "Curves", "Polygon3D", "PolygonOnTriangulations", "Surfaces",
             "Triangulations", "TShapes")
_SECTION = re.compile(rb"^(" + b"|".join(s.encode() for s in _SECTIONS) + rb") +(\d+) *$", re.MULTILINE)
_RECORD = re.compile(rb"^(Ve|Ed|Wi|Fa|Sh|So|CS|Co)\s*$", re.MULTILINE)


def check_text(data: bytes) -> None:
    """Refuse BREP text whose structure is broken (see the module docstring)."""
    if not data.strip():
        raise ExchangeError("the file is empty", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not a BREP file: it contains binary data", "file")
    header = _HEADER.search(data[:4096])
    if header is None:
        raise ExchangeError("not a BREP file: no 'CASCADE Topology' header", "file")
    lines = data.count(b"\n") + 1
    found = [(m.group(1).decode(), int(m.group(2)), m.end()) for m in _SECTION.finditer(data, header.end())]
    names = [name for name, _, _ in found]
    if names != [n for n in _SECTIONS if n in names] or len(set(names)) != len(names):
        raise ExchangeError("not a BREP file: its sections are out of order or repeated", "file")
    missing = [n for n in ("Locations", "Curves", "Surfaces", "TShapes") if n not in names]
    if missing:
        raise ExchangeError(f"not a complete BREP file: no {missing[0]} section (truncated?)", "file")
    for name, number, _ in found:
        if number > lines:
            raise ExchangeError(f"BREP section {name} claims {number} entries in a file of {lines} lines", "file")
    shapes_start = next(end for name, _, end in found if name == "TShapes")
    declared = next(number for name, number, _ in found if name == "TShapes")
    records = len(_RECORD.findall(data, shapes_start))
    if records != declared:
        raise ExchangeError(f"BREP TShapes declares {declared} shapes but the file holds {records} (truncated?)",
                            "file")


def read(data: bytes) -> XDocument:
    """Read BREP text (runs in the sandbox child): one part, placed once, without a name."""
    check_text(data)
    try:
        shape = brep_from_bytes(data)
    except BridgeError:
        raise ExchangeError("not a readable BREP file (malformed)", "file") from None
    return XDocument((XNode(None, part=0),), (XPart(None, shape),), 0, "mm")


def write_file(built: BuiltShape, parts: Mapping[str, BuiltShape], model: Model, options: ExportOptions) -> Written:
    """The document's BREP text: a compound of every instance of every part, placed (no names or colours)."""
    lost = any(part.color is not None or part.face_colors for part in model.parts) or any(
        node.color is not None for node in model.nodes)
    return Written(brep_to_bytes(built.shape), warnings=("BREP keeps no names or colors",) if lost else ())


HANDLERS = {"brep": Handler("brep", read=read, write=write_file)}
