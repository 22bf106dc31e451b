"""The HTTP client, on the standard library only (urllib)."""

import http.client
import json
import os
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Dict, Mapping, Optional, Tuple, Union

from . import __version__
from .errors import ServerError, ShapecompleteError, Timeout, Unavailable, for_http_status
from .types import Box, Completion, Frames, Health, Tsdf, floor_mode, options_dict, read_sdf


def _retry_after(headers: Any) -> Optional[float]:
    v = headers.get("Retry-After") if headers is not None else None
    if v is None:
        return None
    try:
        return float(v)
    except ValueError:
        return None  # an HTTP date: not sent by this server


def _error_message(body: bytes, fallback: str) -> str:
    """The server's ``{"error": …}`` message, or the body's text."""
    try:
        doc = json.loads(body)
        if isinstance(doc, dict) and isinstance(doc.get("error"), str):
            return doc["error"]
    except ValueError:
        pass
    text = body.decode("utf-8", "replace").strip()
    return text or fallback


class Client:
    """A client of ``shapecomplete serve`` over HTTP.

    ``url`` is the server's base URL (``http://host:8080``; a bare ``host:port`` means
    http). ``api_key`` is sent as ``Authorization: Bearer <api_key>``. ``timeout`` is
    the time limit of each request in seconds (connecting and reading).
    """

    def __init__(self, url: str = "http://127.0.0.1:8080", api_key: Optional[str] = None,
                 timeout: float = 120.0, headers: Optional[Mapping[str, str]] = None):
        if "://" not in url:
            url = "http://" + url
        self.url = url.rstrip("/")
        self.api_key = api_key
        self.timeout = timeout
        self.headers = dict(headers or {})

    def __repr__(self) -> str:
        return f"Client({self.url!r})"

    # -- transport ------------------------------------------------------------------

    def _request(self, method: str, path: str, body: Optional[bytes] = None,
                 headers: Optional[Mapping[str, str]] = None,
                 query: Optional[Dict[str, Any]] = None,
                 timeout: Optional[float] = None,
                 accept_status: Tuple[int, ...] = ()) -> Tuple[int, Any, bytes]:
        url = self.url + path
        if query:
            url += "?" + urllib.parse.urlencode(query)
        h = {"User-Agent": f"shapecomplete-python/{__version__}"}
        h.update(self.headers)
        if self.api_key is not None:
            h["Authorization"] = f"Bearer {self.api_key}"
        h.update(headers or {})
        req = urllib.request.Request(url, data=body, headers=h, method=method)
        limit = self.timeout if timeout is None else timeout
        try:
            with urllib.request.urlopen(req, timeout=limit) as r:
                return r.status, r.headers, r.read()
        except urllib.error.HTTPError as e:
            data = e.read()
            if e.code in accept_status:
                return e.code, e.headers, data
            raise for_http_status(e.code, _error_message(data, f"HTTP {e.code} {e.reason}"),
                                  _retry_after(e.headers),
                                  e.headers.get("x-request-id") if e.headers else None) from None
        except (socket.timeout, TimeoutError) as e:
            raise Timeout(f"{method} {url}: no answer within {limit} s ({e})") from None
        except urllib.error.URLError as e:
            if isinstance(e.reason, (socket.timeout, TimeoutError)):
                raise Timeout(f"{method} {url}: no answer within {limit} s") from None
            raise Unavailable(f"{method} {url}: cannot reach the server: {e.reason}") from None
        except (OSError, http.client.HTTPException) as e:
            raise Unavailable(f"{method} {url}: the connection failed: {e}") from None

    def _json(self, method: str, path: str, **kw: Any) -> Any:
        return self._json_with_headers(method, path, **kw)[0]

    def _json_with_headers(self, method: str, path: str, **kw: Any) -> Tuple[Any, Any]:
        _, headers, body = self._request(method, path, **kw)
        try:
            return json.loads(body), headers
        except ValueError:
            raise ServerError(f"{method} {path}: the answer is not JSON: {body[:200]!r}",
                              request_id=headers.get("x-request-id")) from None

    def _completion(self, **kw: Any) -> Completion:
        r, headers = self._json_with_headers("POST", "/v1/complete", **kw)
        return Completion.from_json(r, request_id=headers.get("x-request-id"))

    # -- probes and information -----------------------------------------------------

    def health(self) -> Health:
        """Liveness and readiness (``GET /v2/health/live`` and ``/v2/health/ready``).
        Raises :class:`Unavailable` when the server cannot be reached."""
        status, _, _ = self._request("GET", "/v2/health/live", timeout=min(self.timeout, 10))
        live = status == 200
        status, _, body = self._request("GET", "/v2/health/ready", accept_status=(503,),
                                        timeout=min(self.timeout, 10))
        try:
            doc = json.loads(body)
        except ValueError:
            doc = {"status": "unknown", "error": body.decode("utf-8", "replace")}
        return Health(live=live, ready=status == 200, status=doc.get("status", "unknown"),
                      error=doc.get("error"))

    def wait_ready(self, timeout: float = 300.0, interval: float = 0.5) -> Health:
        """Polls readiness until the server is ready. Raises :class:`ServerError` when
        loading the models failed, :class:`Unavailable` when it is not ready in time."""
        t0 = time.monotonic()
        last: Union[Health, ShapecompleteError, None] = None
        while True:
            try:
                last = self.health()
                if last.ready:
                    return last
                if last.status == "failed":
                    raise ServerError(f"the server failed to load: {last.error}", status=503)
            except Unavailable as e:
                last = e
            if time.monotonic() - t0 > timeout:
                raise Unavailable(f"the server was not ready after {timeout} s (last: {last})")
            time.sleep(interval)

    def models(self) -> Dict[str, Any]:
        """``GET /v1/models``: classes, resolutions, database shapes, formats and limits."""
        return self._json("GET", "/v1/models")

    def metrics(self) -> str:
        """``GET /metrics`` (Prometheus text)."""
        _, _, body = self._request("GET", "/metrics")
        return body.decode("utf-8")

    # -- completion -------------------------------------------------------------------

    def complete(self, sdf: Any = None, *, frames: Union[Frames, Dict[str, Any], None] = None,
                 box: Any = None, format: Optional[str] = None,
                 resolution: Optional[int] = None, include_coarse: Optional[bool] = None,
                 include_neighbours: Optional[bool] = None,
                 include_input: Optional[bool] = None, k: Optional[int] = None,
                 max_triangles: Optional[int] = None,
                 max_simplify_error: Optional[float] = None,
                 floor: Optional[str] = None,
                 timeout: Optional[float] = None) -> Completion:
        """Completes a partial scan (``POST /v1/complete``) and returns the mesh with the
        server's metadata.

        Give exactly one input:

        * ``sdf``: a partial scan: the path of a ``.sdf`` file or its bytes (uploaded as
          they are, ``application/octet-stream``), a :class:`Tsdf`, the server's JSON
          ``tsdf`` object (``{"dims", "data_base64"[, "box"]}``), or the voxels as nested
          sequences indexed ``[z][y][x]`` (or a numpy array of shape ``(Z, Y, X)``;
          ``None`` / ``-inf`` = unknown). ``box`` (``Box``, ``{"origin", "size"}`` or
          ``(origin, size)``) gives the scan's world box: the mesh then comes back in
          world units, else in the object frame (the cube [0, 32]³).
        * ``frames``: depth frames: a :class:`Frames`, or the server's JSON ``frames``
          object.

        Options (``None`` = the server's default): ``format`` ``ply`` | ``obj`` | ``glb`` | ``usdz``
        (default ply), ``resolution`` 32 | 64 | 128 (default 128), ``include_coarse``,
        ``include_neighbours``, ``include_input`` (extra meshes in the answer), ``k``
        (neighbours, 1..10, default 3), ``max_triangles`` (12..2000000: simplify the
        completed mesh to at most this many triangles; ``Completion.simplification``
        says what was reached) and ``max_simplify_error`` (the simplification's error
        bound relative to the mesh's extent, in (0, 1], default 0.01; only with
        ``max_triangles``).

        ``floor`` (``sdf`` only): ``"remove"`` (the server's default: a floor's sheet at
        the bottom of the grid is found and removed, reported in ``Completion.floor``)
        or ``"keep"``; anything else raises ``ValueError`` before a request is sent.
        Depth frames set theirs in ``Frames.floor``. A JSON ``tsdf`` object's own
        ``"floor"`` is used when ``floor`` is ``None``.
        """
        options = options_dict(format, resolution, include_coarse, include_neighbours,
                               include_input, k, max_triangles, max_simplify_error)
        floor = floor_mode(floor)
        headers = {"Accept": "application/json"}
        if (sdf is None) == (frames is None):
            raise ValueError("give either sdf or frames")
        if frames is not None:
            if box is not None:
                raise ValueError("box: give the box of depth frames in Frames.box")
            if floor is not None:
                raise ValueError("floor: give the floor policy of depth frames in Frames.floor")
            doc: Dict[str, Any] = {"frames": frames if isinstance(frames, dict) else frames.to_json()}
            return self._complete_json(doc, options, headers, timeout)
        if isinstance(sdf, (str, os.PathLike, bytes, bytearray, memoryview)) and box is None:
            # The .sdf file as it is; the options go in the query.
            query = {k: (str(v).lower() if isinstance(v, bool) else v) for k, v in options.items()}
            if floor is not None:
                query["floor"] = floor
            headers["Content-Type"] = "application/octet-stream"
            return self._completion(body=read_sdf(sdf), headers=headers, query=query,
                                    timeout=timeout)
        if isinstance(sdf, dict):
            tsdf = dict(sdf)
            if box is not None:
                tsdf["box"] = Box.coerce(box).to_json()
        elif isinstance(sdf, Tsdf):
            tsdf = Tsdf(sdf.data, sdf.dims, box if box is not None else sdf.box).to_json()
        elif isinstance(sdf, (str, os.PathLike, bytes, bytearray, memoryview)):
            tsdf = Tsdf.from_sdf_file(sdf, box=box).to_json()
        else:
            tsdf = Tsdf.from_values(sdf, box=box).to_json()
        if floor is not None:
            tsdf["floor"] = floor
        return self._complete_json({"tsdf": tsdf}, options, headers, timeout)

    def _complete_json(self, doc: Dict[str, Any], options: Dict[str, Any],
                       headers: Dict[str, str], timeout: Optional[float]) -> Completion:
        if options:
            doc["options"] = options
        headers = dict(headers, **{"Content-Type": "application/json"})
        body = json.dumps(doc, allow_nan=False).encode("utf-8")
        return self._completion(body=body, headers=headers, timeout=timeout)
