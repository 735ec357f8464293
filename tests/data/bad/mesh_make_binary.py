#!/usr/bin/env python3
"""Writes the binary members of the bad-mesh corpus (expectations: tests/unit/test_mesh_bad.c)."""
import struct

H = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
     "property float y\nproperty float z\nelement face %d\n"
     "property list uchar int vertex_indices\nend_header\n")
TRI = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)


def w(name, data):
    with open(name, "wb") as f:
        f.write(data)


# 2^40 vertices claimed by a file of a few bytes: refused before anything is allocated
w("mesh_ply_huge_count.ply", (H % (1 << 40, 1)).encode() + b"\0" * 20)
# the second face claims 200 corners; the bytes run out inside it
w("mesh_ply_truncated_face.ply", (H % (3, 2)).encode() + TRI +
  struct.pack("<B3i", 3, 0, 1, 2) + struct.pack("<B3i", 200, 0, 1, 2) + b"\0" * 40)
w("mesh_ply_index_range.ply", (H % (3, 1)).encode() + TRI + struct.pack("<B3i", 3, 0, 1, 99))
w("mesh_ply_nan.ply", (H % (3, 1)).encode() + struct.pack("<9f", 0, 0, 0, 1, float("nan"), 0,
                                                           0, 1, 0) +
  struct.pack("<B3i", 3, 0, 1, 2))
w("mesh_ply_big_endian_range.ply",
  (H % (3, 1)).replace("little", "big").encode() + struct.pack(">9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) +
  struct.pack(">B3i", 3, 0, 1, -1))
# tristrips with an index past the vertices
w("mesh_ply_strip_range.ply",
  ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
   "property float z\nelement tristrips 1\nproperty list int int vertex_indices\nend_header\n")
  .encode() + TRI + struct.pack("<i4i", 4, 0, 1, 2, 3))
