"""Client of the shapecomplete service: a partial 3D scan in, a complete mesh out.

    from shapecomplete_client import Client
    c = Client("http://127.0.0.1:8080")
    r = c.complete(sdf="chair.sdf", resolution=128, format="ply")
    r.save("chair.ply"); print(r.class_name, r.timings_ms)

:class:`Client` speaks HTTP with the standard library only. :class:`GrpcClient`
(``pip install 'shapecomplete[grpc]'``) speaks gRPC and streams depth frames; it is
imported on first use, so that the core needs no third-party package.
"""

__version__ = "0.1.0"

from .errors import (InvalidRequest, PayloadTooLarge, RateLimited, ServerError,  # noqa: E402
                     ShapecompleteError, Timeout, Unauthorized, Unavailable)
from .types import (FLOOR_MODES, FORMATS, Box, Completion, DepthFrame, Floor,  # noqa: E402
                    Frames, Health, Intrinsics, Mesh, Neighbour, Simplification, Tsdf,
                    WeakObservations)
from .http_client import Client  # noqa: E402

__all__ = [
    "Client", "GrpcClient", "Progress",
    "Completion", "Mesh", "Neighbour", "Floor", "WeakObservations", "Simplification", "Health",
    "Tsdf", "Box", "Frames", "DepthFrame", "Intrinsics", "FORMATS", "FLOOR_MODES",
    "ShapecompleteError", "InvalidRequest", "PayloadTooLarge", "Unauthorized",
    "RateLimited", "ServerError", "Unavailable", "Timeout",
]


def __getattr__(name: str):
    if name in ("GrpcClient", "Progress"):
        try:
            from . import grpc_client
        except ImportError as e:
            raise ImportError(
                f"shapecomplete_client.{name} needs grpcio and grpcio-tools: "
                "pip install 'shapecomplete[grpc]'") from e
        return getattr(grpc_client, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
