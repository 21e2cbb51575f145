"""Draco mesh compression of glTF primitives (``KHR_draco_mesh_compression``) through DracoPy.

Asked for explicitly (``compression="draco"``, GLB only); :func:`service.exchange.gltf.write_scene`
calls :func:`encode` once per primitive. Draco quantizes positions on a uniform grid and normals
octahedrally, then entropy-codes the connectivity (Edgebreaker, which renumbers the vertices and
may reorder the triangles); the glTF accessors describe the *decoded* data (count, index count,
POSITION min/max), as the extension requires, so the encoded bytes are decoded here once.

The position bound
------------------
Draco maps a coordinate ``x`` to ``q = floor((x - origin) / step + 1/2)`` with
``step = extent / (2**bits - 1)`` (``extent``: the grid's edge, ``origin``: its low corner) and
decodes ``origin + q * step`` in float32. Each coordinate moves by at most ``step / 2`` plus the
float32 rounding of the arithmetic, so a vertex by at most :meth:`Grid.bound`:
``sqrt(3) * (step / 2 + 4 * 2**-24 * M)`` with ``M`` the largest coordinate magnitude on the grid.
Every primitive of a part is quantized on the part's grid (its box), so a vertex shared by two
primitives (a colour boundary) decodes to the same point in both and no crack opens between them.
:func:`position_bits` picks the fewest bits (at least :data:`MIN_POSITION_BITS`) whose bound keeps
within the budget the writer gives (:data:`QUANTIZATION_SHARE` of the export's tolerance, divided by
the part's largest instance scale); the bound, magnified by that scale, is added to the export's
reported deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from service.errors import ExchangeError

#: The glTF extension written.
EXTENSION = "KHR_draco_mesh_compression"
#: Share of the export's tolerance (mm) the position quantization may add to the reported deviation.
QUANTIZATION_SHARE = 0.1
#: Bits per position coordinate: at least 12 (a step of 1/4095 of the part's box, however coarse the
#: tolerance: coarser grids save little and deform small parts visibly), at most Draco's limit.
MIN_POSITION_BITS = 12
MAX_POSITION_BITS = 30
#: Bits of the octahedral normal quantization: the decoded normal is within :data:`NORMAL_ANGLE` of the
#: written unit normal (measured bound, tests/test_draco.py).
NORMAL_BITS = 12
#: Largest angle (radians) between a unit normal and its decoded value at :data:`NORMAL_BITS` bits:
#: measured at most 4.2 / 2**bits over 20,000 random unit normals at 10, 12 and 14 bits; this takes
#: 4 sqrt(2) = 5.66 / 2**bits (about 0.08 degrees at 12 bits).
NORMAL_ANGLE = 4 * math.sqrt(2) / 2**NORMAL_BITS
#: Draco's speed/size trade-off, 0 (fastest) to 10 (smallest): at 10 the encoder tries its
#: best prediction schemes; on the corpus it costs milliseconds per part (README).
COMPRESSION_LEVEL = 10
#: Half an ulp of float32 relative to a value's magnitude.
_FLOAT32_HALF_ULP = 2.0**-24


@dataclass(frozen=True)
class Grid:
    """The quantization grid of one part's positions.

    Attributes
    ----------
    origin : (3,) float64
        The grid's low corner (the part's box minimum).
    extent : float
        The grid's edge (the box's largest side; positive).
    bits : int
        Bits per coordinate.
    """

    origin: NDArray[np.float64]
    extent: float
    bits: int

    @property
    def step(self) -> float:
        """The grid spacing: ``extent / (2**bits - 1)``."""
        return self.extent / (2**self.bits - 1)

    def bound(self) -> float:
        """The largest distance (mm) a decoded position can be from the one encoded (module docstring)."""
        magnitude = float(np.max(np.abs(self.origin))) + self.extent
        return math.sqrt(3.0) * (self.step / 2 + 4 * _FLOAT32_HALF_ULP * magnitude)


def position_bits(extent: float, magnitude: float, budget: float) -> int:
    """The fewest bits per coordinate whose :meth:`Grid.bound` is within ``budget`` (mm), clamped to Draco's range.

    Parameters
    ----------
    extent : float
        The grid's edge (> 0).
    magnitude : float
        The largest coordinate magnitude on the grid (its float32 rounding is part of the bound).
    budget : float
        The largest distance allowed (> 0). A budget below the float32 rounding alone gets
        :data:`MAX_POSITION_BITS` (the bound then says how far positions really move).
    """
    room = budget / math.sqrt(3.0) - 4 * _FLOAT32_HALF_ULP * magnitude
    if room <= 0:
        return MAX_POSITION_BITS
    # step / 2 <= room  <=>  2**bits - 1 >= extent / (2 * room)
    bits = math.ceil(math.log2(extent / (2 * room) + 1))
    return min(max(bits, MIN_POSITION_BITS), MAX_POSITION_BITS)


def part_grid(positions: NDArray[np.float64], budget: float) -> Grid:
    """The grid of a part's positions ((n, 3) float64, n >= 1): its box, the bits for ``budget`` (mm)."""
    low = positions.min(axis=0)
    extent = float(np.max(positions.max(axis=0) - low))
    if not extent > 0:  # every vertex at one point: any positive edge holds it exactly
        extent = 1.0
    magnitude = float(np.max(np.abs(low))) + extent
    return Grid(low, extent, position_bits(extent, magnitude, budget))


@dataclass(frozen=True)
class Encoded:
    """One Draco-compressed primitive and what a glTF file says of it.

    Attributes
    ----------
    data : bytes
        The Draco bitstream (the primitive's ``bufferView``).
    positions : (k, 3) float32
        The decoded positions (their count and box go in the POSITION accessor).
    triangles : (m, 3) uint32
        The decoded triangles (``3 m`` is the index accessor's count).
    attribute_ids : dict of str to int
        The Draco unique id of ``POSITION`` and ``NORMAL``.
    """

    data: bytes
    positions: NDArray[np.float32]
    triangles: NDArray[np.uint32]
    attribute_ids: dict[str, int]


def encode(positions: NDArray[np.float64], normals: NDArray[np.float64], triangles: NDArray[np.int64],
           grid: Grid) -> Encoded:
    """Draco-compress one triangle primitive and decode it back (the accessors need the decoded data).

    Parameters
    ----------
    positions : (k, 3) float64
        Every vertex the triangles use (and no other: Draco drops unused ones).
    normals : (k, 3) float64
        Unit normals.
    triangles : (m, 3) int64
        Indices into ``positions``, no triangle repeating an index.
    grid : Grid
        The part's position grid.

    Raises
    ------
    ExchangeError
        When the decoded primitive does not have the triangles encoded (Draco drops a triangle that
        repeats a vertex; the writer never gives one, so this is a library failure, not a bad input).
    """
    import DracoPy

    data = DracoPy.encode(
        positions, triangles, quantization_bits=grid.bits, compression_level=COMPRESSION_LEVEL,
        quantization_range=grid.extent, quantization_origin=grid.origin, normals=normals,
        normal_quantization_bits=NORMAL_BITS,
    )
    decoded = DracoPy.decode(data)
    faces = np.asarray(decoded.faces, dtype=np.uint32).reshape(-1, 3)
    if faces.shape[0] != triangles.shape[0]:
        raise ExchangeError(f"Draco kept {faces.shape[0]} of {triangles.shape[0]} triangles", "compression")
    ids = {}
    for attribute in decoded.attributes:
        name = {DracoPy.AttributeType.POSITION: "POSITION", DracoPy.AttributeType.NORMAL: "NORMAL"}.get(
            attribute["attribute_type"])
        if name is not None:
            ids[name] = int(attribute["unique_id"])
    return Encoded(data, np.asarray(decoded.points, dtype=np.float32).reshape(-1, 3), faces, ids)
