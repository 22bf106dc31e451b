openapi: 3.1.0
info:
  title: shapecomplete
  version: 0.1.0
  summary: Shape completion — a partial 3D scan in, a complete mesh out.
  description: |
    The HTTP API of `shapecomplete serve`. The same port also serves gRPC
    (`proto/shapecomplete/v1/shapecomplete.proto`, package `shapecomplete.v1`), the gRPC
    health service (`grpc.health.v1.Health`) and gRPC server reflection (v1 and v1alpha);
    HTTP/1.1 and h2c (HTTP/2 without TLS, prior knowledge) are both accepted.

    Conventions (docs/design.md §2): grids are dense, dims `[X, Y, Z]`, x fastest
    (`index = (z * Y + y) * X + x`). A partial scan is a 32³ truncated signed distance
    field in voxel units, truncated at 3: positive = observed free space, 0 = surface,
    negative or `-inf` = unknown (a voxel is known when its value is > −1). Depth frames
    are 16-bit (`raw / depth_scale` metres of camera-space z; 0 = no reading) or float32
    metres (ARKit's depth maps), pinhole intrinsics in pixels (origin at the top-left
    pixel, v down; scale them to the depth map's resolution, e.g. 256×192) and a
    row-major 4×4 camera-to-world pose that must be rigid, in OpenCV camera axes (x
    right, y down, z forward; the default) or OpenGL/ARKit axes (x right, y up, looking
    along −z) as `camera_convention` says. The world's `up` axis (default +y) may be any
    of ±x, ±y, ±z: the service rotates the world so that up is the object frame's +y,
    and returns meshes in the client's world. Before fusion the floor under the object
    (a horizontal plane perpendicular to up, found on the back-projected points) is
    removed unless `floor` is `keep`. Pixels without a reading are decided per capture
    by default (`empty_pixels: auto`): free space when every reading lies in the
    object's box (a segmented object), unknown (dropouts) when the frames saw a
    background. The answer says what was removed (`floor_removed`, `floor`), the box
    it estimated (`estimated_box`) and what empty pixels were taken for
    (`empty_pixels`). A TSDF is in
    the object frame (y up): a floor in it (a sheet of observed surface at the bottom,
    wider than the object, nothing observed under it) is removed from the grid unless
    its `floor` (`tsdf.floor`, or the query parameter `floor` with a `.sdf` body) is
    `keep`: its voxels and those under it become observed free space, or unknown next
    to the object; the answer's `floor` says where it was and how many voxels changed.

    Without a world box, meshes come back in the object frame (the cube [0, 32]³, y up);
    with one (a TSDF's `box`, or depth frames), in the client's world units.

    Every error answer is JSON `{"error": "<message>"}`; for input errors the message
    starts with the path of the offending field (`frames.frames[2].pose: …`,
    `options.resolution: …`, `body.dims: …`).

    Limits (see `GET /v1/models`): body size (413), depth frames per request (422),
    completions at once plus a bounded queue (503 at once when both are full, with
    `Retry-After`), and a time limit per request, queueing included (504).

    Authentication (optional, `serve --api-keys FILE`): when the server has keys, every
    route but the probes (`/v2/health/*`), `/metrics` and the viewer (`/`, `/assets/*`,
    `/v1/samples*`) needs `Authorization: Bearer <key>` (gRPC: the `authorization`
    metadata, same value; the gRPC health service and reflection stay open). A missing,
    malformed or unknown key gets 401 with `WWW-Authenticate: Bearer` (gRPC
    UNAUTHENTICATED), always with the same message. Without keys the security
    requirement below is not enforced.

    Per-client rate limit (optional, `serve --rate-limit N/s --burst M`): a token bucket
    per API key client (or per peer address without keys) for completion requests
    (`POST /v1/complete`, the gRPC `Complete*` methods); over it, 429 with
    `Retry-After` (gRPC RESOURCE_EXHAUSTED with `retry-after` metadata).
  license:
    name: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
    description: plain HTTP/1.1 and h2c (the default)
  - url: https://localhost:8080
    description: with `serve --tls-cert PEM --tls-key PEM` the same port speaks only TLS (HTTP/1.1 and HTTP/2, ALPN h2 and http/1.1)
security:
  - {}
  - apiKey: []
paths:
  /v1/complete:
    post:
      operationId: complete
      summary: Complete a partial scan.
      description: |
        The body is either the bytes of a `.sdf` file (`application/octet-stream`; the
        options are query parameters) or JSON (`application/json`; the options are the
        body's `options`, and the query parameters below fill in what `options` leaves
        out: `floor` fills in `tsdf.floor` or `frames.floor`). An option given both in the
        body and in the query must have the same value in both, else 422 naming the body's
        field (`options.format: "obj" here but "glb" in the query parameter format; …`).

        A request can fit this document and still be refused, because a schema cannot say
        what its bytes hold: a `.sdf` body that is not a 32³ `.sdf` file, a base64 string
        that does not decode, or decodes to the wrong number of bytes, or a depth image that
        is not a PNG of the intrinsics' size is a 400 (`Malformed`); well-formed values the
        scan cannot use (dims other than 32³, NaN voxels, a pose that is not rigid, a box
        side of 0, an empty scan) are a 422 (`Invalid`). Arbitrary bytes as a `.sdf` body
        are a 400.

        The answer is the completed mesh in the requested format, or, with
        `Accept: application/json`, the JSON document `CompleteResponse` (which can also
        carry the coarse mesh, the observed input surface and the retrieved shapes'
        meshes).
      parameters:
        - name: format
          in: query
          description: "Mesh encoding: binary PLY, OBJ, glTF binary, or USDZ (a zip-packed USD stage for AR Quick Look and RealityKit on iOS: STORED, 64-byte aligned, one Mesh with normals and a UsdPreviewSurface material, metersPerUnit 1, upAxis Y)."
          schema: { type: string, enum: [ply, obj, glb, usdz], default: ply }
        - name: resolution
          in: query
          description: Resolution of the result (32 = the 3D-EPN alone).
          schema: { type: integer, enum: [32, 64, 128], default: 128 }
        - name: include_coarse
          in: query
          description: Also return the coarse 32³ mesh (JSON answer). A flag without a value means true.
          schema: { type: boolean, default: false }
          allowEmptyValue: true
        - name: include_neighbours
          in: query
          description: Also return the retrieved database shapes' meshes (JSON answer).
          schema: { type: boolean, default: false }
          allowEmptyValue: true
        - name: include_input
          in: query
          description: Also return the observed surface of the input (JSON answer).
          schema: { type: boolean, default: false }
          allowEmptyValue: true
        - name: k
          in: query
          description: Neighbours to retrieve.
          schema: { type: integer, minimum: 1, maximum: 10, default: 3 }
        - name: max_triangles
          in: query
          description: "Simplify the completed mesh (meshoptimizer's edge collapse) to at most this many triangles (a 128³ completion has ~75k). Alone it is a cap: the answer has at most this many triangles (past the default bound of 0.01 of the extent, and by vertex clustering where the collapse can go no lower), and reports the error reached. With `max_simplify_error` that bound wins and may stop it first; the answer says what was reached (`simplification`, `X-Shapecomplete-Simplify-*`). Out of range is a 422. Every returned mesh is in GPU order (vertex cache and vertex fetch) with or without it."
          schema: { type: integer, minimum: 12, maximum: 2000000 }
        - name: max_simplify_error
          in: query
          description: "The simplification's error bound, relative to the mesh's extent (the largest side of its bounding box); 0.01 is about one 128³ voxel of an object that fills the cube. Only with `max_triangles` (else 422). Given, it wins over `max_triangles` (the answer may stay above the budget, `reached: false`); left out, `max_triangles` is a cap."
          schema: { type: number, exclusiveMinimum: 0, maximum: 1 }
        - name: floor
          in: query
          description: "The floor policy: remove (find the floor's sheet in the grid and remove it, see `Tsdf.floor`) or keep. For a JSON body it fills in `tsdf.floor` or `frames.floor` (the same value in both places, else 422)."
          schema: { type: string, enum: [remove, keep], default: remove }
        - name: Accept
          in: header
          description: "`application/json` for the JSON answer; anything else gets the mesh bytes."
          schema: { type: string }
        - name: X-Request-Id
          in: header
          description: "The request's id (1 to 128 ASCII letters, digits and `-_.:/+=@`), echoed in the answer's X-Request-Id and on the server's log lines; without one, or with any other value (longer, other characters), the server makes a 32-hex-digit id: a bad id is never refused. Every route accepts it."
          schema: { type: string }
        - name: traceparent
          in: header
          description: "W3C trace context (with `tracestate`): when the server exports traces (`serve --otlp-endpoint`), the request's span is a child of this one. A missing or invalid one starts a new trace; it is never an error. Every route accepts it."
          schema: { type: string, example: "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01" }
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema:
              type: string
              format: binary
              description: |
                A `.sdf` file: three little-endian u64 (X, Y, Z) = (32, 32, 32), then X·Y·Z
                little-endian f32, x fastest; unknown voxels `-inf` (24 + 131072 bytes).
                Any bytes may be sent; bytes that are not such a file (truncated, garbled,
                other sizes) are a 400, other dims or NaN / +inf voxels a 422.
          application/json:
            schema: { $ref: '#/components/schemas/CompleteRequest' }
            examples:
              tsdf:
                summary: "A TSDF (its data abbreviated here: send all 131072 bytes, base64; as it stands it is a 400)"
                value:
                  tsdf: { dims: [32, 32, 32], data_base64: "AACAfwAAgH8A…" }
                  options: { resolution: 128, format: glb }
              frames:
                summary: "Depth frames: two 32×24 views of a small table (raw u16 millimetres; a real request that completes)"
                value:
                  frames:
                    intrinsics: { width: 32, height: 24, fx: 28, fy: 28, cx: 15.5, cy: 11.5 }
                    depth_scale: 1000
                    depth_max: 4.0
                    empty_pixels: free
                    box: { origin: [-0.5, -0.5, -0.5], size: [1, 1, 1] }
                    frames:
                      - depth_u16_base64: "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAANAG0AYAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADkGOQY5BjkGOQY5BjkGOQY5BgAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAC7BbsFuwW7BbsFuwW7BbsFuwW7BbsFuwW7BbsFuwW7BQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAlAVkBU8FTwVPBU8FTwVPBU8FTwVPBU8FTwVPBU8FTwVPBU8FAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAhQVWBSkFAAXxBPEE8QTxBPEE8QTxBPEE8QTxBPEE8QQxBQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAMsF6AUAABwF9ATOBKoEoASgBKAEoASgBKAEoASgBM8EAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADwBf0FAAAAAAAASgfCBJ8EfgReBFkEWQRZBFkEewSTBQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAGAYTBgAAAAAAAHMHAAAAAJUEdARVBDgEHAQyBM4FqwUAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAEEGKgYAAAAAAAAAAAAAAAAAAAAAAABMBC8EVAToBcMFAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAABtBkEGAAAAAAAAAAAAAAAAAAAAAAAAfARdBAAAAwbvBQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAABZBgAAAAAAAAAAAAAAAAAAAAAAAJIEcgQAAB4GMAYAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAACpBJMEAAA7BgAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAwQS5BAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAANoE4gQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAD1BA4FAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADkFEAU8BQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"
                        pose: [0.825336, 0.267697, -0.497151, 0.734035, 0.0, -0.880471, -0.4741, 0.7, -0.564642, 0.391291, -0.726684, 1.072936, 0.0, 0.0, 0.0, 1.0]
                      - depth_u16_base64: "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAANAG0AbQBtAGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADkGOQY5BjkGOQY5BjkGOQY5BjkGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAALsFuwW7BbsFuwW7BbsFuwW7BbsFuwW7BSkGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAE8FTwVPBU8FTwVPBU8FTwVPBU8FTwVPBWAF0wUAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADxBPEE8QTxBPEE8QTxBPEE8QTxBPEE8QTxBPEEHgWGBTsGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAACAXVBKUEoASgBKAEoASgBKAEoASgBKAEoATiBAAAbgZsBgAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAHQXEBJYEawRZBFkEWQRZBFkEWQRgBKsEAAAAAIoGoAYAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAEEFCgVABYYEXQQ2BBkEGQQZBDQEeQQAAAAAAACnBtcGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAC0FVAUAAAAATwQpBAUECwRLBAAAAAAAAAAAxQYAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAABSBWgFAAAAAAAAYwQcBEkEAAAAAAAAAAAAAOQGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAeQV+BQAAAAAAAAAAVQRgBAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAKIFkwUAAAAAAAAAAG8EeAQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADOBaoF7wUAAAAAAACKBJEEAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADBBQAAAAAAAAAApgSrBAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAMMExgQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADjBOIEAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAwUABQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"
                        pose: [-0.588501, 0.383308, -0.711858, 1.051045, -0.0, -0.880471, -0.4741, 0.7, -0.808496, -0.279008, 0.518158, -0.765051, 0.0, 0.0, 0.0, 1.0]
                  options: { resolution: 64, format: usdz }
      responses:
        '200':
          description: The completed mesh (or the JSON answer).
          headers:
            X-Request-Id: { description: "The request's id (the client's, or one the server made); on every answer, errors too.", schema: { type: string } }
            traceparent: { description: "Only when the server exports traces: the W3C trace context of the request's server span (errors too).", schema: { type: string } }
            X-Shapecomplete-Class: { description: The most probable class., schema: { type: string } }
            X-Shapecomplete-Resolution: { description: Resolution of the mesh., schema: { type: integer } }
            X-Shapecomplete-Vertices: { description: Vertices of the mesh., schema: { type: integer } }
            X-Shapecomplete-Triangles: { description: Triangles of the mesh., schema: { type: integer } }
            X-Shapecomplete-Empty-Pixels: { description: "Depth frames: what pixels without a reading were taken for (free or unknown; see empty_pixels).", schema: { type: string, enum: [free, unknown] } }
            X-Shapecomplete-Triangles-Before: { description: "With max_triangles: triangles of the mesh before the simplification.", schema: { type: integer } }
            X-Shapecomplete-Simplify-Error: { description: "With max_triangles: the surface's deviation, relative to the mesh's extent (0 when nothing was collapsed).", schema: { type: number } }
            X-Shapecomplete-Simplify-Error-Absolute: { description: "With max_triangles: the same in the mesh's units (world units with a box, else the object frame).", schema: { type: number } }
            X-Shapecomplete-Simplify-Reached: { description: "With max_triangles: true when the mesh fits the budget, false when the caller's max_simplify_error stopped the simplification first.", schema: { type: boolean } }
            X-Shapecomplete-Total-Ms: { description: Server time of the request., schema: { type: number } }
            Server-Timing:
              description: Per-stage times, e.g. `fuse;dur=1.2, classify;dur=2.9, predict;dur=11.0, mesh;dur=20.4, optimize;dur=3.1, total;dur=43.2`.
              schema: { type: string }
            Content-Disposition: { description: 'attachment; filename="completion_<resolution>.<format>"', schema: { type: string } }
          content:
            application/octet-stream:
              schema: { type: string, format: binary, description: Binary little-endian PLY (format=ply). }
            text/plain:
              schema: { type: string, description: Wavefront OBJ (format=obj). }
            model/gltf-binary:
              schema: { type: string, format: binary, description: glTF 2.0 binary (format=glb). }
            model/vnd.usdz+zip:
              schema: { type: string, format: binary, description: "USDZ (format=usdz): a zip archive, entries STORED and 64-byte aligned, the root layer `shapecomplete.usda` first: metersPerUnit 1, upAxis Y, defaultPrim `shapecomplete` with one Mesh (points, triangles, vertex normals, extent) bound to a UsdPreviewSurface material (neutral grey; the same as a constant displayColor)." }
            application/json:
              schema: { $ref: '#/components/schemas/CompleteResponse' }
        '400': { $ref: '#/components/responses/Malformed' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Invalid' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
        '504': { $ref: '#/components/responses/Timeout' }
  /v1/models:
    get:
      operationId: models
      summary: The models, classes, resolutions, formats and limits of this server.
      responses:
        '200':
          description: Model information.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Models' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v2/health/live:
    get:
      operationId: live
      summary: Liveness — 200 as soon as the server listens.
      security: []
      responses:
        '200':
          description: Live.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Status' }
              example: { status: live }
  /v2/health/ready:
    get:
      operationId: ready
      summary: Readiness — 200 once the models (and database) are loaded; 503 while loading, after a failed load, and while draining.
      security: []
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Status' }
              example: { status: ready }
        '503':
          description: Not ready.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Status' }
              examples:
                loading: { value: { status: loading } }
                draining: { value: { status: draining } }
                failed: { value: { status: failed, error: "opening the models in models: model file models/classifier.onnx not found" } }
  /metrics:
    get:
      operationId: metrics
      summary: Prometheus metrics (text exposition format 0.0.4).
      security: []
      description: |
        * `shapecomplete_requests_total{protocol, route, status}` — counter; `protocol` is
          `http` or `grpc`, `route` the matched path (`/v1/complete`, …, `unmatched`) or the
          gRPC method, `status` the HTTP status or the gRPC code name (`Ok`,
          `InvalidArgument`, …).
        * `shapecomplete_request_duration_seconds{protocol, route}` — histogram.
        * `shapecomplete_stage_duration_seconds{stage}` — histogram; stages `fuse`,
          `floor`, `heading`, `classify`, `predict`, `retrieve`, `synthesize_64`, `synthesize_128`,
          `mesh`, `heading_restore`, `optimize`.
        * `shapecomplete_rejected_total{reason}` — counter; `overloaded`, `timeout`,
          `unavailable`, `unauthenticated`, `rate_limited`.
        * `shapecomplete_rate_limited_total{client}` — counter; completion requests over
          the per-client rate limit, by the API key's client name (`anonymous` for the
          clients without a key, which are limited per peer address).
        * `shapecomplete_in_flight`, `shapecomplete_queued`, `shapecomplete_ready` — gauges.
      responses:
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: { type: string }
components:
  securitySchemes:
    apiKey:
      type: http
      scheme: bearer
      description: |
        An API key from `shapecomplete keygen NAME`, enforced only when the server runs
        with `--api-keys FILE` (the file holds the keys' SHA-256 digests and client
        names; SIGHUP reloads it).
  responses:
    Unauthorized:
      description: The server needs an API key and the request has none, a malformed `Authorization` header, or an unknown key (one answer for all three).
      headers:
        WWW-Authenticate: { schema: { type: string, const: Bearer } }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
          example: { error: "unauthenticated: this server needs an API key (Authorization: Bearer <key>)" }
    RateLimited:
      description: This client is over its rate limit (`--rate-limit`, `--burst`). Retry after `Retry-After` seconds (the time until its next token, rounded up).
      headers:
        Retry-After: { schema: { type: integer, minimum: 1 } }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
          example: { error: "rate limited: over this client's limit of 5/s (burst 5); retry in 1 s" }
    Malformed:
      description: "Malformed request: bad JSON, bad base64, a PNG that does not decode, a truncated or garbled `.sdf`, a TSDF byte count that does not match its dims."
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
          example: { error: "body: not a valid .sdf file: grid file with dims [32, 32, 32] needs 131072 bytes of voxels but has 131062 (file truncated)" }
    Invalid:
      description: "Well-formed but invalid: dims other than 32³, NaN or +inf voxels, a pose that is not rigid or not 4×4, zero or negative intrinsics, a box side of 0, a frame of the wrong size or bit depth, too many frames, bad option values, unknown fields or query parameters, JSON values of the wrong type."
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
          example: { error: "frames.frames[1].pose: pose is not invertible as a rigid transform: the 3×3 part is not a rotation (|RᵀR − I| = 3.00e0, det = 2.0000); poses must be rigid camera-to-world transforms" }
    TooLarge:
      description: The body is over the configured limit (`limits.body_limit_bytes`).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    UnsupportedMediaType:
      description: The content type is neither `application/octet-stream` nor `application/json`.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Internal:
      description: The server failed (a model error or a caught panic); it keeps serving.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Unavailable:
      description: Overloaded (all completion slots and the queue are full), or not ready (loading, failed load). Retry after `Retry-After` seconds.
      headers:
        Retry-After: { schema: { type: integer } }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
    Timeout:
      description: The request did not finish within the time limit (`limits.timeout_secs`, queueing included).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/Error' }
  schemas:
    Error:
      type: object
      required: [error]
      properties:
        error: { type: string, description: What is wrong; input errors start with the field's path. }
        request_id: { type: string, description: "The request's id, as in the answer's x-request-id header (the viewer's own 404s carry it in the header only)." }
    Status:
      type: object
      required: [status]
      properties:
        status: { type: string, enum: [live, ready, loading, draining, failed] }
        error: { type: string, description: Why loading failed (status failed). }
    Options:
      type: object
      additionalProperties: false
      properties:
        format: { type: string, enum: [ply, obj, glb, usdz], default: ply }
        resolution: { type: integer, enum: [32, 64, 128], default: 128 }
        include_coarse: { type: boolean, default: false }
        include_neighbours: { type: boolean, default: false }
        include_input: { type: boolean, default: false }
        k: { type: integer, minimum: 1, maximum: 10, default: 3 }
        max_triangles: { type: integer, minimum: 12, maximum: 2000000, description: See the query parameter. }
        max_simplify_error: { type: number, exclusiveMinimum: 0, maximum: 1, description: "See the query parameter; only with max_triangles (left out, max_triangles is a cap)." }
    Box:
      type: object
      additionalProperties: false
      required: [origin, size]
      description: An axis-aligned world box; the 32³ grid covers the cube of its largest side, centred on it.
      properties:
        origin: { type: array, items: { type: number }, minItems: 3, maxItems: 3 }
        size: { type: array, items: { type: number, exclusiveMinimum: 0 }, minItems: 3, maxItems: 3 }
    Tsdf:
      type: object
      additionalProperties: false
      required: [dims, data_base64]
      properties:
        dims: { type: array, items: { type: integer }, description: "Must be [32, 32, 32]." }
        data_base64: { type: string, contentEncoding: base64, description: "X·Y·Z little-endian f32, x fastest (-inf = unknown)." }
        box: { $ref: '#/components/schemas/Box' }
        floor:
          type: string
          enum: [remove, keep]
          default: remove
          description: "remove: find a floor in the grid (object frame, y up: per column the lowest observed voxel at a surface with nothing observed under it; the lowest such sheet holding a fifth of the columns, nearly nothing observed under it, reaching the frame's 3-voxel margin on two sides and 1.3 times wider than the surface above it) and remove it: its voxels and the unobserved ones under it become observed free space (the truncation), or unknown (-inf) in columns next to the object; values nearer than the floor (the object's own surface) above the contact layer are kept. keep: use every voxel as it is."
    Intrinsics:
      type: object
      additionalProperties: false
      required: [width, height, fx, fy, cx, cy]
      properties:
        width: { type: integer, minimum: 1 }
        height: { type: integer, minimum: 1 }
        fx: { type: number, exclusiveMinimum: 0 }
        fy: { type: number, exclusiveMinimum: 0 }
        cx: { type: number }
        cy: { type: number }
    Frame:
      type: object
      additionalProperties: false
      required: [pose]
      description: Exactly one of the three depth fields (else 422).
      oneOf:
        - required: [depth_png_base64]
        - required: [depth_u16_base64]
        - required: [depth_f32_base64]
      properties:
        depth_png_base64: { type: string, contentEncoding: base64, description: A 16-bit grayscale PNG of width × height. }
        depth_u16_base64: { type: string, contentEncoding: base64, description: width · height little-endian u16, row-major. }
        depth_f32_base64: { type: string, contentEncoding: base64, description: "width · height little-endian float32 metres, row-major (ARKit's sceneDepth); 0, NaN and infinity mean no reading, negative values are refused (422). depth_scale does not apply." }
        pose: { type: array, items: { type: number }, minItems: 16, maxItems: 16, description: Camera-to-world, row-major 4×4, rigid. }
        color_base64: { type: string, contentEncoding: base64, description: "Optional colour image of the frame: a PNG (any colour type and bit depth; grey is replicated, alpha dropped, 16-bit samples taken to 8) or a JPEG, of the colour camera's size (color_intrinsics, else the depth intrinsics: colour registered to depth). Every frame carries one, or none does (else 422 naming the first frame without). Its colour is fused into the 128³ voxels with the TSDF's weights and the answer's mesh carries vertex colours: PLY red green blue, OBJ v x y z r g b, GLB COLOR_0, USDZ displayColor. Undecodable data is 400, an image of the wrong size 422, both naming this field." }
    Frames:
      type: object
      additionalProperties: false
      required: [intrinsics, frames]
      properties:
        intrinsics: { $ref: '#/components/schemas/Intrinsics' }
        depth_scale: { type: number, default: 1000, description: Raw units per metre. }
        depth_max: { type: number, description: Readings beyond this depth (metres) are ignored; default none. }
        box:
          $ref: '#/components/schemas/Box'
          description: The world box of the grid (the cube of its largest side, centred), used as given. When absent it is estimated from the observed points above the floor — the connected cluster nearest the centre of the views, its bounds ignoring 0.5 % at each end of each axis, fitted with the object frame's 3-voxel margin — and returned as `estimated_box`.
        empty_pixels:
          type: string
          enum: [auto, unknown, free]
          default: auto
          description: "What pixels without a reading mean: `unknown` (nothing: a sensor's dropouts), `free` (free space up to depth_max: a segmented object, or a render of it alone), or `auto`, decided per capture: free when no floor was found and at most 1 % of the sampled readings lie outside the object's box (the given box, or the estimated grid cube) grown by 2 voxels of the 32³ grid, else unknown. The decision comes back in the answer's `empty_pixels`."
        camera_convention:
          type: string
          enum: [opencv, opengl, arkit]
          default: opencv
          description: "The poses' camera axes: opencv (x right, y down, z forward) or opengl / arkit (x right, y up, looking along −z; pose_cv = pose_gl · diag(1, −1, −1, 1)). Images are read the same way in both."
        up:
          type: array
          items: { type: number }
          minItems: 3
          maxItems: 3
          default: [0, 1, 0]
          description: The world's up axis, along one of ±x, ±y, ±z (any length, within 0.5°), e.g. [0, 0, 1] for a z-up world. Other directions are refused (a box axis-aligned in the client's world would not stay axis-aligned).
        floor:
          type: string
          enum: [remove, keep]
          default: remove
          description: "remove: find the support plane under the object (perpendicular to up, the lowest dense horizontal layer with almost nothing below it, wider than what stands on it, every camera above it; with a box, looked for around the box) and drop its readings and those below it; their rays count as observed free space. A client's box stays as given; floor readings inside it are dropped too. keep: fuse every reading."
        color_intrinsics:
          $ref: '#/components/schemas/Intrinsics'
          description: The camera of the frames' colour images (color_base64) when it is not the depth camera; its width and height are the images' size. Absent, colour is registered to depth (same camera and size). Given (or depth_to_color given) while no frame carries colour is 422.
        depth_to_color:
          type: array
          items: { type: number }
          minItems: 16
          maxItems: 16
          description: Depth-camera coordinates to colour-camera coordinates, row-major 4×4, rigid, metres, in the camera_convention's camera axes (default the identity).
        frames: { type: array, items: { $ref: '#/components/schemas/Frame' }, minItems: 1 }
    CompleteRequest:
      type: object
      additionalProperties: false
      description: Exactly one of `tsdf` and `frames` (else 422).
      oneOf:
        - required: [tsdf]
        - required: [frames]
      properties:
        tsdf: { $ref: '#/components/schemas/Tsdf' }
        frames: { $ref: '#/components/schemas/Frames' }
        options: { $ref: '#/components/schemas/Options' }
    Mesh:
      type: object
      required: [format, content_type, data_base64, vertices, triangles]
      properties:
        format: { type: string, enum: [ply, obj, glb, usdz] }
        content_type: { type: string, examples: [application/octet-stream, "text/plain; charset=utf-8", model/gltf-binary, model/vnd.usdz+zip] }
        data_base64: { type: string, contentEncoding: base64 }
        vertices: { type: integer }
        triangles: { type: integer }
    Neighbour:
      type: object
      required: [index, id, class, distance, mesh]
      properties:
        index: { type: integer }
        id: { type: string }
        class: { type: string }
        distance: { type: number, description: Euclidean distance between the retrieval embeddings. }
        mesh: { oneOf: [ { $ref: '#/components/schemas/Mesh' }, { type: 'null' } ] }
    Timings:
      type: object
      description: Milliseconds per stage; null for a stage that did not run. `total` is the request's server time (queueing, decoding and encoding included).
      required: [fuse, floor, heading, classify, predict, retrieve, synthesize_64, synthesize_128, mesh, heading_restore, optimize, total]
      properties:
        fuse: { type: [number, 'null'] }
        floor: { type: [number, 'null'], description: "Looking for (and removing) the floor of a TSDF (floor remove)." }
        heading: { type: [number, 'null'], description: "Yaw search and turn into the canonical frame (on by default; null with serve --heading canonical)." }
        classify: { type: [number, 'null'] }
        predict: { type: [number, 'null'] }
        retrieve: { type: [number, 'null'] }
        synthesize_64: { type: [number, 'null'] }
        synthesize_128: { type: [number, 'null'] }
        mesh: { type: [number, 'null'] }
        heading_restore: { type: [number, 'null'], description: "The answer's coarse DF and neighbour meshes turned back into the scan's frame (the final mesh's vertices are turned in mesh; on by default; null with serve --heading canonical)." }
        optimize: { type: [number, 'null'], description: "Every returned mesh put in GPU order, and the final one simplified with max_triangles." }
        total: { type: number }
    CompleteResponse:
      type: object
      required: [resolution, format, mesh, coarse_mesh, input_mesh, class, class_probabilities, neighbours, timings_ms, known_voxels, frames, floor_removed, floor, estimated_box, empty_pixels, weak_observations, simplification]
      properties:
        resolution: { type: integer, enum: [32, 64, 128] }
        format: { type: string, enum: [ply, obj, glb, usdz] }
        mesh: { $ref: '#/components/schemas/Mesh' }
        coarse_mesh: { oneOf: [ { $ref: '#/components/schemas/Mesh' }, { type: 'null' } ] }
        input_mesh: { oneOf: [ { $ref: '#/components/schemas/Mesh' }, { type: 'null' } ] }
        class: { type: string }
        class_probabilities: { type: object, additionalProperties: { type: number } }
        neighbours: { type: array, items: { $ref: '#/components/schemas/Neighbour' }, description: Nearest first. }
        timings_ms: { $ref: '#/components/schemas/Timings' }
        known_voxels: { type: integer, description: Observed voxels of the (fused) input. }
        frames: { type: integer, description: Depth frames fused (0 for a TSDF). }
        floor_removed: { type: boolean, description: Whether a floor was found and removed (its readings dropped before fusion for depth frames, its voxels changed for a TSDF). }
        floor:
          description: The removed floor, or null.
          oneOf:
            - type: 'null'
            - type: object
              required: [plane, height, tolerance, removed_points, changed_voxels]
              properties:
                plane: { type: array, items: { type: number }, minItems: 4, maxItems: 4, description: "[nx, ny, nz, d] with n · p + d = 0 in the client's world (for a TSDF without a box, the object frame); n is the up axis." }
                height: { type: number, description: "Height of the plane along up (-d)." }
                tolerance: { type: number, description: "Readings up to this far above the plane (metres) counted as floor; for a TSDF, the half thickness of the contact layer removed with it." }
                removed_points: { type: integer, description: Readings dropped over all frames (on the floor or below it; 0 for a TSDF). }
                changed_voxels: { type: integer, description: TSDF voxels changed to free or unknown (0 for depth frames). }
        estimated_box:
          description: The object's box estimated from the points (client's world; the grid covers it with the 3-voxel margin), or null when the request named the box or sent a TSDF.
          oneOf:
            - type: 'null'
            - type: object
              required: [origin, size]
              properties:
                origin: { type: array, items: { type: number }, minItems: 3, maxItems: 3 }
                size: { type: array, items: { type: number }, minItems: 3, maxItems: 3 }
        empty_pixels:
          description: What the capture stage took depth pixels without a reading for, or null for a TSDF.
          oneOf:
            - type: 'null'
            - type: object
              required: [requested, applied, background_share, floor]
              properties:
                requested: { type: string, enum: [auto, unknown, free], description: The policy asked for (auto when the request left it out). }
                applied: { type: string, enum: [unknown, free], description: The policy applied. }
                background_share: { type: number, description: "Share of the sampled readings outside the object's box grown by 2 voxels of the 32³ grid (measured whatever was asked; auto takes up to 0.01 for a segmented object)." }
                floor: { type: boolean, description: Whether a floor was found (a background by itself). }
        weak_observations:
          description: "Per level fused (depth frames; empty for a TSDF), the weakly supported observations turned unknown: small isolated pieces of fused surface (a sensor's strays: at most 64 voxels at 128³, 8 at 64³, 2 at 32³, and under 5 % of the largest piece), which the answer does not keep as seen surface."
          type: array
          items:
            type: object
            required: [level, components, voxels]
            properties:
              level: { type: integer, enum: [32, 64, 128] }
              components: { type: integer, description: Pieces removed. }
              voxels: { type: integer, description: Their voxels, now unknown. }
        color:
          description: "Present only when the frames carried colour images (color_base64): how the mesh's vertices got their colour. Seen vertices take the colour fused into the 128³ voxels around them (trilinear over the coloured voxels); the others the colour of the nearest seen vertex along the mesh (their connected part); parts no frame saw are neutral grey (sRGB 179)."
          type: object
          additionalProperties: false
          required: [seen_vertices, carried_vertices, grey_vertices]
          properties:
            seen_vertices: { type: integer }
            carried_vertices: { type: integer }
            grey_vertices: { type: integer }
        simplification:
          description: What the simplification of `mesh` did (with max_triangles), or null.
          oneOf:
            - type: 'null'
            - type: object
              required: [max_triangles, max_error, triangles_before, triangles_after, vertices_before, vertices_after, error, error_absolute, reached]
              properties:
                max_triangles: { type: integer, description: The budget asked for. }
                max_error: { type: number, description: "The error bound used (relative to the mesh's extent): the caller's, or without one the default 0.01 the collapse tried first (error may then exceed it)." }
                triangles_before: { type: integer, description: Triangles of the marching-cubes mesh. }
                triangles_after: { type: integer, description: Triangles of the returned mesh. }
                vertices_before: { type: integer }
                vertices_after: { type: integer }
                error: { type: number, description: "The surface's deviation, relative to the mesh's extent (0: nothing collapsed)." }
                error_absolute: { type: number, description: "The same in the mesh's units (world units with a box, else the object frame)." }
                reached: { type: boolean, description: Whether the mesh fits the budget; false only when the caller's max_simplify_error stopped it first. }
    Models:
      type: object
      required: [classes, resolutions, database_shapes, epn, classifier, formats, limits]
      properties:
        classes: { type: array, items: { type: string } }
        resolutions: { type: array, items: { type: integer } }
        database_shapes: { type: integer }
        epn: { type: object, additionalProperties: { type: string } }
        classifier: { type: object, additionalProperties: { type: string } }
        formats: { type: array, items: { type: string } }
        limits:
          type: object
          properties:
            body_limit_bytes: { type: integer }
            max_frames: { type: integer }
            max_frame_pixels: { type: integer }
            max_k: { type: integer }
            max_concurrent: { type: integer }
            queue: { type: integer }
            timeout_secs: { type: number }
