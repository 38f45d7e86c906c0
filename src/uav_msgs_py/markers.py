"""The formation view's visualization_msgs/MarkerArray, written as CDR bytes.

UAVs (spheres), desired positions (translucent spheres), formation links (a line list)
and the controlled reference frame (three arrows), all in one frame. Why bytes: building
the 2N + 4 Marker objects in Python and converting them cost 1.7 ms a message at N = 24
(rclpy's per-field setters and converters); the layout is fixed by N and the links, so
it is laid out once and each message only writes its stamps and points. The bytes are
the ones rclpy writes for the same message (test/unit/test_markers.py), so RViz, Foxglove and
the bag readers see an ordinary MarkerArray.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from uav_consensus.frames import rotation
from uav_msgs_py.cdr import Layout, pack_stamp

SPHERE, LINE_LIST, ARROW = 2, 5, 0  # visualization_msgs/Marker types
ADD = 0
COLOURS = {"uavs": (0.12, 0.47, 0.71, 1.0), "desired": (1.0, 0.5, 0.05, 0.5), "links": (0.3, 0.3, 0.3, 0.8)}
AXIS_COLOURS = ((0.85, 0.1, 0.1, 1.0), (0.1, 0.7, 0.1, 1.0), (0.1, 0.1, 0.85, 1.0))
SCALES = {"uavs": (0.25, 0.25, 0.25), "desired": (0.3, 0.3, 0.3), "links": (0.03, 0.0, 0.0),
          "reference_frame": (0.05, 0.1, 0.15)}


class _MarkerLayout(Layout):
    """cdr.Layout with the fields a Marker needs; records where the stamps and points go."""

    def __init__(self):
        super().__init__()
        self.stamps: list[int] = []

    def header(self, frame_id: str) -> None:
        self.pad(4)
        self.stamps.append(len(self.buf))
        self.buf += bytes(8)
        self.string(frame_id)

    def packed(self, fmt: str, *values, align: int) -> None:
        self.pad(align)
        self.buf += struct.pack("<" + fmt, *values)

    def marker(self, frame_id: str, ns: str, mid: int, kind: int, colour: tuple, n_points: int) -> tuple[int, int]:
        """One Marker: (offset of pose.position, offset of its points)."""
        self.header(frame_id)
        self.string(ns)
        self.packed("3i", mid, kind, ADD, align=4)
        position = self.doubles(7)  # pose: position, then orientation x y z w
        self.buf[position + 48:position + 56] = struct.pack("<d", 1.0)
        self.packed("3d", *SCALES[ns], align=8)
        self.packed("4f", *colour, align=4)
        self.packed("iI?", 0, 0, False, align=4)  # lifetime, frame_locked
        self.u32(n_points)
        points = self.doubles(3 * n_points)
        self.u32(0)  # colors
        self.string("")  # texture_resource
        self.header("")  # texture: CompressedImage header, format, data
        self.string("")
        self.u32(0)
        self.u32(0)  # uv_coordinates
        self.string("")  # text
        self.string("")  # mesh_resource
        self.string("")  # mesh_file: filename, data
        self.u32(0)
        self.buf += b"\0"  # mesh_use_embedded_materials
        return position, points


class FormationMarkersWriter:
    """MarkerArray of a formation of n UAVs with the given links, in `frame_id`."""

    def __init__(self, n: int, pairs: Sequence[tuple[int, int]], frame_id: str, axis_length: float = 1.0):
        lay = _MarkerLayout()
        lay.u32(2 * n + 4)
        at = [lay.marker(frame_id, ns, i, SPHERE, COLOURS[ns], 0) for i in range(n) for ns in ("uavs", "desired")]
        links = lay.marker(frame_id, "links", 0, LINE_LIST, COLOURS["links"], 2 * len(pairs))[1]
        arrows = [lay.marker(frame_id, "reference_frame", a, ARROW, AXIS_COLOURS[a], 2)[1] for a in range(3)]
        self.buf, self._stamps = lay.buf, lay.stamps[::2]  # every other header is a texture's (stamp 0)
        self.axis_length = float(axis_length)
        self._ends = np.array([k for pair in pairs for k in pair], dtype=int)
        view = np.frombuffer(self.buf, np.uint8)

        def doubles(offset: int, count: int) -> np.ndarray:
            return view[offset:offset + 8 * count].view("<f8")

        self._uavs = [doubles(a[0], 3) for a in at[0::2]]
        self._desired = [doubles(a[0], 3) for a in at[1::2]]
        self._links = doubles(links, 6 * len(pairs)).reshape(-1, 3)
        self._arrows = [doubles(a, 6).reshape(2, 3) for a in arrows]
        # the rotation kernel compiled (or loaded from numba's cache) now, in the node's set-up: on
        # the first marker it blocked the recorder's process for seconds, in the mission
        self.encode(0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(6))

    def encode(self, t_ns: int, positions: np.ndarray, desired: np.ndarray, xi_c: np.ndarray) -> bytes:
        """The view at time t_ns: UAV positions, desired positions (n x 3) and the reference xi_c."""
        for offset in self._stamps:
            pack_stamp(self.buf, offset, t_ns)
        for field, p in zip(self._uavs, positions, strict=True):
            field[:] = p
        for field, p in zip(self._desired, desired, strict=True):
            field[:] = p
        if self._ends.size:
            self._links[:] = np.asarray(positions, dtype=float)[self._ends]
        xi_c = np.asarray(xi_c, dtype=float)
        rot = rotation(xi_c[3:6])
        for a, arrow in enumerate(self._arrows):
            arrow[0] = xi_c[:3]
            arrow[1] = xi_c[:3] + self.axis_length * rot[:, a]
        return bytes(self.buf)
