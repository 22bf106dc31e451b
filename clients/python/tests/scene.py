"""Test inputs in pure Python: depth frames of a small table (boxes, ray-cast) and mesh
readers (PLY header and positions, OBJ, GLB)."""

import json
import math
import struct
import zlib

# Camera: 96×72 pixels, pinhole (OpenCV convention: x right, y down, z forward).
W, H, FX, FY, CX, CY = 96, 72, 84.0, 84.0, 47.5, 35.5
DEPTH_SCALE, DEPTH_MAX = 1000.0, 4.0
BOX_ORIGIN, BOX_SIZE = (-0.5, -0.5, -0.5), (1.0, 1.0, 1.0)

# A table in the world box [-0.5, 0.5]³ (metres, y up): a top and four legs.
BOXES = [((-0.40, 0.05, -0.25), (0.40, 0.12, 0.25))] + [
    ((x - 0.04, -0.40, z - 0.04), (x + 0.04, 0.05, z + 0.04))
    for x in (-0.34, 0.34)
    for z in (-0.19, 0.19)
]


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _normalize(a):
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)):
    """Camera-to-world pose as a nested 4×4 (columns right, down, forward, eye)."""
    f = _normalize(_sub(target, eye))
    d = _normalize(tuple(-u + _dot(up, f) * fi for u, fi in zip(up, f)))
    r = _cross(d, f)
    return [[r[0], d[0], f[0], eye[0]],
            [r[1], d[1], f[1], eye[1]],
            [r[2], d[2], f[2], eye[2]],
            [0.0, 0.0, 0.0, 1.0]]


def _ray_box(o, d, lo, hi):
    t0, t1 = 0.0, math.inf
    for a in range(3):
        if abs(d[a]) < 1e-12:
            if o[a] < lo[a] or o[a] > hi[a]:
                return None
            continue
        ta, tb = (lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return t0


def render(pose):
    """Raw u16 depths of the table seen from `pose`, as H rows of W values (0 = none)."""
    p = [v for row in pose for v in row]
    eye = (p[3], p[7], p[11])
    rows = []
    for v in range(H):
        row = []
        for u in range(W):
            c = ((u - CX) / FX, (v - CY) / FY, 1.0)
            d = (p[0] * c[0] + p[1] * c[1] + p[2] * c[2],
                 p[4] * c[0] + p[5] * c[1] + p[6] * c[2],
                 p[8] * c[0] + p[9] * c[1] + p[10] * c[2])
            hits = [t for t in (_ray_box(eye, d, lo, hi) for lo, hi in BOXES) if t is not None]
            z = min(hits) if hits else None
            row.append(int(round(z * DEPTH_SCALE)) if z is not None and z <= DEPTH_MAX else 0)
        rows.append(row)
    return rows


def poses():
    return [look_at((1.3 * math.sin(a), 0.7, 1.3 * math.cos(a))) for a in (0.3, 1.2, 2.1, 3.0)]


def png16(rows):
    """A 16-bit grayscale PNG of the rows."""
    h, w = len(rows), len(rows[0])
    raw = b"".join(b"\x00" + struct.pack(">%dH" % w, *r) for r in rows)

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw))
            + chunk(b"IEND", b""))


def ply_counts(data):
    """(vertices, faces) from a PLY header."""
    assert data.startswith(b"ply\n"), data[:16]
    header = data[:data.index(b"end_header")].decode("ascii").splitlines()
    counts = {}
    for line in header:
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element":
            counts[parts[1]] = int(parts[2])
    return counts.get("vertex", 0), counts.get("face", 0)


def ply_positions(data):
    """The positions of a binary little-endian PLY's vertices."""
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in header, header
    props, in_vertex = [], False
    for line in header:
        p = line.split()
        if p[:1] == ["element"]:
            in_vertex = p[1] == "vertex"
        elif p[:1] == ["property"] and in_vertex:
            props.append(p[1])
    sizes = {"float": 4, "float32": 4, "double": 8, "uchar": 1, "uint8": 1, "int": 4, "uint": 4}
    stride = sum(sizes[t] for t in props)
    assert props[:3] in (["float"] * 3, ["float32"] * 3), props
    n, _ = ply_counts(data)
    return [struct.unpack_from("<3f", data, end + i * stride) for i in range(n)]


def obj_counts(data):
    """(vertices, faces) of a Wavefront OBJ."""
    lines = data.decode("utf-8").splitlines()
    return (sum(1 for l in lines if l.startswith("v ")), sum(1 for l in lines if l.startswith("f ")))


def glb_json(data):
    """The JSON chunk of a GLB (checks the container's header)."""
    magic, version, length = struct.unpack_from("<4sII", data)
    assert magic == b"glTF" and version == 2 and length == len(data), (magic, version, length)
    chunk_len, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert chunk_type == b"JSON", chunk_type
    return json.loads(data[20:20 + chunk_len])


def read_sdf_nested(path):
    """A .sdf file's voxels as nested lists [z][y][x] (-inf kept), and its dims."""
    raw = open(path, "rb").read()
    x, y, z = struct.unpack_from("<3Q", raw)
    flat = struct.unpack_from("<%df" % (x * y * z), raw, 24)
    return [[list(flat[(k * y + j) * x:(k * y + j + 1) * x]) for j in range(y)] for k in range(z)], (x, y, z)


TRUNCATION = 3.0
#: The object frame's margin (voxels): an object's largest side spans [3, 29].
MARGIN = 3.0


def with_floor(nested, h=MARGIN):
    """The scan (nested [z][y][x], a 32³ object-frame TSDF, y up) with a floor: the plane
    y = h seen from above in every column, as a camera above would have fused it. Under
    it nothing is observed (unknown), the voxels up to one behind it hold the band behind
    a surface, and those in front of it its projective distance up to the truncation
    (the nearer of that and what the scan observed there, so the object's surface is
    kept). The default plane is the bottom of an object whose largest side is its height
    (it spans [3, 29] in y)."""
    out = [[list(row) for row in plane] for plane in nested]
    for k, plane in enumerate(nested):
        for j, row in enumerate(plane):
            d = j + 0.5 - h  # the voxel centre's height above the plane
            if d >= TRUNCATION:
                continue
            for i, v in enumerate(row):
                if d < -1.0:
                    out[k][j][i] = -math.inf
                elif d < 0.0:
                    out[k][j][i] = d
                elif v == -math.inf or v > d:
                    out[k][j][i] = d
    return out


def sdf_bytes(nested):
    """The .sdf file of nested [z][y][x] voxels."""
    nz, ny, nx = len(nested), len(nested[0]), len(nested[0][0])
    flat = [v for plane in nested for row in plane for v in row]
    return struct.pack("<3Q", nx, ny, nz) + struct.pack("<%df" % len(flat), *flat)
