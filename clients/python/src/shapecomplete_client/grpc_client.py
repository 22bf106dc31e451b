"""The gRPC client (the ``[grpc]`` extra: grpcio and grpcio-tools).

It speaks ``shapecomplete.v1.ShapeCompletion`` (``proto/shapecomplete/v1/shapecomplete.proto``,
bundled) on the server's single port, and ``grpc.health.v1.Health`` for readiness.
"""

import base64
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple

import grpc

from . import _stubs
from .errors import ShapecompleteError, Unavailable, for_grpc_code
from .types import (Box, Completion, DepthFrame, Floor, Frames, Mesh, Neighbour,
                    Simplification, Tsdf, WeakObservations, flat_pose, floor_mode,
                    options_dict, read_sdf)

SERVICE = "shapecomplete.v1.ShapeCompletion"
_FORMATS = {"ply": 1, "obj": 2, "glb": 3, "usdz": 4}
_FORMAT_NAMES = {0: "ply", 1: "ply", 2: "obj", 3: "glb", 4: "usdz"}
_EMPTY = {"auto": 3, "unknown": 1, "free": 2}
_EMPTY_NAMES = {1: "unknown", 2: "free", 3: "auto"}
_CONVENTION = {"opencv": 1, "opengl": 2, "arkit": 2}
_FLOOR = {"remove": 1, "keep": 2}
_HEALTH = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


def _request_id(call: Any) -> Optional[str]:
    """The server's ``x-request-id`` of a call: in its initial metadata, or in the
    trailers of an error answered at once (a trailers-only response)."""
    for name in ("initial_metadata", "trailing_metadata"):
        get = getattr(call, name, None)
        if get is None:
            continue
        try:
            md = get()
        except Exception:  # no metadata on a call that never reached the server
            md = None
        for key, value in md or ():
            if key.lower() == "x-request-id":
                return value.decode("ascii", "replace") if isinstance(value, bytes) else value
    return None


def _error(e: grpc.RpcError) -> ShapecompleteError:
    code = e.code() if hasattr(e, "code") else None
    details = e.details() if hasattr(e, "details") else None
    name = code.name if code is not None else "UNKNOWN"
    err = for_grpc_code(name, details or str(e))
    err.request_id = _request_id(e)
    return err


def _enum(table: Dict[str, int], value: Optional[str], what: str) -> int:
    if value is None:
        return 0
    try:
        return table[value.lower()]
    except KeyError:
        raise ValueError(f"{what}: {value!r} is not one of {', '.join(table)}") from None


# grpc.health.v1 messages, encoded by hand so that grpcio-health-checking is not needed:
# HealthCheckRequest { string service = 1; }, HealthCheckResponse { enum status = 1; }.
def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _health_request(service: str) -> bytes:
    s = service.encode("utf-8")
    return b"\x0a" + _varint(len(s)) + s if s else b""


def _health_status(data: bytes) -> int:
    i = 0
    while i < len(data):
        key = data[i]
        i += 1
        value = 0
        shift = 0
        while True:
            b = data[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                break
        if key == 0x08:  # field 1, varint
            return value
        if key & 7 == 2:  # another length-delimited field: skip it
            i += value
    return 0


@dataclass
class Progress:
    """One event of :meth:`GrpcClient.complete_with_progress`: ``kind`` is ``"fused"``
    (``frames``, ``known_voxels``, ``millis``), ``"stage"`` (``stage``, ``millis``) or
    ``"result"`` (``result``)."""

    kind: str
    stage: Optional[str] = None
    millis: Optional[float] = None
    frames: Optional[int] = None
    known_voxels: Optional[int] = None
    result: Optional[Completion] = None


class GrpcClient:
    """A client of ``shapecomplete serve`` over gRPC.

    ``addr`` is ``host:port`` (an ``http://`` prefix is dropped; ``https://`` or
    ``secure=True`` uses TLS with ``root_certificates``). ``api_key`` is sent as
    ``authorization: Bearer <api_key>`` metadata; ``metadata`` is sent with every call
    too (e.g. ``{"x-request-id": "scan-42"}``, the id the server then answers with and
    logs). ``timeout`` is each call's deadline in seconds (for ``complete_frames``, the
    whole stream's). ``options`` are grpcio channel options.
    """

    def __init__(self, addr: str = "127.0.0.1:8080", api_key: Optional[str] = None,
                 timeout: float = 120.0, secure: bool = False,
                 root_certificates: Optional[bytes] = None,
                 options: Sequence[Tuple[str, Any]] = (),
                 metadata: Optional[Dict[str, str]] = None):
        if addr.startswith("https://"):
            addr, secure = addr[len("https://"):], True
        elif addr.startswith("http://"):
            addr = addr[len("http://"):]
        self.addr = addr.rstrip("/")
        self.api_key = api_key
        self.timeout = timeout
        self.metadata = dict(metadata or {})
        self.pb = _stubs.load()
        opts = [("grpc.max_receive_message_length", -1), ("grpc.max_send_message_length", -1)]
        opts += list(options)
        if secure:
            creds = grpc.ssl_channel_credentials(root_certificates=root_certificates)
            self.channel = grpc.secure_channel(self.addr, creds, options=opts)
        else:
            self.channel = grpc.insecure_channel(self.addr, options=opts)
        pb = self.pb
        m = f"/{SERVICE}/"
        self._complete = self.channel.unary_unary(
            m + "Complete", request_serializer=pb.CompleteRequest.SerializeToString,
            response_deserializer=pb.CompleteResponse.FromString)
        self._complete_frames = self.channel.stream_unary(
            m + "CompleteFrames", request_serializer=pb.FramesMessage.SerializeToString,
            response_deserializer=pb.CompleteResponse.FromString)
        self._progress = self.channel.unary_stream(
            m + "CompleteWithProgress", request_serializer=pb.CompleteRequest.SerializeToString,
            response_deserializer=pb.Progress.FromString)
        self._info = self.channel.unary_unary(
            m + "GetInfo", request_serializer=pb.GetInfoRequest.SerializeToString,
            response_deserializer=pb.ServerInfo.FromString)
        self._health = self.channel.unary_unary(
            "/grpc.health.v1.Health/Check", request_serializer=_health_request,
            response_deserializer=_health_status)

    def __repr__(self) -> str:
        return f"GrpcClient({self.addr!r})"

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> "GrpcClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _metadata(self) -> Optional[List[Tuple[str, str]]]:
        md = [(k.lower(), v) for k, v in self.metadata.items()]
        if self.api_key is not None:
            md.append(("authorization", f"Bearer {self.api_key}"))
        return md or None

    def _call(self, method: Callable[..., Any], request: Any, timeout: Optional[float]) -> Any:
        try:
            return method(request, timeout=self.timeout if timeout is None else timeout,
                          metadata=self._metadata())
        except grpc.RpcError as e:
            raise _error(e) from None

    def _call_completion(self, method: Any, request: Any, timeout: Optional[float],
                         failure: Sequence[BaseException] = ()) -> Completion:
        """A call answering a CompleteResponse, with the server's request id."""
        try:
            r, call = method.with_call(request,
                                       timeout=self.timeout if timeout is None else timeout,
                                       metadata=self._metadata())
        except grpc.RpcError as e:
            if failure:
                raise failure[0] from None
            raise _error(e) from None
        c = self._completion(r)
        c.request_id = _request_id(call)
        return c

    # -- probes and information -----------------------------------------------------

    def health(self, service: str = "", timeout: float = 10.0) -> str:
        """``grpc.health.v1.Health/Check``: ``"SERVING"``, ``"NOT_SERVING"``, …; raises
        :class:`Unavailable` when the server cannot be reached."""
        return _HEALTH.get(self._call(self._health, service, timeout), "UNKNOWN")

    def wait_ready(self, timeout: float = 300.0, interval: float = 0.5) -> None:
        """Waits until the completion service reports SERVING."""
        t0 = time.monotonic()
        last: Any = None
        while True:
            try:
                last = self.health(SERVICE, timeout=min(10.0, timeout))
                if last == "SERVING":
                    return
            except Unavailable as e:
                last = e
            if time.monotonic() - t0 > timeout:
                raise Unavailable(f"the server was not SERVING after {timeout} s (last: {last})")
            time.sleep(interval)

    def info(self, timeout: Optional[float] = None) -> Dict[str, Any]:
        """``GetInfo``: classes, resolutions, database shapes, models and limits."""
        i = self._call(self._info, self.pb.GetInfoRequest(), timeout)
        return {"classes": list(i.classes), "resolutions": list(i.resolutions),
                "database_shapes": i.database_shapes, "epn": dict(i.epn),
                "classifier": dict(i.classifier), "max_message_bytes": i.max_message_bytes,
                "max_frames": i.max_frames, "max_k": i.max_k,
                "max_concurrent": i.max_concurrent, "queue": i.queue,
                "timeout_secs": i.timeout_secs}

    # -- messages ---------------------------------------------------------------------

    def _options(self, **kw: Any) -> Any:
        o = options_dict(**kw)
        if "format" in o:
            o["format"] = _enum(_FORMATS, o["format"], "format")
        return self.pb.Options(**o)

    def _box(self, b: Any) -> Any:
        box = Box.coerce(b)
        if box is None:
            return None
        j = box.to_json()
        return self.pb.WorldBox(origin=j["origin"], size=j["size"])

    def _header(self, frames: Frames) -> Any:
        pb = self.pb
        i = frames.intrinsics.to_json()
        return pb.FramesHeader(
            intrinsics=pb.Intrinsics(**i),
            depth_scale=frames.depth_scale or 0.0,
            depth_max=frames.depth_max or 0.0,
            box=self._box(frames.box),
            empty_pixels=_enum(_EMPTY, frames.empty_pixels, "empty_pixels"),
            camera_convention=_enum(_CONVENTION, frames.camera_convention, "camera_convention"),
            up=[float(v) for v in frames.up] if frames.up is not None else [],
            floor=_enum(_FLOOR, frames.floor, "frames.floor"),
            color_intrinsics=(pb.Intrinsics(**frames.color_intrinsics.to_json())
                              if frames.color_intrinsics is not None else None),
            depth_to_color=(flat_pose(frames.depth_to_color)
                            if frames.depth_to_color is not None else []),
        )

    def _frame(self, f: DepthFrame) -> Any:
        kind, data = f.encoded()
        extra = {"color": bytes(f.color)} if f.color is not None else {}
        return self.pb.DepthFrame(pose=flat_pose(f.pose), **{f"depth_{kind}": data}, **extra)

    def _request(self, sdf: Any, frames: Any, box: Any, options: Any,
                 floor: Optional[str] = None) -> Any:
        pb = self.pb
        floor = floor_mode(floor)
        if (sdf is None) == (frames is None):
            raise ValueError("give either sdf or frames")
        if frames is not None:
            if floor is not None:
                raise ValueError("floor: give the floor policy of depth frames in Frames.floor")
            if isinstance(frames, dict):
                frames = Frames.from_json(frames)
            msg = pb.Frames(header=self._header(frames),
                            frames=[self._frame(f) for f in frames.frames])
            return pb.CompleteRequest(frames=msg, options=options)
        if isinstance(sdf, (str, os.PathLike, bytes, bytearray, memoryview)) and box is None:
            return pb.CompleteRequest(sdf_file=read_sdf(sdf), options=options,
                                      floor=_enum(_FLOOR, floor, "floor"))
        if isinstance(sdf, dict):
            t = Tsdf(base64.b64decode(sdf["data_base64"]), sdf["dims"], box or sdf.get("box"))
            if floor is None:
                floor = floor_mode(sdf.get("floor"), "tsdf.floor")
        elif isinstance(sdf, Tsdf):
            t = Tsdf(sdf.data, sdf.dims, box if box is not None else sdf.box)
        elif isinstance(sdf, (str, os.PathLike, bytes, bytearray, memoryview)):
            t = Tsdf.from_sdf_file(sdf, box=box)
        else:
            t = Tsdf.from_values(sdf, box=box)
        return pb.CompleteRequest(
            tsdf=pb.Tsdf(dims=list(t.dims), data=bytes(t.data), box=self._box(t.box)),
            options=options, floor=_enum(_FLOOR, floor, "floor"))

    def _completion(self, r: Any) -> Completion:
        def mesh(m: Any) -> Mesh:
            return Mesh(_FORMAT_NAMES.get(m.format, str(m.format)), m.content_type, m.data,
                        m.vertices, m.triangles)

        timings = {t.stage: t.millis for t in r.timings}
        timings["total"] = r.total_millis
        floor = None
        if r.HasField("floor"):
            f = r.floor
            floor = Floor(list(f.normal) + [f.offset], f.tolerance, f.removed_points,
                          height=f.height, changed_voxels=f.changed_voxels)
        simplification = None
        if r.HasField("simplification"):
            s = r.simplification
            simplification = Simplification(
                s.max_triangles, s.max_error, s.triangles_before, s.triangles_after,
                s.vertices_before, s.vertices_after, s.error, s.error_absolute, s.reached)
        box = None
        if r.HasField("estimated_box"):
            box = Box(list(r.estimated_box.origin), list(r.estimated_box.size))
        m = mesh(r.mesh)
        return Completion(
            mesh=m.data, format=m.format, content_type=m.content_type,
            resolution=r.resolution, vertices=m.vertices, triangles=m.triangles,
            class_name=r.class_name,
            class_probabilities={c.class_name: c.probability for c in r.class_probabilities},
            timings_ms=timings,
            neighbours=[Neighbour(n.index, n.id, n.class_name, n.distance,
                                  mesh(n.mesh) if n.HasField("mesh") else None)
                        for n in r.neighbours],
            known_voxels=r.known_voxels, frames=r.frames, floor_removed=r.floor_removed,
            floor=floor, estimated_box=box,
            empty_pixels=(_EMPTY_NAMES.get(r.empty_pixels.applied)
                          if r.HasField("empty_pixels") else None),
            weak_observations=[WeakObservations(w.level, w.components, w.voxels)
                               for w in r.weak_observations],
            coarse_mesh=mesh(r.coarse_mesh) if r.HasField("coarse_mesh") else None,
            input_mesh=mesh(r.input_mesh) if r.HasField("input_mesh") else None,
            raw=r,
            simplification=simplification,
        )

    # -- completion -------------------------------------------------------------------

    def complete(self, sdf: Any = None, *, frames: Any = None, box: Any = None,
                 format: Optional[str] = None, resolution: Optional[int] = None,
                 include_coarse: Optional[bool] = None,
                 include_neighbours: Optional[bool] = None,
                 include_input: Optional[bool] = None, k: Optional[int] = None,
                 max_triangles: Optional[int] = None,
                 max_simplify_error: Optional[float] = None,
                 floor: Optional[str] = None,
                 timeout: Optional[float] = None) -> Completion:
        """``Complete``: one request; the inputs and options are those of
        :meth:`shapecomplete_client.Client.complete` (a ``.sdf`` file's bytes go in
        ``sdf_file``; ``floor``, for ``sdf`` only, goes in ``CompleteRequest.floor``)."""
        options = self._options(format=format, resolution=resolution,
                                include_coarse=include_coarse,
                                include_neighbours=include_neighbours,
                                include_input=include_input, k=k, max_triangles=max_triangles,
                                max_simplify_error=max_simplify_error)
        req = self._request(sdf, frames, box, options, floor)
        return self._call_completion(self._complete, req, timeout)

    def complete_frames(self, frames: Frames, *, format: Optional[str] = None,
                        resolution: Optional[int] = None,
                        include_coarse: Optional[bool] = None,
                        include_neighbours: Optional[bool] = None,
                        include_input: Optional[bool] = None, k: Optional[int] = None,
                        max_triangles: Optional[int] = None,
                        max_simplify_error: Optional[float] = None,
                        timeout: Optional[float] = None) -> Completion:
        """``CompleteFrames``: streams ``frames.frames`` one message per frame (the
        iterable is consumed lazily, so frames can be produced while the server fuses
        the earlier ones); the completion comes back when the iterable is exhausted.
        ``frames.box`` is required (the server fuses as frames arrive). An exception
        raised by the iterable cancels the call and is re-raised as it is. The options
        are those of :meth:`complete`; the floor policy is ``frames.floor``."""
        if isinstance(frames, dict):
            frames = Frames.from_json(frames)
        pb = self.pb
        start = pb.FramesStart(header=self._header(frames), options=self._options(
            format=format, resolution=resolution, include_coarse=include_coarse,
            include_neighbours=include_neighbours, include_input=include_input, k=k,
            max_triangles=max_triangles, max_simplify_error=max_simplify_error))

        failure: List[BaseException] = []

        def messages() -> Iterator[Any]:
            try:
                yield pb.FramesMessage(start=start)
                for f in frames.frames:
                    yield pb.FramesMessage(frame=self._frame(f))
            except Exception as e:  # grpcio would only say "Exception iterating requests!"
                failure.append(e)
                raise

        return self._call_completion(self._complete_frames, messages(), timeout, failure)

    def complete_with_progress(self, sdf: Any = None, *, frames: Any = None, box: Any = None,
                               format: Optional[str] = None, resolution: Optional[int] = None,
                               include_coarse: Optional[bool] = None,
                               include_neighbours: Optional[bool] = None,
                               include_input: Optional[bool] = None, k: Optional[int] = None,
                               max_triangles: Optional[int] = None,
                               max_simplify_error: Optional[float] = None,
                               floor: Optional[str] = None,
                               timeout: Optional[float] = None) -> Iterable[Progress]:
        """``CompleteWithProgress``: yields a ``fused`` event (depth frames only), one
        ``stage`` event per pipeline stage as it finishes (``floor`` first for a TSDF
        whose floor is looked for, ``optimize`` last), then the ``result``. The inputs
        and options are those of :meth:`complete`."""
        options = self._options(format=format, resolution=resolution,
                                include_coarse=include_coarse,
                                include_neighbours=include_neighbours,
                                include_input=include_input, k=k, max_triangles=max_triangles,
                                max_simplify_error=max_simplify_error)
        # Built here, so that a bad argument raises at the call, not at the first event.
        req = self._request(sdf, frames, box, options, floor)
        return self._events(req, timeout)

    def _events(self, req: Any, timeout: Optional[float]) -> Iterator[Progress]:
        try:
            events = self._progress(req, timeout=self.timeout if timeout is None else timeout,
                                    metadata=self._metadata())
            for e in events:
                kind = e.WhichOneof("event")
                if kind == "fused":
                    yield Progress("fused", millis=e.fused.millis, frames=e.fused.frames,
                                   known_voxels=e.fused.known_voxels)
                elif kind == "stage":
                    yield Progress("stage", stage=e.stage.stage, millis=e.stage.millis)
                elif kind == "result":
                    result = self._completion(e.result)
                    result.request_id = _request_id(events)
                    yield Progress("result", result=result)
        except grpc.RpcError as e:
            raise _error(e) from None
