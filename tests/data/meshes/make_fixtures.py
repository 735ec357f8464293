#!/usr/bin/env python3
"""Writes the small mesh fixtures of tests/unit/test_mesh_parse.c (and the binary members of
tests/data/bad/). Run from this directory; the outputs are committed, this script documents
how the binary ones were made. Every fixture is the unit cube (8 vertices, 6 quads, outward
counter-clockwise faces) or the mixed-polygon pentagonal prism, so the test can compare
exact positions and faces whatever the format."""
import struct

CUBE_V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
CUBE_F = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3), (1, 2, 6, 5)]


def w(name, data):
    with open(name, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def header(fmt, vprops, fprops, extra="", nv=8, nf=6, eol="\n"):
    lines = ["ply", "format %s 1.0" % fmt, "comment geomask test cube", "element vertex %d" % nv]
    lines += ["property %s" % p for p in vprops]
    lines += ["element face %d" % nf] + ["property %s" % p for p in fprops]
    if extra:
        lines += extra.split("\n")
    lines += ["end_header"]
    return eol.join(lines) + eol


# binary big-endian: double coordinates, a vertex list property to skip, ushort indices,
# a face float to skip, and an extra element with a list (skipped record by record)
h = header("binary_big_endian", ["double x", "double y", "double z", "list uchar short tags",
                                 "uchar red"],
           ["list uchar ushort vertex_indices", "float quality"],
           "element material 2\nproperty list int uchar name\nproperty double shine")
b = b""
for i, (x, y, z) in enumerate(CUBE_V):
    tags = list(range(i % 3))
    b += struct.pack(">ddd", x, y, z) + struct.pack(">B", len(tags))
    b += b"".join(struct.pack(">h", t) for t in tags) + struct.pack(">B", 200)
for f in CUBE_F:
    b += struct.pack(">B", 4) + b"".join(struct.pack(">H", v) for v in f) + struct.pack(">f", 0.5)
for name in (b"steel", b"ab"):
    b += struct.pack(">i", len(name)) + name + struct.pack(">d", 2.5)
w("cube_be.ply", h.encode() + b)

# binary little-endian: float coordinates and normals, CRLF header, "vertex_index" name,
# uint indices with an int count
h = header("binary_little_endian", ["float x", "float y", "float z", "float nx", "float ny",
                                    "float nz"], ["list int uint vertex_index"], eol="\r\n")
b = b"".join(struct.pack("<ffffff", x, y, z, 0, 0, 1) for x, y, z in CUBE_V)
b += b"".join(struct.pack("<i", 4) + struct.pack("<4I", *f) for f in CUBE_F)
w("cube_le.ply", h.encode() + b)

# ascii: obj_info, an extra list on the vertex, uchar colours, an edge element skipped
h = header("ascii", ["float x", "float y", "float z", "uchar red", "uchar green", "uchar blue",
                     "list uchar float weights"], ["list uchar int vertex_indices"],
           "element edge 2\nproperty int vertex1\nproperty int vertex2")
h = h.replace("comment geomask test cube\n", "comment geomask test cube\nobj_info made by hand\n")
body = "".join("%g %g %g 255 128 0 %d%s\n" % (x, y, z, i % 2, " 0.5" if i % 2 else "")
               for i, (x, y, z) in enumerate(CUBE_V))
body += "".join("4 %d %d %d %d\n" % f for f in CUBE_F)
body += "0 1\n1 2\n"
w("cube_ascii.ply", h + body)

# tristrips, binary little-endian: the cube's 12 triangles as strips, with a stitching
# degenerate triangle and -1 separators (decoding is checked against CUBE_F's triangles)
strips = [0, 3, 1, 2, -1, 4, 5, 7, 6, 6, 0, 0, 1, 4, 5, -1, 2, 3, 6, 7, -1,
          0, 4, 3, 7, -1, 1, 2, 5, 6]
h = ("ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\n"
     "property float y\nproperty float z\nelement tristrips 1\n"
     "property list int int vertex_indices\nend_header\n")
b = b"".join(struct.pack("<fff", *v) for v in CUBE_V)
b += struct.pack("<i", len(strips)) + b"".join(struct.pack("<i", s) for s in strips)
w("strips_le.ply", h.encode() + b)

# OFF: header with the counts on its line, comments, blank lines
w("cube.off", "OFF 8 6 12\n# the unit cube\n\n" +
  "".join("%g %g %g\n" % v for v in CUBE_V) + "# faces\n" +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))
# face records split over lines, CRLF, trailing blanks, face colours after the indices
w("cube_split.off", "OFF\r\n8 6 0 \r\n" + "".join("%g %g %g \r\n" % v for v in CUBE_V) +
  "".join("4 %d\r\n %d \r\n%d\r\n%d 255 0 0\r\n\r\n" % f for f in CUBE_F))
# variants: the values after x y z are skipped by count
w("cube_coff.off", "COFF\n8 6 12\n" + "".join("%g %g %g 255 0 0 255\n" % v for v in CUBE_V) +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))
w("cube_coff_rgb.off", "COFF\n8 6 12\n" + "".join("%g %g %g 1 0.5 0\n" % v for v in CUBE_V) +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))
w("cube_cnoff.off", "CNOFF\n8 6 12\n" +
  "".join("%g %g %g 0 0 1 0.1 0.2 0.3 1\n" % v for v in CUBE_V) +
  "".join("4 %d %d %d %d 0.5 0.5 0.5\n" % f for f in CUBE_F))
w("cube_stoff.off", "STOFF\n8 6 12\n" + "".join("%g %g %g 0.25 0.75\n" % v for v in CUBE_V) +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))
w("cube_4off.off", "4OFF\n8 6 12\n" + "".join("%g %g %g 2\n" % tuple(2 * c for c in v)
                                                for v in CUBE_V) +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))
w("cube_nokeyword.off", "8 6 12\n" + "".join("%g %g %g\n" % v for v in CUBE_V) +
  "".join("4 %d %d %d %d\n" % f for f in CUBE_F))

# OBJ cube: every corner form, records the reader ignores, trailing blanks
obj = ["# unit cube", "mtllib cube.mtl", "o cube", "g box", ""]
obj += ["v %g %g %g " % v for v in CUBE_V]
obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "vn 0 0 1", "usemtl red", "s off"]
forms = ["%d", "%d/1", "%d//1", "%d/2/1", "%d", "%d/3"]
for k, f in enumerate(CUBE_F):
    obj.append("f " + " ".join(forms[(k + j) % len(forms)] % (i + 1) for j, i in enumerate(f)))
obj += ["l 1 2", "p 3", ""]
w("cube.obj", "\n".join(obj))

# Mixed polygons (pentagonal prism, one side split into two triangles): CRLF, negative
# indices, a w and colours after coordinates, a line continuation, a comment mid-file
P = [(0, 0), (2, 0), (3, 2), (1, 3), (-1, 2)]
lines = ["# prism"] + ["v %g %g 0 1.0" % p for p in P] + ["v %g %g 1 0.5 0.5 0.5" % p for p in P]
lines += ["f -6 -7 -8 -9 -10",          # bottom 0 4 3 2 1 (relative to 10 vertices)
          "f 6/1 7/2 8/3 \\", "  9/4 10/5",  # top, continued over two lines
          "f 1//1 2//1 7//1", "f 1 7 6"]   # side 0 split in two triangles
for k in range(1, 5):
    a, b2 = k, (k + 1) % 5
    lines.append("f %d %d %d %d" % (a + 1, b2 + 1, b2 + 6, a + 6))
w("prism_mixed.obj", "\r\n".join(lines) + "\r\n")
