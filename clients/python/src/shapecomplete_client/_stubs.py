"""The protobuf messages of the API, generated at first use from the bundled .proto.

``grpc_tools.protoc`` (grpcio-tools) compiles ``proto/shapecomplete/v1/shapecomplete.proto``
(a copy of the server's ``proto/``, shipped in the package) into a temporary folder; the
generated ``shapecomplete_pb2`` is loaded under ``shapecomplete_client._pb`` (nothing is
added to ``sys.path``, no top-level ``shapecomplete`` package appears) and the folder is
removed. Generating instead of shipping the generated code keeps it in step with
whichever protobuf runtime is installed. The service stubs are not needed: the gRPC
client calls the methods by name with the messages' (de)serializers.
"""

import importlib.util
import os
import sys
import tempfile
import threading
from types import ModuleType
from typing import Optional

PROTO_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "proto")
PROTO = "shapecomplete/v1/shapecomplete.proto"
MODULE = "shapecomplete_client._pb"

_lock = threading.Lock()
_module: Optional[ModuleType] = None


def load() -> ModuleType:
    """The generated ``shapecomplete_pb2`` module (generated once per process)."""
    global _module
    with _lock:
        if _module is not None:
            return _module
        try:
            from grpc_tools import protoc
        except ImportError as e:
            raise ImportError(
                "the gRPC client needs grpcio and grpcio-tools: "
                "pip install 'shapecomplete[grpc]'") from e
        with tempfile.TemporaryDirectory(prefix="shapecomplete-stubs-") as out:
            rc = protoc.main(["grpc_tools.protoc", f"-I{PROTO_ROOT}", f"--python_out={out}", PROTO])
            if rc != 0:
                raise RuntimeError(f"grpc_tools.protoc failed ({rc}) on {PROTO_ROOT}/{PROTO}")
            path = os.path.join(out, "shapecomplete", "v1", "shapecomplete_pb2.py")
            spec = importlib.util.spec_from_file_location(MODULE, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[MODULE] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[MODULE]
                raise
        _module = module
        return module
