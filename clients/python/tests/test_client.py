#!/usr/bin/env python3
"""Tests of the shapecomplete_client package (installed: pip install './clients/python[grpc]').

Against a REAL ``shapecomplete serve`` at --addr: health and models, TSDF completions
(a .sdf path uploaded as it is, its bytes, nested lists with a world box) in PLY, OBJ
and GLB with the extra meshes, depth-frame completions over HTTP, typed errors carrying
the server's messages (bad options, a truncated .sdf, a non-rigid pose, the client's
timeout, an unreachable server), max_triangles (a mesh within the budget and its
simplification report), a floor slab added under the scan's object (removed and
reported by default, kept with floor="keep"), request ids on answers and errors, the
READMEs' Python examples, and over gRPC: health, GetInfo, CompleteFrames streaming a
generator of frames, Complete, CompleteWithProgress, the same max_triangles, floor and
request-id checks, and INVALID_ARGUMENT as InvalidRequest. Without a server: the
encoders, the floor slab, the error mapping, the client-side checks (a bad floor= raises
ValueError before any request), the Authorization header, the new options on the wire
and the 401 / 429 / 500 answers (a local stand-in server), and that the bundled .proto
is the server's.

    python3 clients/python/tests/test_client.py --addr 127.0.0.1:8080 --sdf chair.sdf

tests/python/run.sh runs it after starting a server. Exit status 0 when all pass.
"""

import argparse
import http.server
import json
import math
import os
import socket
import struct
import sys
import tempfile
import threading
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import scene  # noqa: E402

import shapecomplete_client as sc  # noqa: E402
from shapecomplete_client import errors  # noqa: E402

ARGS = argparse.Namespace()
_FRAMES = {}


def frames_of_table(box=True, png_every=2):
    """Frames of the table: even frames as 16-bit PNG, odd ones as raw u16 values."""
    if "depths" not in _FRAMES:
        ps = scene.poses()
        _FRAMES["poses"], _FRAMES["depths"] = ps, [scene.render(p) for p in ps]
    frames = []
    for i, (pose, depth) in enumerate(zip(_FRAMES["poses"], _FRAMES["depths"])):
        if i % png_every == 0:
            frames.append(sc.DepthFrame(pose=pose, depth_png=scene.png16(depth)))
        else:
            frames.append(sc.DepthFrame(pose=pose, depth_u16=depth))
    return sc.Frames(
        intrinsics=sc.Intrinsics(scene.W, scene.H, scene.FX, scene.FY, scene.CX, scene.CY),
        frames=frames, depth_scale=scene.DEPTH_SCALE, depth_max=scene.DEPTH_MAX,
        box=sc.Box(scene.BOX_ORIGIN, scene.BOX_SIZE) if box else None, empty_pixels="free")


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def assert_inside(test, positions, origin, size, slack):
    test.assertTrue(positions)
    for p in positions:
        for a in range(3):
            test.assertGreaterEqual(p[a], origin[a] - slack, p)
            test.assertLessEqual(p[a], origin[a] + size[a] + slack, p)


_FLOOR = {}


def floor_scan():
    """The test scan with a floor under the chair, at its feet (scene.with_floor; the
    chair is taller than wide, so it stands at y = 3 in the object frame,
    Offline.test_floor_scan checks it): nested voxels, the .sdf bytes and the plane's
    height (object frame)."""
    if not _FLOOR:
        nested, _ = scene.read_sdf_nested(ARGS.sdf)
        floored = scene.with_floor(nested, scene.MARGIN)
        _FLOOR.update(nested=floored, sdf=scene.sdf_bytes(floored), height=scene.MARGIN)
    return _FLOOR["nested"], _FLOOR["sdf"], _FLOOR["height"]


def xz_area(ply):
    """The horizontal (x-z) area of a PLY mesh's bounding box."""
    ps = scene.ply_positions(ply)
    xs, zs = [p[0] for p in ps], [p[2] for p in ps]
    return (max(xs) - min(xs)) * (max(zs) - min(zs))


def check_floor_removed(test, r, height):
    """A completion of floor_scan() with the floor found and removed."""
    test.assertTrue(r.floor_removed)
    f = r.floor
    test.assertIsNotNone(f)
    test.assertAlmostEqual(f.height, height, delta=0.25)
    test.assertEqual([round(v, 6) for v in f.plane[:3]], [0.0, 1.0, 0.0])
    test.assertAlmostEqual(f.plane[3], -f.height, places=5)
    test.assertGreater(f.changed_voxels, 500)
    test.assertEqual(f.removed_points, 0)
    stages = [s for s in r.timings_ms if s != "total"]
    test.assertEqual((stages[0], stages[-1]), ("floor", "optimize"), stages)


def check_floor_kept(test, r):
    test.assertFalse(r.floor_removed)
    test.assertIsNone(r.floor)
    test.assertNotIn("floor", r.timings_ms)
    test.assertEqual([s for s in r.timings_ms if s != "total"][-1], "optimize")


def check_simplified(test, r, max_triangles, before):
    """A completion with max_triangles that reached it (``before``: the triangles of the
    same completion without it)."""
    s = r.simplification
    test.assertIsInstance(s, sc.Simplification)
    test.assertEqual(s.max_triangles, max_triangles)
    test.assertTrue(s.reached, s)
    test.assertLessEqual(r.triangles, max_triangles)
    test.assertGreater(r.triangles, max_triangles // 4)
    test.assertEqual((s.triangles_after, s.vertices_after), (r.triangles, r.vertices))
    test.assertEqual(s.triangles_before, before)
    test.assertGreater(s.vertices_before, s.vertices_after)
    test.assertGreaterEqual(s.error, 0.0)
    test.assertLessEqual(s.error, s.max_error)
    test.assertGreaterEqual(s.error_absolute, 0.0)
    test.assertEqual([k for k in r.timings_ms if k != "total"][-1], "optimize")


def check_ply(test, data, vertices, triangles):
    v, f = scene.ply_counts(data)
    test.assertGreater(v, 0)
    test.assertGreater(f, 0)
    test.assertEqual((v, f), (vertices, triangles))


# ---------------------------------------------------------------------------------------
# Without a server


class Offline(unittest.TestCase):
    def test_tsdf_encodings_agree(self):
        nested, dims = scene.read_sdf_nested(ARGS.sdf)
        raw = open(ARGS.sdf, "rb").read()
        a = sc.Tsdf.from_values(nested)
        b = sc.Tsdf.from_sdf_file(ARGS.sdf)
        self.assertEqual(tuple(a.dims), dims)
        self.assertEqual(a.to_sdf_file(), raw)
        self.assertEqual(b.to_sdf_file(), raw)
        # None means unknown (-inf); a flat list needs dims.
        t = sc.Tsdf.from_values([None, 1.5, 0.0, -1.0], dims=(2, 2, 1))
        self.assertEqual(struct.unpack("<4f", t.data), (-math.inf, 1.5, 0.0, -1.0))
        with self.assertRaises(ValueError):
            sc.Tsdf.from_sdf_file(b"short")

    def test_floor_scan(self):
        nested, _ = scene.read_sdf_nested(ARGS.sdf)
        # The scan's chair stands on y = 3: its observed surface (|sdf| < 1) reaches down
        # to the voxels at y = 3 (its feet), and nearly none of it lies lower.
        rows = [sum(1 for plane in nested for v in plane[j] if abs(v) < 1.0) for j in range(32)]
        self.assertGreater(rows[3], 20, rows)
        self.assertLess(sum(rows[:3]), 0.05 * sum(rows), rows)
        floored, _, h = floor_scan()
        hi = int(h)
        # Every column: nothing observed under the plane, a surface at it, free above.
        for k in (0, 16, 31):
            for i in (0, 16, 31):
                col = [floored[k][j][i] for j in range(32)]
                self.assertTrue(all(v == -math.inf for v in col[:hi - 1]), col)
                self.assertLess(col[hi - 1], 0.0)
                self.assertLessEqual(col[hi], 0.5)
        # The object's own observed surface is kept.
        kept = sum(1 for k in range(32) for j in range(hi + 3, 32) for i in range(32)
                   if floored[k][j][i] == nested[k][j][i])
        self.assertEqual(kept, 32 * 32 * (32 - hi - 3))
        self.assertEqual(scene.sdf_bytes(nested), open(ARGS.sdf, "rb").read())

    def test_bad_arguments_raise_before_any_request(self):
        c = sc.Client(f"127.0.0.1:{free_port()}", timeout=5)  # nothing listens there
        nested, _ = scene.read_sdf_nested(ARGS.sdf)
        for sdf in (ARGS.sdf, open(ARGS.sdf, "rb").read(), nested,
                    sc.Tsdf.from_sdf_file(ARGS.sdf)):
            with self.assertRaises(ValueError) as cm:
                c.complete(sdf=sdf, floor="sometimes")
            self.assertEqual(str(cm.exception), "floor: 'sometimes' is not one of remove, keep")
        with self.assertRaises(ValueError):
            c.complete(sdf=ARGS.sdf, floor=True)
        with self.assertRaises(ValueError) as cm:
            c.complete(frames=frames_of_table(), floor="keep")
        self.assertIn("Frames.floor", str(cm.exception))
        bad = frames_of_table()
        bad.floor = "under"
        with self.assertRaises(ValueError) as cm:
            c.complete(frames=bad)
        self.assertTrue(str(cm.exception).startswith("frames.floor: 'under'"), cm.exception)
        with self.assertRaises(ValueError) as cm:
            c.complete(sdf=ARGS.sdf, max_simplify_error=0.05)
        self.assertIn("max_triangles", str(cm.exception))

    def test_simplification_and_floor_from_json(self):
        doc = {"max_triangles": 3000, "max_error": 0.01, "triangles_before": 51000,
               "triangles_after": 2998, "vertices_before": 25000, "vertices_after": 1500,
               "error": 0.004, "error_absolute": 0.1, "reached": True}
        s = sc.Simplification.from_json(doc)
        self.assertEqual((s.max_triangles, s.triangles_after, s.reached), (3000, 2998, True))
        self.assertIsNone(sc.Simplification.from_json(None))
        f = sc.Floor.from_json({"plane": [0, 1, 0, -4.5], "height": 4.5, "tolerance": 0.5,
                                "removed_points": 0, "changed_voxels": 900})
        self.assertEqual((f.plane, f.height, f.tolerance, f.removed_points, f.changed_voxels),
                         ([0.0, 1.0, 0.0, -4.5], 4.5, 0.5, 0, 900))
        # The old positional form still works; the height then comes from the plane.
        old = sc.Floor([0.0, 0.0, 1.0, 0.25], 0.02, 310)
        self.assertEqual((old.height, old.changed_voxels), (-0.25, 0))

    def test_frames_json(self):
        f = frames_of_table()
        doc = f.to_json()
        self.assertEqual(doc["intrinsics"]["width"], scene.W)
        self.assertEqual(doc["box"], {"origin": [-0.5] * 3, "size": [1.0] * 3})
        self.assertEqual(doc["empty_pixels"], "free")
        self.assertEqual(len(doc["frames"][0]["pose"]), 16)
        self.assertIn("depth_png_base64", doc["frames"][0])
        self.assertIn("depth_u16_base64", doc["frames"][1])
        back = sc.Frames.from_json(doc)
        self.assertEqual(back.to_json(), doc)
        with self.assertRaises(ValueError):
            sc.DepthFrame(pose=[0] * 16)
        with self.assertRaises(ValueError):
            sc.DepthFrame(pose=[0] * 16, depth_png=b"x", depth_u16=b"yy")

    def test_error_mapping(self):
        cases = [(400, errors.InvalidRequest), (404, errors.InvalidRequest),
                 (413, errors.PayloadTooLarge), (415, errors.InvalidRequest),
                 (422, errors.InvalidRequest), (401, errors.Unauthorized),
                 (403, errors.Unauthorized), (429, errors.RateLimited),
                 (500, errors.ServerError), (503, errors.Unavailable), (504, errors.Timeout)]
        for status, cls in cases:
            e = errors.for_http_status(status, "m")
            self.assertIs(type(e), cls, status)
            self.assertIsInstance(e, sc.ShapecompleteError)
            self.assertEqual((e.status, e.message, str(e)), (status, "m", "m"))
        self.assertIs(type(errors.for_grpc_code("INVALID_ARGUMENT", "x")), errors.InvalidRequest)
        self.assertIs(type(errors.for_grpc_code("UNAUTHENTICATED", "x")), errors.Unauthorized)
        self.assertIs(type(errors.for_grpc_code("RESOURCE_EXHAUSTED", "overloaded: 2 ...")),
                      errors.Unavailable)
        self.assertIs(type(errors.for_grpc_code("RESOURCE_EXHAUSTED", "message 3: too big")),
                      errors.PayloadTooLarge)
        self.assertIs(type(errors.for_grpc_code("INTERNAL", "x")), errors.ServerError)
        self.assertIsInstance(errors.Unavailable("x"), sc.ServerError)

    def test_bundled_proto_is_the_servers(self):
        bundled = os.path.join(os.path.dirname(sc.__file__), "proto", "shapecomplete", "v1",
                               "shapecomplete.proto")
        with open(bundled, "rb") as a, open(ARGS.proto, "rb") as b:
            self.assertEqual(a.read(), b.read(),
                             f"{bundled} differs from {ARGS.proto}: copy the server's proto "
                             "into clients/python/src/shapecomplete_client/proto/")

    def test_unreachable_is_unavailable(self):
        c = sc.Client(f"127.0.0.1:{free_port()}", timeout=5)
        with self.assertRaises(sc.Unavailable) as cm:
            c.health()
        self.assertIn("cannot reach the server", cm.exception.message)
        with self.assertRaises(sc.Unavailable):
            c.complete(sdf=ARGS.sdf)


class StandIn(http.server.BaseHTTPRequestHandler):
    """Answers what the path says, and records the request's headers."""

    seen = []
    bodies = []

    def log_message(self, *a):
        pass

    def do_POST(self):
        n = int(self.headers.get("Content-Length", "0"))
        body = self.rfile.read(n)
        StandIn.seen.append((self.path, dict(self.headers)))
        StandIn.bodies.append(body)
        if self.path.startswith("/v1/complete") and "401" in self.server.mode:
            self._answer(401, b'{"error": "api key: missing or wrong"}')
        elif "429" in self.server.mode:
            self._answer(429, b'{"error": "rate limited: 10 requests a minute"}',
                         {"Retry-After": "7"})
        else:
            self._answer(500, b"upstream exploded", {"Content-Type": "text/plain"})

    def _answer(self, status, body, headers=None):
        self.send_response(status)
        for k, v in (headers or {"Content-Type": "application/json"}).items():
            self.send_header(k, v)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)


class WithStandIn(unittest.TestCase):
    def setUp(self):
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), StandIn)
        self.httpd.mode = ""
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        StandIn.seen.clear()
        StandIn.bodies.clear()

    def tearDown(self):
        self.httpd.shutdown()
        self.httpd.server_close()

    def test_api_key_and_401(self):
        self.httpd.mode = "401"
        with self.assertRaises(sc.Unauthorized) as cm:
            sc.Client(self.url, api_key="k-123").complete(sdf=b"x" * 8, resolution=64)
        self.assertEqual(cm.exception.status, 401)
        self.assertEqual(cm.exception.message, "api key: missing or wrong")
        path, headers = StandIn.seen[-1]
        self.assertEqual(path, "/v1/complete?resolution=64")
        self.assertEqual(headers.get("Authorization"), "Bearer k-123")
        self.assertEqual(headers.get("Content-Type"), "application/octet-stream")
        self.assertEqual(headers.get("Accept"), "application/json")
        with self.assertRaises(sc.Unauthorized):
            sc.Client(self.url).complete(sdf=[[[0.0]]])
        self.assertNotIn("Authorization", StandIn.seen[-1][1])

    def test_new_options_on_the_wire(self):
        c = sc.Client(self.url)
        with self.assertRaises(sc.ServerError):
            c.complete(sdf=b"x" * 8, max_triangles=3000, max_simplify_error=0.05, floor="KEEP")
        self.assertEqual(StandIn.seen[-1][0], "/v1/complete?max_triangles=3000"
                         "&max_simplify_error=0.05&floor=keep")
        with self.assertRaises(sc.ServerError):
            c.complete(sdf=[[[0.0]]], max_triangles=500, floor="remove")
        doc = json.loads(StandIn.bodies[-1])
        self.assertEqual(doc["options"], {"max_triangles": 500})
        self.assertEqual(doc["tsdf"]["floor"], "remove")
        with self.assertRaises(sc.ServerError):
            c.complete(sdf={"dims": [1, 1, 1], "data_base64": "AAAAAA==", "floor": "keep"})
        self.assertEqual(json.loads(StandIn.bodies[-1])["tsdf"]["floor"], "keep")
        f = frames_of_table()
        f.floor = "Keep"
        with self.assertRaises(sc.ServerError):
            c.complete(frames=f)
        self.assertEqual(json.loads(StandIn.bodies[-1])["frames"]["floor"], "keep")

    def test_429_carries_retry_after(self):
        self.httpd.mode = "429"
        with self.assertRaises(sc.RateLimited) as cm:
            sc.Client(self.url, api_key="k").complete(sdf=b"x" * 8)
        self.assertEqual(cm.exception.retry_after, 7.0)
        self.assertEqual(cm.exception.message, "rate limited: 10 requests a minute")

    def test_500_without_json_keeps_the_text(self):
        with self.assertRaises(sc.ServerError) as cm:
            sc.Client(self.url).complete(sdf=b"x" * 8)
        self.assertIs(type(cm.exception), sc.ServerError)
        self.assertEqual((cm.exception.status, cm.exception.message), (500, "upstream exploded"))


# ---------------------------------------------------------------------------------------
# Against the real server, over HTTP


class Http(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.c = sc.Client(f"http://{ARGS.addr}", api_key="test-key", timeout=300)

    def test_health_and_models(self):
        h = self.c.wait_ready(timeout=60)
        self.assertEqual((h.live, h.ready, h.status, h.error), (True, True, "ready", None))
        m = self.c.models()
        self.assertEqual(len(m["classes"]), 8)
        self.assertIn("chair", m["classes"])
        self.assertEqual(sorted(m["formats"]), sorted(sc.FORMATS))
        self.assertGreater(m["database_shapes"], 0)
        self.assertIn("shapecomplete_requests_total", self.c.metrics())

    def test_sdf_file_default_resolution_ply(self):
        r = self.c.complete(sdf=ARGS.sdf, k=2)
        self.assertEqual((r.format, r.resolution, r.frames), ("ply", 128, 0))
        check_ply(self, r.mesh, r.vertices, r.triangles)
        classes = self.c.models()["classes"]
        self.assertIn(r.class_name, classes)
        self.assertEqual(sorted(r.class_probabilities), sorted(classes))
        self.assertAlmostEqual(sum(r.class_probabilities.values()), 1.0, places=3)
        self.assertEqual(r.class_name, max(r.class_probabilities, key=r.class_probabilities.get))
        for stage in ("classify", "predict", "retrieve", "synthesize_64", "synthesize_128",
                      "mesh", "total"):
            self.assertIn(stage, r.timings_ms)
        self.assertNotIn("fuse", r.timings_ms)
        self.assertGreater(r.total_ms, 0)
        self.assertEqual(len(r.neighbours), 2)
        self.assertLessEqual(r.neighbours[0].distance, r.neighbours[1].distance)
        self.assertTrue(all(n.mesh is None and n.id and n.class_name in classes
                            for n in r.neighbours))
        self.assertGreater(r.known_voxels, 0)
        self.assertIsNone(r.coarse_mesh)
        self.assertIsNone(r.estimated_box)
        # The object frame: the cube [0, 32]³.
        assert_inside(self, scene.ply_positions(r.mesh), (0, 0, 0), (32, 32, 32), 0.01)
        with tempfile.TemporaryDirectory() as d:
            r.save(os.path.join(d, "m.ply"))
            self.assertEqual(open(os.path.join(d, "m.ply"), "rb").read(), r.mesh)

    def test_sdf_bytes_obj_with_extras(self):
        raw = open(ARGS.sdf, "rb").read()
        r = self.c.complete(sdf=raw, format="obj", resolution=32, include_coarse=True,
                            include_input=True, include_neighbours=True, k=1)
        self.assertEqual((r.format, r.resolution), ("obj", 32))
        self.assertTrue(r.content_type.startswith("text/plain"), r.content_type)
        self.assertEqual(scene.obj_counts(r.mesh), (r.vertices, r.triangles))
        self.assertGreater(r.vertices, 0)
        for m in (r.coarse_mesh, r.input_mesh, r.neighbours[0].mesh):
            self.assertIsNotNone(m)
            self.assertEqual(m.format, "obj")
            self.assertEqual(scene.obj_counts(m.data), (m.vertices, m.triangles))
        self.assertEqual(len(r.neighbours), 1)
        self.assertEqual(set(r.raw), {"resolution", "format", "mesh", "coarse_mesh",
                                      "input_mesh", "class", "class_probabilities",
                                      "neighbours", "timings_ms", "known_voxels", "frames",
                                      "floor_removed", "floor", "estimated_box", "empty_pixels",
                                      "weak_observations", "simplification"})
        self.assertEqual(r.weak_observations, [])  # a TSDF is not touched

    def test_nested_values_glb_and_box(self):
        nested, _ = scene.read_sdf_nested(ARGS.sdf)
        upload = self.c.complete(sdf=ARGS.sdf, resolution=64)
        r = self.c.complete(sdf=nested, resolution=64)  # JSON tsdf, same voxels
        self.assertEqual((r.class_name, r.vertices, r.triangles, r.known_voxels),
                         (upload.class_name, upload.vertices, upload.triangles,
                          upload.known_voxels))
        g = self.c.complete(sdf=nested, resolution=64, format="glb")
        self.assertEqual((g.format, g.content_type), ("glb", "model/gltf-binary"))
        doc = scene.glb_json(g.mesh)
        self.assertEqual(doc["asset"]["version"], "2.0")
        # With a world box the mesh comes back in those units.
        origin, size = (10.0, -2.0, 5.0), (2.0, 2.0, 2.0)
        b = self.c.complete(sdf=ARGS.sdf, box=(origin, size), resolution=64)
        self.assertEqual(b.vertices, upload.vertices)
        assert_inside(self, scene.ply_positions(b.mesh), origin, size, 1e-3)

    def test_frames(self):
        r = self.c.complete(frames=frames_of_table(), resolution=64, include_input=True)
        self.assertEqual((r.frames, r.resolution), (4, 64))
        self.assertGreater(r.known_voxels, 0)
        self.assertIn("fuse", r.timings_ms)
        self.assertEqual(r.empty_pixels, "free")
        check_ply(self, r.mesh, r.vertices, r.triangles)
        check_ply(self, r.input_mesh.data, r.input_mesh.vertices, r.input_mesh.triangles)
        assert_inside(self, scene.ply_positions(r.mesh), scene.BOX_ORIGIN, scene.BOX_SIZE, 1e-3)
        self.assertIsNone(r.estimated_box)
        # Without a box the server estimates it; the JSON form is accepted as it is.
        doc = frames_of_table(box=False).to_json()
        e = self.c.complete(frames=doc, resolution=32)
        self.assertEqual(e.frames, 4)
        self.assertIsNotNone(e.estimated_box)
        self.assertEqual(len(e.estimated_box.size), 3)
        self.assertTrue(all(s > 0 for s in e.estimated_box.size))

    def test_max_triangles(self):
        plain = self.c.complete(sdf=ARGS.sdf)
        self.assertIsNone(plain.simplification)
        self.assertGreater(plain.triangles, 3000)
        r = self.c.complete(sdf=ARGS.sdf, max_triangles=3000, max_simplify_error=0.1)
        check_simplified(self, r, 3000, plain.triangles)
        self.assertAlmostEqual(r.simplification.max_error, 0.1, places=6)
        check_ply(self, r.mesh, r.vertices, r.triangles)
        self.assertEqual(r.raw["simplification"]["triangles_after"], r.triangles)
        # The JSON tsdf, as OBJ, with the default error bound.
        t = self.c.complete(sdf=sc.Tsdf.from_sdf_file(ARGS.sdf), format="obj",
                            max_triangles=20000)
        self.assertAlmostEqual(t.simplification.max_error, 0.01, places=6)
        self.assertEqual(scene.obj_counts(t.mesh), (t.vertices, t.triangles))
        self.assertEqual(t.simplification.triangles_before, plain.triangles)
        self.assertEqual(t.triangles, t.simplification.triangles_after)
        if t.simplification.reached:
            self.assertLessEqual(t.triangles, 20000)
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(sdf=ARGS.sdf, max_triangles=11)
        self.assertEqual(cm.exception.status, 422)
        self.assertTrue(cm.exception.message.startswith("max_triangles"), cm.exception.message)
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(sdf=sc.Tsdf.from_sdf_file(ARGS.sdf), max_triangles=500,
                            max_simplify_error=2)
        self.assertTrue(cm.exception.message.startswith("options.max_simplify_error"),
                        cm.exception.message)

    def test_a_floor_in_the_tsdf_is_removed_unless_kept(self):
        nested, raw, h = floor_scan()
        # Without the slab the scan has no floor: the report below is the slab's.
        plain = self.c.complete(sdf=ARGS.sdf, resolution=32)
        self.assertFalse(plain.floor_removed)
        self.assertIsNone(plain.floor)
        r = self.c.complete(sdf=nested, resolution=32)  # JSON tsdf, floor: the default
        check_floor_removed(self, r, h)
        k = self.c.complete(sdf=nested, resolution=32, floor="keep")
        check_floor_kept(self, k)
        # Kept, the slab spreads the answer over the grid; removed, it is the chair's.
        self.assertGreater(xz_area(k.mesh), 1.5 * xz_area(r.mesh))
        # A .sdf body takes the policy from the query.
        q = self.c.complete(sdf=raw, resolution=32, floor="remove")
        check_floor_removed(self, q, h)
        self.assertEqual(q.floor, r.floor)
        check_floor_kept(self, self.c.complete(sdf=raw, resolution=32, floor="keep"))
        # With a box the plane is in its world units (2 units for 32 voxels).
        b = self.c.complete(sdf=nested, box=((0, 0, 0), (2, 2, 2)), resolution=32)
        self.assertTrue(b.floor_removed)
        self.assertAlmostEqual(b.floor.height, h / 16.0, delta=0.02)

    def test_readme_examples(self):
        """The Python client examples of README.md and clients/python/README.md (their
        first block after the heading) run as they are, on chair.sdf in a temporary
        folder, with the server's address."""
        root = os.path.join(HERE, "..", "..", "..")
        for readme, after in ((os.path.join(root, "README.md"), "Python client package:"),
                              (os.path.join(root, "clients", "python", "README.md"),
                               "## Usage")):
            text = open(readme, encoding="utf-8").read()
            start = text.index("```python\n", text.index(after)) + len("```python\n")
            code = text[start:text.index("```", start)]
            self.assertIn("max_triangles", code, readme)
            code = code.replace("http://127.0.0.1:8080", f"http://{ARGS.addr}")
            with tempfile.TemporaryDirectory() as d:
                with open(ARGS.sdf, "rb") as src, open(os.path.join(d, "chair.sdf"), "wb") as dst:
                    dst.write(src.read())
                cwd = os.getcwd()
                os.chdir(d)
                try:
                    exec(compile(code, readme, "exec"), {})
                finally:
                    os.chdir(cwd)
                self.assertTrue(open(os.path.join(d, "chair.ply"), "rb").read().startswith(b"ply"))

    def test_request_ids(self):
        r = self.c.complete(sdf=ARGS.sdf, resolution=32)
        self.assertTrue(r.request_id and len(r.request_id) == 32, r.request_id)
        r = sc.Client(self.c.url, headers={"x-request-id": "py-ok-1"}).complete(
            sdf=ARGS.sdf, resolution=32)
        self.assertEqual(r.request_id, "py-ok-1")

    def test_bad_requests_raise_typed_errors_with_the_servers_message(self):
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(sdf=ARGS.sdf, resolution=33)
        self.assertEqual(cm.exception.status, 422)
        self.assertTrue(cm.exception.message.startswith("resolution"), cm.exception.message)
        # The server's id of the failed request, to find it in its logs.
        rid = cm.exception.request_id
        self.assertTrue(rid and len(rid) == 32 and all(c in "0123456789abcdef" for c in rid), rid)
        with self.assertRaises(sc.InvalidRequest) as cm:
            sc.Client(self.c.url, headers={"x-request-id": "py-7"}).complete(sdf=ARGS.sdf,
                                                                           resolution=33)
        self.assertEqual(cm.exception.request_id, "py-7")
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(sdf=sc.Tsdf.from_sdf_file(ARGS.sdf), k=99)
        self.assertEqual(cm.exception.status, 422)
        self.assertTrue(cm.exception.message.startswith("options.k"), cm.exception.message)
        raw = open(ARGS.sdf, "rb").read()
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(sdf=raw[:-10])
        self.assertEqual(cm.exception.status, 400)
        self.assertIn("not a valid .sdf file", cm.exception.message)
        self.assertTrue(cm.exception.message.startswith("body"), cm.exception.message)
        bad = frames_of_table()
        bad.frames[1].pose = [[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1.5], [0, 0, 0, 1]]
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.c.complete(frames=bad, resolution=32)
        self.assertEqual(cm.exception.status, 422)
        self.assertTrue(cm.exception.message.startswith("frames.frames[1].pose"),
                        cm.exception.message)
        with self.assertRaises(ValueError):
            self.c.complete()

    def test_client_timeout(self):
        c = sc.Client(ARGS.addr, timeout=0.001)
        with self.assertRaises(sc.Timeout):
            c.complete(sdf=ARGS.sdf)


# ---------------------------------------------------------------------------------------
# Against the real server, over gRPC


class Grpc(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.g = sc.GrpcClient(ARGS.addr, api_key="test-key", timeout=300)

    @classmethod
    def tearDownClass(cls):
        cls.g.close()

    def test_health_and_info(self):
        self.g.wait_ready(timeout=60)
        self.assertEqual(self.g.health(), "SERVING")
        self.assertEqual(self.g.health("shapecomplete.v1.ShapeCompletion"), "SERVING")
        info = self.g.info()
        self.assertEqual(len(info["classes"]), 8)
        self.assertGreater(info["max_frames"], 0)

    def test_stream_frames(self):
        f = frames_of_table()
        frames, sent = list(f.frames), []

        def lazily():
            for frame in frames:
                sent.append(time.monotonic())
                yield frame

        f.frames = lazily()
        r = self.g.complete_frames(f, resolution=64, include_input=True)
        self.assertEqual(len(sent), 4)
        self.assertEqual((r.frames, r.resolution, r.format), (4, 64, "ply"))
        self.assertGreater(r.known_voxels, 0)
        self.assertEqual(r.empty_pixels, "free")
        self.assertEqual(next(iter(r.timings_ms)), "fuse")
        check_ply(self, r.mesh, r.vertices, r.triangles)
        check_ply(self, r.input_mesh.data, r.input_mesh.vertices, r.input_mesh.triangles)
        assert_inside(self, scene.ply_positions(r.mesh), scene.BOX_ORIGIN, scene.BOX_SIZE, 1e-3)
        self.assertAlmostEqual(sum(r.class_probabilities.values()), 1.0, places=3)
        # The same frames in one HTTP request fuse to the same scan.
        h = sc.Client(ARGS.addr, timeout=300).complete(frames=frames_of_table(), resolution=64)
        self.assertEqual((h.known_voxels, h.class_name, h.vertices),
                         (r.known_voxels, r.class_name, r.vertices))

    def test_complete_and_progress(self):
        r = self.g.complete(sdf=ARGS.sdf, resolution=64, format="glb", k=2)
        h = sc.Client(ARGS.addr, timeout=300).complete(sdf=ARGS.sdf, resolution=64, format="glb",
                                                       k=2)
        self.assertEqual((r.format, r.class_name, r.vertices, r.triangles),
                         ("glb", h.class_name, h.vertices, h.triangles))
        scene.glb_json(r.mesh)
        self.assertEqual(len(r.neighbours), 2)
        nested, _ = scene.read_sdf_nested(ARGS.sdf)
        t = self.g.complete(sdf=nested, resolution=64, format="glb", k=2)  # Tsdf.data
        self.assertEqual((t.class_name, t.vertices), (h.class_name, h.vertices))
        events = list(self.g.complete_with_progress(frames=frames_of_table(), resolution=32))
        kinds = [e.kind for e in events]
        self.assertEqual((kinds[0], kinds[-1]), ("fused", "result"))
        self.assertEqual(events[0].frames, 4)
        stages = [e.stage for e in events if e.kind == "stage"]
        self.assertEqual((stages[0], stages[-2], stages[-1]), ("heading", "mesh", "optimize"))
        check_ply(self, events[-1].result.mesh, events[-1].result.vertices,
                  events[-1].result.triangles)

    def test_max_triangles(self):
        plain = self.g.complete(sdf=ARGS.sdf, resolution=64)
        self.assertIsNone(plain.simplification)
        r = self.g.complete(sdf=ARGS.sdf, resolution=64, max_triangles=3000,
                            max_simplify_error=0.1)
        check_simplified(self, r, 3000, plain.triangles)
        self.assertAlmostEqual(r.simplification.max_error, 0.1, places=6)
        check_ply(self, r.mesh, r.vertices, r.triangles)
        h = sc.Client(ARGS.addr, timeout=300).complete(sdf=ARGS.sdf, resolution=64,
                                                       max_triangles=3000,
                                                       max_simplify_error=0.1)
        # The same simplification over HTTP (floats: f32 over gRPC, shortest decimal in JSON).
        for name, v in vars(r.simplification).items():
            if isinstance(v, float):
                self.assertAlmostEqual(getattr(h.simplification, name), v, places=5, msg=name)
            else:
                self.assertEqual(getattr(h.simplification, name), v, name)
        f = self.g.complete_frames(frames_of_table(), resolution=64, max_triangles=3000,
                                   max_simplify_error=0.1)
        self.assertLessEqual(f.triangles, 3000)
        self.assertEqual(f.simplification.triangles_after, f.triangles)
        events = list(self.g.complete_with_progress(sdf=ARGS.sdf, resolution=64,
                                                    max_triangles=3000,
                                                    max_simplify_error=0.1))
        self.assertEqual(events[-1].result.simplification, r.simplification)
        self.assertEqual([e.stage for e in events if e.kind == "stage"][-1], "optimize")
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.g.complete(sdf=ARGS.sdf, max_triangles=2000001)
        self.assertEqual(cm.exception.code, "INVALID_ARGUMENT")
        self.assertIn("max_triangles", cm.exception.message)

    def test_a_floor_in_the_tsdf_is_removed_unless_kept(self):
        nested, raw, h = floor_scan()
        r = self.g.complete(sdf=raw, resolution=32)  # sdf_file, floor unspecified
        check_floor_removed(self, r, h)
        http = sc.Client(ARGS.addr, timeout=300).complete(sdf=raw, resolution=32)
        self.assertEqual((r.floor.changed_voxels, r.triangles),
                         (http.floor.changed_voxels, http.triangles))
        self.assertAlmostEqual(r.floor.height, http.floor.height, places=5)
        check_floor_kept(self, self.g.complete(sdf=raw, resolution=32, floor="keep"))
        t = self.g.complete(sdf=nested, resolution=32, floor="remove")  # tsdf
        check_floor_removed(self, t, h)
        check_floor_kept(self, self.g.complete(sdf=nested, resolution=32, floor="keep"))
        events = list(self.g.complete_with_progress(sdf=raw, resolution=32))
        stages = [e.stage for e in events if e.kind == "stage"]
        self.assertEqual((stages[0], stages[-1]), ("floor", "optimize"))
        self.assertTrue(events[-1].result.floor_removed)
        kept = list(self.g.complete_with_progress(sdf=raw, resolution=32, floor="keep"))
        self.assertNotIn("floor", [e.stage for e in kept if e.kind == "stage"])
        # A bad policy is refused before anything is sent.
        with self.assertRaises(ValueError):
            self.g.complete(sdf=raw, floor="sometimes")
        with self.assertRaises(ValueError):
            self.g.complete_with_progress(sdf=raw, floor="sometimes")
        with self.assertRaises(ValueError):
            self.g.complete(frames=frames_of_table(), floor="keep")

    def test_request_ids(self):
        r = self.g.complete(sdf=ARGS.sdf, resolution=32)
        self.assertTrue(r.request_id and len(r.request_id) == 32, r.request_id)
        with sc.GrpcClient(ARGS.addr, timeout=300, metadata={"x-request-id": "py-g-1"}) as g:
            self.assertEqual(g.complete(sdf=ARGS.sdf, resolution=32).request_id, "py-g-1")
            self.assertEqual(g.complete_frames(frames_of_table(), resolution=32).request_id,
                             "py-g-1")
            events = list(g.complete_with_progress(sdf=ARGS.sdf, resolution=32))
            self.assertEqual(events[-1].result.request_id, "py-g-1")
            with self.assertRaises(sc.InvalidRequest) as cm:
                g.complete(sdf=ARGS.sdf, k=99)
            self.assertEqual(cm.exception.request_id, "py-g-1")
            with self.assertRaises(sc.InvalidRequest) as cm:
                g.complete_frames(frames_of_table(box=False))
            self.assertEqual(cm.exception.request_id, "py-g-1")
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.g.complete(sdf=ARGS.sdf, resolution=33)
        rid = cm.exception.request_id
        self.assertTrue(rid and len(rid) == 32, rid)

    def test_errors(self):
        bad = frames_of_table()
        bad.frames[1].pose = [[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1.5], [0, 0, 0, 1]]
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.g.complete_frames(bad, resolution=32)
        self.assertEqual(cm.exception.code, "INVALID_ARGUMENT")
        self.assertTrue(cm.exception.message.startswith("frame[1].pose"), cm.exception.message)
        with self.assertRaises(sc.InvalidRequest) as cm:
            self.g.complete_frames(frames_of_table(box=False))
        self.assertTrue(cm.exception.message.startswith("start.header.box"),
                        cm.exception.message)
        with self.assertRaises(sc.InvalidRequest) as cm:
            list(self.g.complete_with_progress(sdf=ARGS.sdf, k=99))
        self.assertIn("k", cm.exception.message)
        # An exception from the caller's frames comes back as it is.
        class CameraFailed(Exception):
            pass

        def broken():
            yield frames_of_table().frames[0]
            raise CameraFailed("the camera went away")

        f = frames_of_table()
        f.frames = broken()
        with self.assertRaises(CameraFailed):
            self.g.complete_frames(f, resolution=32)
        with sc.GrpcClient(f"127.0.0.1:{free_port()}", timeout=5) as down:
            with self.assertRaises(sc.Unavailable) as cm:
                down.health()
            self.assertEqual(cm.exception.code, "UNAVAILABLE")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--addr", required=True, help="host:port of a running shapecomplete serve")
    ap.add_argument("--sdf", required=True, help="a partial scan (.sdf)")
    ap.add_argument("--proto", default=os.path.join(HERE, "..", "..", "..", "proto",
                                                    "shapecomplete", "v1", "shapecomplete.proto"),
                    help="the server's .proto (default: the repository's)")
    ap.add_argument("--skip-grpc", action="store_true", help="only the HTTP client (no grpcio)")
    ap.add_argument("unittest_args", nargs="*", help="passed to unittest (test names, -k …)")
    args = ap.parse_args()
    ARGS.__dict__.update(vars(args))
    suites = [Offline, WithStandIn, Http] + ([] if args.skip_grpc else [Grpc])
    loader = unittest.TestLoader()
    if args.unittest_args:
        suite = loader.loadTestsFromNames(args.unittest_args, sys.modules[__name__])
    else:
        suite = unittest.TestSuite(loader.loadTestsFromTestCase(s) for s in suites)
    print(f"testing shapecomplete_client {sc.__version__} from {os.path.dirname(sc.__file__)}")
    result = unittest.TextTestRunner(verbosity=2).run(suite)
    if not result.wasSuccessful() or result.testsRun == 0:
        sys.exit(1)
    print(f"shapecomplete_client: {result.testsRun} tests passed")


if __name__ == "__main__":
    main()
