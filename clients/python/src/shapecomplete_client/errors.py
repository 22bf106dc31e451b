"""The typed errors of the client, for both protocols.

Every error carries the server's message (``str(e)`` and ``e.message``; for input errors
it starts with the offending field's path, e.g. ``frames.frames[1].pose: …``), the HTTP
status (``e.status``) or the gRPC code name (``e.code``), and, where the server said how
long to wait, ``e.retry_after`` in seconds.

    ShapecompleteError
    ├── InvalidRequest        400, 404, 405, 413, 415, 422 and other 4xx; gRPC INVALID_ARGUMENT, …
    │   └── PayloadTooLarge   413; gRPC RESOURCE_EXHAUSTED for a message over the size limit
    ├── Unauthorized          401, 403; gRPC UNAUTHENTICATED, PERMISSION_DENIED
    ├── RateLimited           429 (retry_after)
    └── ServerError           500 and other 5xx; gRPC INTERNAL, UNKNOWN, DATA_LOSS
        ├── Unavailable       503 (loading, draining, overloaded; retry_after), connection
        │                     errors; gRPC UNAVAILABLE, RESOURCE_EXHAUSTED "overloaded"
        └── Timeout           504, the client's own timeout; gRPC DEADLINE_EXCEEDED
"""

from typing import Optional


class ShapecompleteError(Exception):
    """Base class of every error the client raises for a failed request."""

    def __init__(self, message: str, *, status: Optional[int] = None,
                 code: Optional[str] = None, retry_after: Optional[float] = None,
                 request_id: Optional[str] = None):
        super().__init__(message)
        #: The server's message (or what went wrong on the client's side).
        self.message = message
        #: The HTTP status, when the server answered over HTTP.
        self.status = status
        #: The gRPC status code name (``"INVALID_ARGUMENT"``, …), for gRPC calls.
        self.code = code
        #: Seconds to wait before retrying, when the server said (``Retry-After``).
        self.retry_after = retry_after
        #: The server's id of the request (its ``x-request-id``), to find it in the logs.
        self.request_id = request_id

    def __repr__(self) -> str:
        extra = "".join(f", {n}={v!r}" for n, v in (("status", self.status), ("code", self.code),
                                                    ("retry_after", self.retry_after),
                                                    ("request_id", self.request_id))
                        if v is not None)
        return f"{type(self).__name__}({self.message!r}{extra})"


class InvalidRequest(ShapecompleteError):
    """The server refused the request itself (bad JSON, bad values, unknown fields, …)."""


class PayloadTooLarge(InvalidRequest):
    """The request is over the server's size limit (HTTP 413)."""


class Unauthorized(ShapecompleteError):
    """The API key is missing, wrong or not allowed (HTTP 401/403)."""


class RateLimited(ShapecompleteError):
    """Too many requests (HTTP 429); wait ``retry_after`` seconds."""


class ServerError(ShapecompleteError):
    """The server failed (HTTP 5xx)."""


class Unavailable(ServerError):
    """The server cannot take the request now (loading, draining, overloaded) or cannot
    be reached; retry later (``retry_after`` when the server said)."""


class Timeout(ServerError):
    """The request did not finish in time (the server's limit, HTTP 504, or the client's
    own timeout)."""


def for_http_status(status: int, message: str,
                    retry_after: Optional[float] = None,
                    request_id: Optional[str] = None) -> ShapecompleteError:
    """The error for an HTTP error answer."""
    if status in (401, 403):
        cls = Unauthorized
    elif status == 413:
        cls = PayloadTooLarge
    elif status == 429:
        cls = RateLimited
    elif status == 503:
        cls = Unavailable
    elif status == 504:
        cls = Timeout
    elif 400 <= status < 500:
        cls = InvalidRequest
    else:
        cls = ServerError
    return cls(message, status=status, retry_after=retry_after, request_id=request_id)


_GRPC_CODES = {
    "INVALID_ARGUMENT": InvalidRequest,
    "NOT_FOUND": InvalidRequest,
    "UNIMPLEMENTED": InvalidRequest,
    "OUT_OF_RANGE": InvalidRequest,
    "FAILED_PRECONDITION": InvalidRequest,
    "ALREADY_EXISTS": InvalidRequest,
    "UNAUTHENTICATED": Unauthorized,
    "PERMISSION_DENIED": Unauthorized,
    "UNAVAILABLE": Unavailable,
    "DEADLINE_EXCEEDED": Timeout,
}


def for_grpc_code(code: str, message: str) -> ShapecompleteError:
    """The error for a gRPC status (``code`` is the name, e.g. ``"INVALID_ARGUMENT"``)."""
    if code == "RESOURCE_EXHAUSTED":
        # The server says RESOURCE_EXHAUSTED both when it is overloaded ("overloaded: …")
        # and for a message over its size limit.
        if message.startswith("overloaded"):
            return Unavailable(message, code=code, retry_after=1.0)
        return PayloadTooLarge(message, code=code)
    return _GRPC_CODES.get(code, ServerError)(message, code=code)
