"""The multi-level shadow map of report §4.2 (Fig. 11): every intersection
of every cell's ray from one end of the light, depth-ordered, as flat
arrays (the records of cell k are ``offsets[k]:offsets[k+1]``, cells
row-major).

The maps are cast by a Dr.Jit kernel (``kernels.psm.multilevel_hits``: one
kernel a layer of hits, the records placed cell-major by a prefix sum); the
arrays come back as numpy.

Two storage layouts (the ``storage`` parameter of the polygonal shadow map):

- ``records``: each record keeps its planar depth (float32), its triangle
  (int32, only when a method asks for ids) and its intersection point
  (3 x float32), as the report's element keeps a depth and the point's
  coordinates (its 40 bytes are doubles and a list pointer; ours are
  floats in flat arrays);
- ``compact``: the 4-byte element of the report's §5, built for real: the
  depth alone, as an unsigned 32-bit integer over the map's depth range
  (a Z-buffer's fixed point); the intersection point is recomputed on
  demand from the depth and the cell's ray. No triangle ids: methods that
  need them refuse this layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...kernels import backend, download, opaque
from ...kernels.psm import multilevel_hits
from ...raycast import RayCaster
from ...shadow_maps import MapFrame
from ...work import count

STORAGES = ("records", "compact")
DEPTH_CODE_MAX = np.float64(2 ** 32 - 1)


@dataclass(frozen=True)
class MultiLevelMap:
    offsets: np.ndarray  # int64 [R*R + 1]
    depth_stored: np.ndarray  # float32 (records) or uint32 codes (compact), [records]
    triangle: np.ndarray | None  # int32 [records], or None when not stored
    point: np.ndarray | None  # float32 [records, 3] (records layout), None (compact)
    depth_range: tuple[float, float] | None  # (near, step) of the integer codes (compact)
    layers: int
    s: float  # the light position the map was rendered from

    @property
    def storage(self) -> str:
        return "compact" if self.depth_range is not None else "records"

    @property
    def records(self) -> int:
        return int(self.depth_stored.shape[0])

    @property
    def counts(self) -> np.ndarray:
        """Elements per cell, ``[R*R]``."""
        return np.diff(self.offsets)

    @property
    def depth(self) -> np.ndarray:
        """Planar depth of every record, float64 (decoded in the compact layout)."""
        if self.depth_range is None:
            return self.depth_stored.astype(np.float64)
        near, step = self.depth_range
        return near + self.depth_stored.astype(np.float64) * step

    def points(self, frame: MapFrame, records: np.ndarray) -> np.ndarray:
        """3-D intersection points of some records: stored, or recomputed
        from the depth along the cell's ray (compact)."""
        if self.point is not None:
            return self.point[records].astype(np.float64)
        cell = np.searchsorted(self.offsets, records, side="right") - 1
        d = frame.cell_directions(cell)
        depth = self.depth[records]
        return frame.light_position(self.s) + d * (depth / (d @ frame.w))[:, None]

    @property
    def nbytes(self) -> int:
        return self.offsets.nbytes + sum(a.nbytes for a in (self.depth_stored, self.triangle, self.point)
                                         if a is not None)

    def report_model_bytes(self) -> dict:
        """The report's layouts beside ours: its 40-byte element (a double
        depth, three double coordinates, a pointer) and the 4-byte element
        of its §5 (depth only, as an integer)."""
        per_record = (self.nbytes - self.offsets.nbytes) / max(self.records, 1)
        return {"records": self.records, "storage": self.storage, "bytes_ours": self.nbytes,
                "bytes_per_record_ours": per_record, "bytes_report_40": 40 * self.records,
                "bytes_report_section5_4": 4 * self.records}


def render_multilevel_map(caster: RayCaster, frame: MapFrame, s: float, max_layers: int = 256,
                          storage: str = "records", with_ids: bool = True) -> MultiLevelMap:
    """Cast every cell's ray through all its hits (``kernels.psm.multilevel_hits``:
    one Dr.Jit kernel a layer) and store the records in the chosen layout; the
    arrays come back as numpy (the critical points and the render read them)."""
    if storage not in STORAGES:
        raise ValueError(f"storage {storage!r} is not one of {STORAGES}")
    mi, dr = backend()
    count(texels=frame.resolution ** 2)  # R x R cells written, each with its list; the kernel counts the rays
    offsets, depth, tri, point, layers = multilevel_hits(caster, frame, s, max_layers)
    if storage == "records":
        return MultiLevelMap(offsets, download(mi.Float32(depth)), download(tri).astype(np.int32) if with_ids
                             else None, download(point), None, layers, float(s))
    if dr.width(depth):
        near, far = float(dr.min(depth)[0]), float(dr.max(depth)[0])
    else:
        near, far = 0.0, 1.0
    step = max(far - near, 1e-300) / DEPTH_CODE_MAX
    code = dr.clip(dr.round((depth - opaque(near)) / opaque(step)), 0.0, opaque(float(DEPTH_CODE_MAX)))
    return MultiLevelMap(offsets, download(mi.UInt32(code)), None, None, (near, step), layers, float(s))
