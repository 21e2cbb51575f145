"""The bridge to OpenCascade (OCP): kernel geometry in and out, shapes, properties, settings.

Only :mod:`service` talks to OpenCascade; :mod:`geometry` stays pure. Importing
this package silences OpenCascade's default message printer, which otherwise
writes transfer statistics and parse errors to standard output (where the
command line prints JSON); errors reach callers as exceptions instead.

Modules
-------
bridge
    Kernel curves and surfaces to ``Geom_BSplineCurve`` / ``Geom_BSplineSurface``
    and back, edges, faces, sewing, shells and oriented solids, BREP text.
properties
    Validity (``BRepCheck_Analyzer``), adaptive volume, area and centroid
    (``BRepGProp``), bounding box, topology counts.
statics
    The one lock around ``Interface_Static`` changes.
sandbox
    Runs OpenCascade readers on foreign files in a forked child, so a file that
    crashes OpenCascade cannot take the calling process down.
xcaf
    STEP and IGES documents (assemblies, instances, names, colours, layers) in
    and out of OpenCascade's XCAF documents as plain data (``XDocument``).
text
    What the STEP and IGES writers print: reals with every digit, STEP string
    literals in ASCII.
brep_bridge
    Trimmed B-rep bodies both ways: every face as NURBS with its p-curves,
    shared edges, shells and solids (:class:`geometry.brep.BRepBody`).
meshing, kernel_meshing
    BRepMesh's triangles with the deviation measured against the exact faces;
    the kernel's tessellation of imported B-reps with a per-face BRepMesh fallback.
failures
    ``OCC_FAILURES``: OpenCascade's exceptions as OCP raises them (not subclasses
    of ``Standard_Failure``).
"""

from __future__ import annotations

from OCP.Message import Message


def _quiet() -> None:
    messenger = Message.DefaultMessenger_s()
    printers = messenger.Printers()
    while printers.Size():
        messenger.RemovePrinter(printers.First())
        printers = messenger.Printers()


_quiet()
