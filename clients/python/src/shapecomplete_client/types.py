"""Request and answer types shared by the HTTP and the gRPC client (standard library only).

Conventions (the server's, see docs/openapi.yaml): grids are dense, dims ``[X, Y, Z]``,
x fastest (``index = (z * Y + y) * X + x``); a partial scan is a 32³ truncated signed
distance field in voxel units (positive = observed free space, 0 = surface, negative or
``-inf`` = unknown). Depth frames are 16-bit (``raw / depth_scale`` metres) or float32
metres, with pinhole intrinsics in pixels and a row-major 4×4 camera-to-world pose.
"""

import base64
import math
import os
import struct
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

#: The mesh encodings the server offers.
FORMATS = ("ply", "obj", "glb", "usdz")

PathLike = Union[str, "os.PathLike[str]"]


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _is_array(x: Any) -> bool:
    """Duck-typed numpy array (the client does not import numpy)."""
    return hasattr(x, "astype") and hasattr(x, "tobytes") and hasattr(x, "shape")


def _flatten(values: Any) -> List[Any]:
    """Nested sequences in order (the last index fastest)."""
    out: List[Any] = []

    def walk(v: Any) -> None:
        if isinstance(v, (list, tuple)):
            for x in v:
                walk(x)
        else:
            out.append(v)

    walk(values)
    return out


def pack(values: Any, kind: str) -> bytes:
    """Little-endian bytes of ``values`` as ``kind`` (``"f"`` f32, ``"H"`` u16).

    ``values`` is bytes (taken as they are), a numpy array, or a flat or nested sequence
    of numbers; for f32, ``None`` means unknown (``-inf``).
    """
    if isinstance(values, (bytes, bytearray, memoryview)):
        return bytes(values)
    if _is_array(values):
        return values.astype("<f4" if kind == "f" else "<u2").tobytes()
    flat = _flatten(values)
    if kind == "f":
        flat = [-math.inf if v is None else float(v) for v in flat]
    return struct.pack("<%d%s" % (len(flat), kind), *flat)


def _triple(v: Sequence[float], what: str) -> List[float]:
    v = [float(x) for x in v]
    if len(v) != 3:
        raise ValueError(f"{what}: needs 3 values, got {len(v)}")
    return v


@dataclass
class Box:
    """An axis-aligned world box (the 32³ grid covers the cube of its largest side,
    centred on it); meshes then come back in these world units."""

    origin: Sequence[float]
    size: Sequence[float]

    def to_json(self) -> Dict[str, List[float]]:
        return {"origin": _triple(self.origin, "box.origin"), "size": _triple(self.size, "box.size")}

    @classmethod
    def coerce(cls, b: Any) -> Optional["Box"]:
        """A Box from a Box, ``{"origin", "size"}`` or ``(origin, size)``."""
        if b is None or isinstance(b, Box):
            return b
        if isinstance(b, dict):
            return cls(b["origin"], b["size"])
        origin, size = b
        return cls(origin, size)


@dataclass
class Tsdf:
    """A partial scan: ``data`` is X·Y·Z little-endian f32, x fastest (``-inf`` unknown)."""

    data: bytes
    dims: Sequence[int] = (32, 32, 32)
    box: Optional[Box] = None

    def __post_init__(self) -> None:
        self.box = Box.coerce(self.box)

    @classmethod
    def from_values(cls, values: Any, dims: Optional[Sequence[int]] = None,
                    box: Any = None) -> "Tsdf":
        """From nested sequences indexed ``[z][y][x]`` (so that x is fastest; a numpy
        array of shape ``(Z, Y, X)``), or a flat sequence with ``dims`` ``[X, Y, Z]``.
        ``None`` values mean unknown."""
        if dims is None:
            if _is_array(values):
                z, y, x = values.shape
            else:
                z = len(values)
                y = len(values[0])
                x = len(values[0][0])
            dims = (x, y, z)
        return cls(pack(values, "f"), tuple(int(d) for d in dims), Box.coerce(box))

    @classmethod
    def from_sdf_file(cls, sdf: Union[PathLike, bytes], box: Any = None) -> "Tsdf":
        """From a ``.sdf`` file (a path or its bytes): three little-endian u64 dims, then
        the little-endian f32 voxels."""
        raw = read_sdf(sdf)
        if len(raw) < 24:
            raise ValueError(f"not a .sdf file: {len(raw)} bytes, shorter than its header")
        dims = struct.unpack_from("<3Q", raw)
        return cls(raw[24:], tuple(dims), Box.coerce(box))

    def to_sdf_file(self) -> bytes:
        """The bytes of the equivalent ``.sdf`` file."""
        return struct.pack("<3Q", *self.dims) + bytes(self.data)

    def to_json(self) -> Dict[str, Any]:
        doc: Dict[str, Any] = {"dims": [int(d) for d in self.dims], "data_base64": b64(self.data)}
        if self.box is not None:
            doc["box"] = self.box.to_json()
        return doc


def read_sdf(sdf: Union[PathLike, bytes]) -> bytes:
    """The bytes of a ``.sdf`` file given by path or as bytes."""
    if isinstance(sdf, (bytes, bytearray, memoryview)):
        return bytes(sdf)
    with open(os.fspath(sdf), "rb") as f:
        return f.read()


@dataclass
class Intrinsics:
    """Pinhole intrinsics in pixels (origin at the top-left pixel, v down)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def to_json(self) -> Dict[str, Any]:
        return {"width": int(self.width), "height": int(self.height), "fx": float(self.fx),
                "fy": float(self.fy), "cx": float(self.cx), "cy": float(self.cy)}


def flat_pose(pose: Any) -> List[float]:
    """16 row-major floats from a flat sequence, a 4×4 nested one or a numpy array."""
    if _is_array(pose):
        pose = pose.tolist()
    return [float(v) for v in _flatten(pose)]


@dataclass
class DepthFrame:
    """One depth image and its camera-to-world pose (row-major 4×4, rigid; 16 values or
    nested 4×4). Give exactly one of:

    * ``depth_png``: the bytes of a 16-bit grayscale PNG of width × height;
    * ``depth_u16``: width · height raw depths (``raw / depth_scale`` metres; 0 = no
      reading), row-major, as little-endian bytes or a (nested) sequence or numpy array;
    * ``depth_f32``: width · height metres (ARKit), as little-endian f32 bytes or values.

    ``color``: optionally, the bytes of a PNG or JPEG colour image of the frame (of the
    colour camera's size, :attr:`Frames.color_intrinsics`, else the depth size); every
    frame of a request carries one, or none does. The answer's mesh then has vertex
    colours.
    """

    pose: Any
    depth_png: Optional[bytes] = None
    depth_u16: Any = None
    depth_f32: Any = None
    color: Optional[bytes] = None

    def __post_init__(self) -> None:
        given = [n for n in ("depth_png", "depth_u16", "depth_f32") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError("DepthFrame: give exactly one of depth_png, depth_u16 and depth_f32"
                             f" (got {', '.join(given) or 'none'})")

    @classmethod
    def from_png_file(cls, path: PathLike, pose: Any) -> "DepthFrame":
        with open(os.fspath(path), "rb") as f:
            return cls(pose=pose, depth_png=f.read())

    def encoded(self) -> Tuple[str, bytes]:
        """(``"png"`` | ``"u16"`` | ``"f32"``, the bytes)."""
        if self.depth_png is not None:
            return "png", bytes(self.depth_png)
        if self.depth_u16 is not None:
            return "u16", pack(self.depth_u16, "H")
        return "f32", pack(self.depth_f32, "f")

    def to_json(self) -> Dict[str, Any]:
        kind, data = self.encoded()
        doc = {f"depth_{kind}_base64": b64(data), "pose": flat_pose(self.pose)}
        if self.color is not None:
            doc["color_base64"] = b64(bytes(self.color))
        return doc


@dataclass
class Frames:
    """Depth frames of one object and what they share.

    ``frames`` may be any iterable of :class:`DepthFrame`; the gRPC client's
    ``complete_frames`` streams it lazily (a generator reading a camera works), the
    HTTP client sends it in one request. ``box`` is required for streaming; without it
    ``complete`` estimates it from the points. ``empty_pixels``: ``"auto"`` (default:
    free for a segmented object, unknown when the frames saw a background),
    ``"unknown"`` or ``"free"``; ``camera_convention``: ``"opencv"`` (default), ``"opengl"`` or
    ``"arkit"``; ``up``: the world's up axis (default ``[0, 1, 0]``); ``floor``:
    ``"remove"`` (default) or ``"keep"``. ``None`` leaves the server's default.
    ``color_intrinsics`` and ``depth_to_color`` (row-major 4×4, depth camera to colour
    camera, in the camera convention's axes) describe a colour camera that is not the
    depth camera; leave them ``None`` for colour registered to depth.
    """

    intrinsics: Intrinsics
    frames: Iterable[DepthFrame]
    depth_scale: Optional[float] = None
    depth_max: Optional[float] = None
    box: Any = None
    empty_pixels: Optional[str] = None
    camera_convention: Optional[str] = None
    up: Optional[Sequence[float]] = None
    floor: Optional[str] = None
    color_intrinsics: Optional[Intrinsics] = None
    depth_to_color: Any = None

    def header_json(self) -> Dict[str, Any]:
        doc: Dict[str, Any] = {"intrinsics": self.intrinsics.to_json()}
        for name in ("depth_scale", "depth_max"):
            v = getattr(self, name)
            if v is not None:
                doc[name] = float(v)
        box = Box.coerce(self.box)
        if box is not None:
            doc["box"] = box.to_json()
        for name in ("empty_pixels", "camera_convention"):
            v = getattr(self, name)
            if v is not None:
                doc[name] = v
        floor = floor_mode(self.floor, "frames.floor")
        if floor is not None:
            doc["floor"] = floor
        if self.up is not None:
            doc["up"] = [float(v) for v in self.up]
        if self.color_intrinsics is not None:
            doc["color_intrinsics"] = self.color_intrinsics.to_json()
        if self.depth_to_color is not None:
            doc["depth_to_color"] = flat_pose(self.depth_to_color)
        return doc

    def to_json(self) -> Dict[str, Any]:
        doc = self.header_json()
        doc["frames"] = [f.to_json() for f in self.frames]
        return doc

    @classmethod
    def from_json(cls, doc: Dict[str, Any]) -> "Frames":
        """From the server's JSON form (``docs/openapi.yaml``, schema ``Frames``)."""
        known = {"intrinsics", "frames", "depth_scale", "depth_max", "box", "empty_pixels",
                 "camera_convention", "up", "floor", "color_intrinsics", "depth_to_color"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"frames: unknown fields {unknown}")
        frames = []
        for n, f in enumerate(doc["frames"]):
            depth = {}
            for kind in ("png", "u16", "f32"):
                if f"depth_{kind}_base64" in f:
                    depth[f"depth_{kind}"] = base64.b64decode(f[f"depth_{kind}_base64"])
            if "color_base64" in f:
                depth["color"] = base64.b64decode(f["color_base64"])
            extra = sorted(set(f) - {"pose", "depth_png_base64", "depth_u16_base64",
                                     "depth_f32_base64", "color_base64"})
            if extra:
                raise ValueError(f"frames.frames[{n}]: unknown fields {extra}")
            frames.append(DepthFrame(pose=f["pose"], **depth))
        rest = {k: doc[k] for k in known - {"intrinsics", "frames", "color_intrinsics"}
                if k in doc}
        if "color_intrinsics" in doc:
            rest["color_intrinsics"] = Intrinsics(**doc["color_intrinsics"])
        return cls(intrinsics=Intrinsics(**doc["intrinsics"]), frames=frames, **rest)


# ---------------------------------------------------------------------------------------
# Answers


@dataclass
class Mesh:
    """An encoded mesh."""

    format: str
    content_type: str
    data: bytes
    vertices: int
    triangles: int

    @classmethod
    def from_json(cls, m: Optional[Dict[str, Any]]) -> Optional["Mesh"]:
        if m is None:
            return None
        return cls(m["format"], m["content_type"], base64.b64decode(m["data_base64"]),
                   int(m["vertices"]), int(m["triangles"]))

    def save(self, path: PathLike) -> None:
        with open(os.fspath(path), "wb") as f:
            f.write(self.data)


@dataclass
class Neighbour:
    """A retrieved database shape (its mesh with ``include_neighbours``)."""

    index: int
    id: str
    class_name: str
    distance: float
    mesh: Optional[Mesh] = None


@dataclass
class WeakObservations:
    """What the server's capture stage turned unknown at one level of a capture (depth
    frames): ``components`` small isolated pieces of fused surface (a sensor's strays),
    ``voxels`` their voxels, at grid side ``level`` (32, 64 or 128)."""

    level: int
    components: int
    voxels: int

    @classmethod
    def from_json(cls, w: Dict[str, Any]) -> "WeakObservations":
        return cls(int(w["level"]), int(w["components"]), int(w["voxels"]))


@dataclass
class Floor:
    """The floor the server found and removed: before fusion for depth frames, from the
    grid for a TSDF.

    ``plane`` is ``[nx, ny, nz, d]`` with ``n · p + d = 0`` in the client's world (for a
    TSDF without a box, the object frame [0, 32]³, y up); ``n`` is the up axis.
    ``tolerance``: readings up to this far above the plane (metres) counted as floor; for
    a TSDF, the half thickness of the contact layer removed with it. ``removed_points``:
    readings dropped over all frames (0 for a TSDF). ``height``: the plane's height along
    up (``-d``; taken from ``plane`` when not given). ``changed_voxels``: TSDF voxels
    changed to free space or unknown (0 for depth frames).
    """

    plane: List[float]
    tolerance: float
    removed_points: int
    height: Optional[float] = None
    changed_voxels: int = 0

    def __post_init__(self) -> None:
        if self.height is None and len(self.plane) == 4:
            self.height = -float(self.plane[3])

    @classmethod
    def from_json(cls, f: Optional[Dict[str, Any]]) -> Optional["Floor"]:
        if f is None:
            return None
        height = f.get("height")
        return cls([float(v) for v in f["plane"]], float(f["tolerance"]),
                   int(f["removed_points"]), None if height is None else float(height),
                   int(f.get("changed_voxels", 0)))


@dataclass
class Simplification:
    """What the simplification of the completed mesh did (with ``max_triangles``).

    ``max_triangles``: the budget asked for; ``max_error``: the error bound used
    (relative to the mesh's extent); ``triangles_before`` / ``vertices_before``: the
    marching-cubes mesh; ``triangles_after`` / ``vertices_after``: the returned mesh;
    ``error``: the surface's deviation relative to the mesh's extent (0: nothing
    collapsed), ``error_absolute`` the same in the mesh's units (world units with a box,
    else the object frame); ``reached``: whether the mesh fits the budget (``False`` when
    the error bound stopped the simplification first).
    """

    max_triangles: int
    max_error: float
    triangles_before: int
    triangles_after: int
    vertices_before: int
    vertices_after: int
    error: float
    error_absolute: float
    reached: bool

    @classmethod
    def from_json(cls, s: Optional[Dict[str, Any]]) -> Optional["Simplification"]:
        if s is None:
            return None
        return cls(int(s["max_triangles"]), float(s["max_error"]), int(s["triangles_before"]),
                   int(s["triangles_after"]), int(s["vertices_before"]),
                   int(s["vertices_after"]), float(s["error"]), float(s["error_absolute"]),
                   bool(s["reached"]))


@dataclass
class Completion:
    """The answer of a completion.

    ``mesh`` is the encoded mesh (``format``: ply, obj, glb or usdz); ``timings_ms`` maps each
    stage that ran, in order (``fuse`` for depth frames or ``floor`` for a TSDF whose
    floor was looked for, ``heading``, ``classify``, ``predict``, ``retrieve``,
    ``synthesize_64``, ``synthesize_128``, ``mesh``, ``heading_restore``, and always
    ``optimize`` last), and ``total`` to milliseconds on the server. ``floor_removed``
    and ``floor`` say whether a floor was found and removed (depth frames and TSDFs);
    ``empty_pixels`` what the server took depth pixels without a reading for
    (``"free"`` or ``"unknown"``; ``None`` for a TSDF); ``weak_observations`` per level
    fused what the capture stage did not keep as seen surface (empty for a TSDF);
    ``simplification`` is set when ``max_triangles`` was given.
    """

    mesh: bytes
    format: str
    content_type: str
    resolution: int
    vertices: int
    triangles: int
    class_name: str
    class_probabilities: Dict[str, float]
    timings_ms: Dict[str, float]
    neighbours: List[Neighbour]
    known_voxels: int
    frames: int
    floor_removed: bool = False
    floor: Optional[Floor] = None
    estimated_box: Optional[Box] = None
    empty_pixels: Optional[str] = None
    weak_observations: List[WeakObservations] = field(default_factory=list)
    coarse_mesh: Optional[Mesh] = None
    input_mesh: Optional[Mesh] = None
    #: The server's answer as it came (the JSON document, or the protobuf message).
    raw: Any = field(default=None, repr=False)
    #: What the simplification did (with ``max_triangles``), else ``None``.
    simplification: Optional[Simplification] = None
    #: The server's id of the request (its ``x-request-id``), to find it in the logs.
    request_id: Optional[str] = None

    @property
    def total_ms(self) -> float:
        return self.timings_ms.get("total", 0.0)

    def save(self, path: PathLike) -> None:
        """Writes the mesh to ``path``."""
        with open(os.fspath(path), "wb") as f:
            f.write(self.mesh)

    @classmethod
    def from_json(cls, r: Dict[str, Any], request_id: Optional[str] = None) -> "Completion":
        """From the JSON answer of ``POST /v1/complete`` (``request_id``: its
        ``x-request-id`` header)."""
        mesh = Mesh.from_json(r["mesh"])
        assert mesh is not None
        floor = r.get("floor")
        box = r.get("estimated_box")
        return cls(
            mesh=mesh.data,
            format=r["format"],
            content_type=mesh.content_type,
            resolution=int(r["resolution"]),
            vertices=mesh.vertices,
            triangles=mesh.triangles,
            class_name=r["class"],
            class_probabilities={k: float(v) for k, v in r["class_probabilities"].items()},
            timings_ms={k: float(v) for k, v in r["timings_ms"].items() if v is not None},
            neighbours=[Neighbour(int(n["index"]), n["id"], n["class"], float(n["distance"]),
                                  Mesh.from_json(n.get("mesh"))) for n in r["neighbours"]],
            known_voxels=int(r["known_voxels"]),
            frames=int(r["frames"]),
            floor_removed=bool(r.get("floor_removed", False)),
            floor=Floor.from_json(floor),
            estimated_box=None if box is None else Box(box["origin"], box["size"]),
            empty_pixels=(r.get("empty_pixels") or {}).get("applied"),
            weak_observations=[WeakObservations.from_json(w)
                               for w in r.get("weak_observations") or []],
            coarse_mesh=Mesh.from_json(r.get("coarse_mesh")),
            input_mesh=Mesh.from_json(r.get("input_mesh")),
            raw=r,
            simplification=Simplification.from_json(r.get("simplification")),
            request_id=request_id,
        )


@dataclass
class Health:
    """The server's health: ``status`` is ``ready``, ``loading``, ``draining`` or
    ``failed`` (then ``error`` says why)."""

    live: bool
    ready: bool
    status: str
    error: Optional[str] = None


#: The floor policies of a scan (``floor=`` of ``complete``, ``Frames.floor``).
FLOOR_MODES = ("remove", "keep")


def floor_mode(floor: Optional[str], what: str = "floor") -> Optional[str]:
    """``floor`` checked and in lower case (``None`` stays ``None``: the server's default,
    remove); raises ``ValueError`` for anything but ``"remove"`` or ``"keep"``."""
    if floor is None:
        return None
    if not isinstance(floor, str) or floor.lower() not in FLOOR_MODES:
        raise ValueError(f"{what}: {floor!r} is not one of {', '.join(FLOOR_MODES)}")
    return floor.lower()


def options_dict(format: Optional[str] = None, resolution: Optional[int] = None,
                 include_coarse: Optional[bool] = None,
                 include_neighbours: Optional[bool] = None,
                 include_input: Optional[bool] = None, k: Optional[int] = None,
                 max_triangles: Optional[int] = None,
                 max_simplify_error: Optional[float] = None) -> Dict[str, Any]:
    """The completion options that were given (``None`` = the server's default: ply,
    resolution 128, k 3, nothing extra, no simplification). The server checks the
    values; ``max_simplify_error`` without ``max_triangles`` raises ``ValueError`` here
    (the server would refuse it)."""
    if max_simplify_error is not None and max_triangles is None:
        raise ValueError("max_simplify_error: only applies with max_triangles")
    given = {"format": format, "resolution": resolution, "include_coarse": include_coarse,
             "include_neighbours": include_neighbours, "include_input": include_input, "k": k,
             "max_triangles": None if max_triangles is None else int(max_triangles),
             "max_simplify_error": (None if max_simplify_error is None
                                    else float(max_simplify_error))}
    return {name: v for name, v in given.items() if v is not None}
