// shapecomplete viewer: picks or uploads a partial scan (.sdf), calls POST /v1/complete
// and shows the partial input, the 3D-EPN prediction and the final mesh in three
// orbitable WebGL views. No libraries: a PLY reader, a little matrix code and one
// shader pair.
'use strict';

(() => {
  // ------------------------------------------------------------------ PLY reader

  const PLY_TYPES = {
    char: [1, 'getInt8'], int8: [1, 'getInt8'],
    uchar: [1, 'getUint8'], uint8: [1, 'getUint8'],
    short: [2, 'getInt16'], int16: [2, 'getInt16'],
    ushort: [2, 'getUint16'], uint16: [2, 'getUint16'],
    int: [4, 'getInt32'], int32: [4, 'getInt32'],
    uint: [4, 'getUint32'], uint32: [4, 'getUint32'],
    float: [4, 'getFloat32'], float32: [4, 'getFloat32'],
    double: [8, 'getFloat64'], float64: [8, 'getFloat64'],
  };

  /** Finds the byte offset just past "end_header\n" (or "\r\n"), or -1. */
  function headerEnd(bytes) {
    const marker = 'end_header';
    const limit = Math.min(bytes.length, 1 << 16);
    outer: for (let i = 0; i + marker.length < limit; i++) {
      for (let k = 0; k < marker.length; k++) {
        if (bytes[i + k] !== marker.charCodeAt(k)) continue outer;
      }
      let j = i + marker.length;
      if (bytes[j] === 13) j++;
      if (bytes[j] === 10) return j + 1;
    }
    return -1;
  }

  /**
   * Parses a PLY file (binary little/big endian or ascii) into an indexed triangle
   * mesh: { positions: Float32Array, normals: Float32Array|null, indices: Uint32Array,
   * vertexCount, triangleCount }. Polygons are fan-triangulated. Throws an Error that
   * says what is wrong.
   */
  function parsePly(buffer) {
    const bytes = new Uint8Array(buffer);
    if (bytes.length < 4 || String.fromCharCode(...bytes.subarray(0, 3)) !== 'ply') {
      throw new Error('not a PLY file (it does not start with "ply")');
    }
    const end = headerEnd(bytes);
    if (end < 0) throw new Error('PLY header has no end_header line');
    const lines = new TextDecoder('ascii').decode(bytes.subarray(0, end)).split(/\r?\n/);
    let format = null;
    const elements = [];
    for (const raw of lines.slice(1)) {
      const w = raw.trim().split(/\s+/);
      if (w[0] === '' || w[0] === 'comment' || w[0] === 'obj_info' || w[0] === 'end_header') continue;
      if (w[0] === 'format') {
        format = w[1];
      } else if (w[0] === 'element') {
        const count = Number(w[2]);
        if (!Number.isInteger(count) || count < 0) throw new Error(`PLY element ${w[1]} has a bad count "${w[2]}"`);
        elements.push({ name: w[1], count, props: [] });
      } else if (w[0] === 'property') {
        const el = elements[elements.length - 1];
        if (!el) throw new Error('PLY property before any element');
        if (w[1] === 'list') {
          if (!PLY_TYPES[w[2]] || !PLY_TYPES[w[3]]) throw new Error(`PLY list property ${w[4]} has an unknown type`);
          el.props.push({ name: w[4], list: true, countType: w[2], itemType: w[3] });
        } else {
          if (!PLY_TYPES[w[1]]) throw new Error(`PLY property ${w[2]} has unknown type "${w[1]}"`);
          el.props.push({ name: w[2], list: false, type: w[1] });
        }
      } else {
        throw new Error(`PLY header line not understood: "${raw}"`);
      }
    }
    if (!['binary_little_endian', 'binary_big_endian', 'ascii'].includes(format)) {
      throw new Error(`PLY format "${format}" is not supported`);
    }
    const vertexEl = elements.find((e) => e.name === 'vertex');
    const faceEl = elements.find((e) => e.name === 'face');
    if (!vertexEl) throw new Error('PLY file has no vertex element');
    const pIndex = (name) => vertexEl.props.findIndex((p) => p.name === name && !p.list);
    const xyz = ['x', 'y', 'z'].map(pIndex);
    if (xyz.some((i) => i < 0)) throw new Error('PLY vertices lack x, y or z');
    const nxyz = ['nx', 'ny', 'nz'].map(pIndex);
    const hasNormals = nxyz.every((i) => i >= 0);
    const n = vertexEl.count;
    const positions = new Float32Array(n * 3);
    const normals = hasNormals ? new Float32Array(n * 3) : null;
    const tris = [];

    // A reader yields the next scalar of a given type.
    let next;
    if (format === 'ascii') {
      const tokens = new TextDecoder('ascii').decode(bytes.subarray(end)).split(/\s+/).filter((t) => t !== '');
      let t = 0;
      next = () => {
        if (t >= tokens.length) throw new Error('PLY ascii body ends early');
        const v = Number(tokens[t++]);
        if (Number.isNaN(v)) throw new Error(`PLY ascii body has a non-number "${tokens[t - 1]}"`);
        return v;
      };
    } else {
      const view = new DataView(buffer, bytes.byteOffset);
      const little = format === 'binary_little_endian';
      let off = end;
      next = (type) => {
        const [size, getter] = PLY_TYPES[type];
        if (off + size > view.byteLength) throw new Error('PLY file is truncated');
        const v = view[getter](off, little);
        off += size;
        return v;
      };
    }

    for (const el of elements) {
      const isVertex = el === vertexEl;
      const isFace = el === faceEl;
      const faceProp = isFace ? el.props.findIndex((p) => p.list && (p.name === 'vertex_indices' || p.name === 'vertex_index')) : -1;
      if (isFace && faceProp < 0) throw new Error('PLY faces have no vertex_indices list');
      const row = new Float64Array(el.props.length);
      for (let r = 0; r < el.count; r++) {
        for (let p = 0; p < el.props.length; p++) {
          const prop = el.props[p];
          if (!prop.list) {
            row[p] = next(prop.type);
            continue;
          }
          const count = next(prop.countType);
          if (p === faceProp) {
            if (count < 3) throw new Error(`PLY face ${r} has ${count} vertices`);
            const first = next(prop.itemType);
            let prev = next(prop.itemType);
            for (let k = 2; k < count; k++) {
              const cur = next(prop.itemType);
              tris.push(first, prev, cur);
              prev = cur;
            }
          } else {
            for (let k = 0; k < count; k++) next(prop.itemType);
          }
        }
        if (isVertex) {
          for (let a = 0; a < 3; a++) {
            const v = row[xyz[a]];
            if (!Number.isFinite(v)) throw new Error(`PLY vertex ${r} has a non-finite coordinate`);
            positions[r * 3 + a] = v;
            if (normals) normals[r * 3 + a] = row[nxyz[a]];
          }
        }
      }
    }
    const indices = Uint32Array.from(tris);
    for (let i = 0; i < indices.length; i++) {
      if (indices[i] >= n || tris[i] < 0) throw new Error(`PLY face index ${tris[i]} is out of range (${n} vertices)`);
    }
    return { positions, normals, indices, vertexCount: n, triangleCount: indices.length / 3 };
  }

  /** Area-weighted vertex normals of an indexed triangle mesh. */
  function computeNormals(positions, indices) {
    const out = new Float32Array(positions.length);
    for (let t = 0; t < indices.length; t += 3) {
      const a = indices[t] * 3, b = indices[t + 1] * 3, c = indices[t + 2] * 3;
      const ux = positions[b] - positions[a], uy = positions[b + 1] - positions[a + 1], uz = positions[b + 2] - positions[a + 2];
      const vx = positions[c] - positions[a], vy = positions[c + 1] - positions[a + 1], vz = positions[c + 2] - positions[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (const i of [a, b, c]) {
        out[i] += nx; out[i + 1] += ny; out[i + 2] += nz;
      }
    }
    for (let i = 0; i < out.length; i += 3) {
      const l = Math.hypot(out[i], out[i + 1], out[i + 2]) || 1;
      out[i] /= l; out[i + 1] /= l; out[i + 2] /= l;
    }
    return out;
  }

  function meshBounds(positions) {
    const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < positions.length; i += 3) {
      for (let a = 0; a < 3; a++) {
        const v = positions[i + a];
        if (v < min[a]) min[a] = v;
        if (v > max[a]) max[a] = v;
      }
    }
    return { min, max };
  }

  // ------------------------------------------------------------------ matrices (column-major)

  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }

  function lookAt(eye, target, up) {
    let zx = eye[0] - target[0], zy = eye[1] - target[1], zz = eye[2] - target[2];
    let l = Math.hypot(zx, zy, zz) || 1;
    zx /= l; zy /= l; zz /= l;
    let xx = up[1] * zz - up[2] * zy, xy = up[2] * zx - up[0] * zz, xz = up[0] * zy - up[1] * zx;
    l = Math.hypot(xx, xy, xz) || 1;
    xx /= l; xy /= l; xz /= l;
    const yx = zy * xz - zz * xy, yy = zz * xx - zx * xz, yz = zx * xy - zy * xx;
    return new Float32Array([
      xx, yx, zx, 0, xy, yy, zy, 0, xz, yz, zz, 0,
      -(xx * eye[0] + xy * eye[1] + xz * eye[2]),
      -(yx * eye[0] + yy * eye[1] + yz * eye[2]),
      -(zx * eye[0] + zy * eye[1] + zz * eye[2]), 1,
    ]);
  }

  function upper3(m) {
    return new Float32Array([m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]]);
  }

  function hexColor(hex) {
    const v = parseInt(hex.replace('#', ''), 16);
    return [((v >> 16) & 255) / 255, ((v >> 8) & 255) / 255, (v & 255) / 255];
  }

  // ------------------------------------------------------------------ WebGL view

  const MESH_VS = `
    attribute vec3 aPos;
    attribute vec3 aNormal;
    uniform mat4 uView;
    uniform mat4 uProj;
    uniform mat3 uNormalMat;
    varying vec3 vNormal;
    varying vec3 vViewPos;
    void main() {
      vec4 p = uView * vec4(aPos, 1.0);
      vViewPos = p.xyz;
      vNormal = uNormalMat * aNormal;
      gl_Position = uProj * p;
    }`;

  const MESH_FS = `
    precision mediump float;
    varying vec3 vNormal;
    varying vec3 vViewPos;
    uniform vec3 uColor;
    void main() {
      vec3 v = normalize(-vViewPos);
      vec3 n = normalize(vNormal);
      // Two-sided: open surfaces (the partial scan) are lit from either side.
      if (dot(n, v) < 0.0) n = -n;
      vec3 key = normalize(vec3(-0.45, 0.75, 0.5));
      vec3 fill = normalize(vec3(0.6, -0.1, 0.8));
      float diffuse = 0.62 * max(dot(n, key), 0.0) + 0.28 * max(dot(n, fill), 0.0);
      float ambient = 0.22 + 0.08 * n.y;
      float spec = 0.18 * pow(max(dot(reflect(-key, n), v), 0.0), 28.0);
      gl_FragColor = vec4(uColor * (ambient + diffuse) + vec3(spec), 1.0);
    }`;

  const LINE_VS = `
    attribute vec3 aPos;
    uniform mat4 uView;
    uniform mat4 uProj;
    void main() { gl_Position = uProj * uView * vec4(aPos, 1.0); }`;

  const LINE_FS = `
    precision mediump float;
    uniform vec3 uColor;
    void main() { gl_FragColor = vec4(uColor, 1.0); }`;

  const BACKGROUND = hexColor('#f6f7f9');
  const GRID_COLOR = hexColor('#e3e6eb');
  const FOV = (35 * Math.PI) / 180;
  const DEFAULT_CAMERA = { yaw: 0.65, pitch: 0.42, zoom: 1 };
  /** The object frame: meshes inside the cube [0, 32]³ are framed alike in every view. */
  const FRAME = { size: 32, centre: [16, 14.5, 16], radius: 19 };

  function compile(gl, vs, fs) {
    const prog = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const sh = gl.createShader(type);
      gl.shaderSource(sh, src);
      gl.compileShader(sh);
      if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(`shader: ${gl.getShaderInfoLog(sh)}`);
      gl.attachShader(prog, sh);
    }
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(`shader link: ${gl.getProgramInfoLog(prog)}`);
    return prog;
  }

  /** One canvas showing one mesh, with orbit (drag), zoom (wheel / pinch) and keys. */
  class MeshView {
    constructor(canvas, { color, onCamera = null, placeholder = null }) {
      this.canvas = canvas;
      this.color = hexColor(color);
      this.onCamera = onCamera;
      this.placeholder = placeholder;
      this.camera = { ...DEFAULT_CAMERA };
      this.mesh = null;
      this.showGrid = true;
      this.pending = false;
      this.gl = null;
      this.error = null;
      canvas.tabIndex = 0;
      canvas.addEventListener('webglcontextlost', (e) => {
        e.preventDefault();
        this.gl = null;
        this.setPlaceholder('The WebGL context was lost; it comes back when the browser allows.');
      });
      canvas.addEventListener('webglcontextrestored', () => {
        this.initGl();
        if (this.mesh) this.upload(this.mesh);
        this.setPlaceholder(this.mesh ? null : this.idleText);
        this.requestDraw();
      });
      this.idleText = placeholder ? placeholder.textContent : '';
      this.initGl();
      this.bindControls();
      new ResizeObserver(() => this.requestDraw()).observe(canvas);
    }

    initGl() {
      const opts = { antialias: true, alpha: false, depth: true, preserveDrawingBuffer: false };
      const gl = this.canvas.getContext('webgl2', opts) || this.canvas.getContext('webgl', opts);
      if (!gl) {
        this.error = 'WebGL is not available in this browser, so the mesh cannot be drawn (downloads still work).';
        this.setPlaceholder(this.error);
        return;
      }
      this.gl = gl;
      this.isGl2 = typeof WebGL2RenderingContext !== 'undefined' && gl instanceof WebGL2RenderingContext;
      this.uintExt = this.isGl2 || !!gl.getExtension('OES_element_index_uint');
      this.meshProg = compile(gl, MESH_VS, MESH_FS);
      this.lineProg = compile(gl, LINE_VS, LINE_FS);
      this.loc = {};
      for (const [prog, names] of [[this.meshProg, ['uView', 'uProj', 'uNormalMat', 'uColor']], [this.lineProg, ['uView', 'uProj', 'uColor']]]) {
        for (const name of names) this.loc[`${prog === this.meshProg ? 'm' : 'l'}${name}`] = gl.getUniformLocation(prog, name);
      }
      this.buffers = { pos: gl.createBuffer(), normal: gl.createBuffer(), index: gl.createBuffer(), grid: gl.createBuffer() };
      this.drawCount = 0;
    }

    setPlaceholder(text) {
      if (!this.placeholder) return;
      this.placeholder.hidden = !text;
      if (text) this.placeholder.textContent = text;
    }

    /** Shows a parsed mesh (see parsePly), or clears the view with `null`. */
    setMesh(mesh) {
      this.mesh = mesh;
      if (mesh) {
        if (!mesh.normals) mesh.normals = computeNormals(mesh.positions, mesh.indices);
        mesh.bounds = meshBounds(mesh.positions);
        this.fit = this.fitFor(mesh.bounds);
        if (this.gl) this.upload(mesh);
      }
      this.setPlaceholder(mesh ? (this.error || null) : this.idleText);
      this.canvas.dataset.triangles = mesh ? String(mesh.triangleCount) : '0';
      this.requestDraw();
    }

    /** Where the camera looks and how far it stands: the frame for object-frame meshes. */
    fitFor({ min, max }) {
      const inFrame = min.every((v) => v >= -0.5) && max.every((v) => v <= FRAME.size + 0.5);
      if (inFrame) return { centre: FRAME.centre, radius: FRAME.radius, floor: min[1], gridCentre: [16, 16], gridHalf: 16 };
      const centre = [0, 1, 2].map((a) => (min[a] + max[a]) / 2);
      const radius = 0.5 * Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]) || 1;
      return { centre, radius, floor: min[1], gridCentre: [centre[0], centre[2]], gridHalf: radius };
    }

    upload(mesh) {
      const gl = this.gl;
      let { positions, normals, indices } = mesh;
      this.indexType = null;
      if (this.uintExt) {
        this.indexType = gl.UNSIGNED_INT;
      } else if (mesh.vertexCount <= 65536) {
        indices = Uint16Array.from(indices);
        this.indexType = gl.UNSIGNED_SHORT;
      } else {
        // No 32-bit indices: draw unindexed triangles instead.
        const p = new Float32Array(indices.length * 3), nn = new Float32Array(indices.length * 3);
        for (let i = 0; i < indices.length; i++) {
          for (let a = 0; a < 3; a++) {
            p[i * 3 + a] = positions[indices[i] * 3 + a];
            nn[i * 3 + a] = normals[indices[i] * 3 + a];
          }
        }
        positions = p;
        normals = nn;
        indices = null;
      }
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.pos);
      gl.bufferData(gl.ARRAY_BUFFER, positions, gl.STATIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.normal);
      gl.bufferData(gl.ARRAY_BUFFER, normals, gl.STATIC_DRAW);
      if (indices) {
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.buffers.index);
        gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
      }
      this.drawCount = indices ? indices.length : positions.length / 3;
      // A ground grid under the object, over the frame's footprint.
      const { floor, gridCentre, gridHalf } = this.fit;
      const y = floor - 0.02 * gridHalf, lines = [];
      const lo = gridCentre[0] - gridHalf, hi = gridCentre[0] + gridHalf;
      const zlo = gridCentre[1] - gridHalf, zhi = gridCentre[1] + gridHalf;
      for (let k = 0; k <= 8; k++) {
        const x = lo + (k * (hi - lo)) / 8, z = zlo + (k * (zhi - zlo)) / 8;
        lines.push(x, y, zlo, x, y, zhi, lo, y, z, hi, y, z);
      }
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.grid);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(lines), gl.STATIC_DRAW);
      this.gridCount = lines.length / 3;
    }

    setCamera(camera, notify) {
      this.camera = { ...camera };
      this.requestDraw();
      if (notify && this.onCamera) this.onCamera(this, this.camera);
    }

    orbit(dyaw, dpitch, zoomFactor = 1) {
      const c = this.camera;
      const lim = Math.PI / 2 - 0.02;
      this.setCamera({
        yaw: c.yaw + dyaw,
        pitch: Math.max(-lim, Math.min(lim, c.pitch + dpitch)),
        zoom: Math.max(0.25, Math.min(5, c.zoom * zoomFactor)),
      }, true);
    }

    bindControls() {
      const c = this.canvas;
      const pointers = new Map();
      let pinch = 0;
      c.addEventListener('pointerdown', (e) => {
        c.setPointerCapture(e.pointerId);
        pointers.set(e.pointerId, [e.clientX, e.clientY]);
        if (pointers.size === 2) {
          const [a, b] = [...pointers.values()];
          pinch = Math.hypot(a[0] - b[0], a[1] - b[1]);
        }
      });
      c.addEventListener('pointermove', (e) => {
        const last = pointers.get(e.pointerId);
        if (!last) return;
        const now = [e.clientX, e.clientY];
        pointers.set(e.pointerId, now);
        if (pointers.size === 1) {
          this.orbit(-(now[0] - last[0]) * 0.01, (now[1] - last[1]) * 0.01);
        } else if (pointers.size === 2) {
          const [a, b] = [...pointers.values()];
          const d = Math.hypot(a[0] - b[0], a[1] - b[1]);
          if (pinch > 0 && d > 0) this.orbit(0, 0, pinch / d);
          pinch = d;
        }
      });
      const up = (e) => { pointers.delete(e.pointerId); pinch = 0; };
      c.addEventListener('pointerup', up);
      c.addEventListener('pointercancel', up);
      c.addEventListener('wheel', (e) => {
        e.preventDefault();
        const delta = e.deltaMode === 1 ? e.deltaY * 16 : e.deltaY;
        this.orbit(0, 0, Math.exp(delta * 0.0015));
      }, { passive: false });
      c.addEventListener('dblclick', () => this.setCamera(DEFAULT_CAMERA, true));
      c.addEventListener('keydown', (e) => {
        const step = 0.08;
        const moves = {
          ArrowLeft: [step, 0, 1], ArrowRight: [-step, 0, 1], ArrowUp: [0, step, 1], ArrowDown: [0, -step, 1],
          '+': [0, 0, 0.9], '=': [0, 0, 0.9], '-': [0, 0, 1.1],
        };
        if (moves[e.key]) {
          e.preventDefault();
          this.orbit(...moves[e.key]);
        } else if (e.key === '0') {
          this.setCamera(DEFAULT_CAMERA, true);
        }
      });
    }

    requestDraw() {
      if (this.pending) return;
      this.pending = true;
      requestAnimationFrame(() => {
        this.pending = false;
        this.draw();
      });
    }

    draw() {
      const gl = this.gl;
      if (!gl || gl.isContextLost()) return;
      const dpr = window.devicePixelRatio || 1;
      const w = Math.max(1, Math.round(this.canvas.clientWidth * dpr));
      const h = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
      if (this.canvas.width !== w || this.canvas.height !== h) {
        this.canvas.width = w;
        this.canvas.height = h;
      }
      gl.viewport(0, 0, w, h);
      gl.clearColor(BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      if (!this.mesh || !this.fit) return;
      const { yaw, pitch, zoom } = this.camera;
      const { centre, radius } = this.fit;
      const dist = (radius / Math.sin(FOV / 2)) * zoom;
      const eye = [
        centre[0] + dist * Math.cos(pitch) * Math.sin(yaw),
        centre[1] + dist * Math.sin(pitch),
        centre[2] + dist * Math.cos(pitch) * Math.cos(yaw),
      ];
      const view = lookAt(eye, centre, [0, 1, 0]);
      const proj = perspective(FOV, w / h, Math.max(0.01, dist - radius * 3), dist + radius * 3);
      gl.enable(gl.DEPTH_TEST);
      gl.disable(gl.CULL_FACE);

      if (this.showGrid) {
        gl.useProgram(this.lineProg);
        gl.uniformMatrix4fv(this.loc.luView, false, view);
        gl.uniformMatrix4fv(this.loc.luProj, false, proj);
        gl.uniform3fv(this.loc.luColor, GRID_COLOR);
        const a = gl.getAttribLocation(this.lineProg, 'aPos');
        gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.grid);
        gl.enableVertexAttribArray(a);
        gl.vertexAttribPointer(a, 3, gl.FLOAT, false, 0, 0);
        gl.drawArrays(gl.LINES, 0, this.gridCount);
        gl.disableVertexAttribArray(a);
      }

      gl.useProgram(this.meshProg);
      gl.uniformMatrix4fv(this.loc.muView, false, view);
      gl.uniformMatrix4fv(this.loc.muProj, false, proj);
      gl.uniformMatrix3fv(this.loc.muNormalMat, false, upper3(view));
      gl.uniform3fv(this.loc.muColor, this.color);
      const aPos = gl.getAttribLocation(this.meshProg, 'aPos');
      const aNormal = gl.getAttribLocation(this.meshProg, 'aNormal');
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.pos);
      gl.enableVertexAttribArray(aPos);
      gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 0, 0);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers.normal);
      gl.enableVertexAttribArray(aNormal);
      gl.vertexAttribPointer(aNormal, 3, gl.FLOAT, false, 0, 0);
      if (this.indexType) {
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.buffers.index);
        gl.drawElements(gl.TRIANGLES, this.drawCount, this.indexType, 0);
      } else {
        gl.drawArrays(gl.TRIANGLES, 0, this.drawCount);
      }
      gl.disableVertexAttribArray(aPos);
      gl.disableVertexAttribArray(aNormal);
      this.canvas.dataset.drawn = String(Number(this.canvas.dataset.drawn || 0) + 1);
    }
  }

  // ------------------------------------------------------------------ page

  const $ = (sel) => document.querySelector(sel);
  const el = (tag, props = {}, ...children) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(props)) {
      if (k === 'class') e.className = v;
      else if (k === 'dataset') Object.assign(e.dataset, v);
      else if (k.startsWith('aria-') || k === 'role') e.setAttribute(k, v);
      else e[k] = v;
    }
    for (const c of children) e.append(c);
    return e;
  };
  const fmt = (n, digits = 0) => Number(n).toLocaleString('en-US', { maximumFractionDigits: digits, minimumFractionDigits: digits });

  /** An error to show: a title and the service's (or the browser's) message. */
  class ShownError extends Error {
    constructor(title, detail = '') {
      super(`${title}${detail ? `: ${detail}` : ''}`);
      this.title = title;
      this.detail = detail;
    }
  }

  const state = {
    input: null, // { name, label, bytes: ArrayBuffer, class: string|null }
    result: null, // { json, input, resolution, meshBytes }
    busy: false,
    abort: null,
  };

  function setState(s) {
    document.body.dataset.state = s;
  }

  function setStatus(text, busy = false) {
    const s = $('#status');
    s.textContent = text;
    s.classList.toggle('busy', busy);
  }

  function showError(err) {
    const box = $('#error');
    box.replaceChildren();
    if (!err) {
      box.hidden = true;
      return;
    }
    const title = err instanceof ShownError ? err.title : 'Something went wrong';
    const detail = err instanceof ShownError ? err.detail : String(err && err.message ? err.message : err);
    box.append(el('strong', { textContent: title }));
    if (detail) box.append(document.createTextNode(detail));
    box.hidden = false;
  }

  /** Reads the error message out of a failed response ({"error": "..."} or text). */
  async function responseError(resp, what) {
    const text = await resp.text().catch(() => '');
    let detail = text.trim().slice(0, 1000);
    try {
      const j = JSON.parse(text);
      if (j && typeof j.error === 'string') detail = j.error;
    } catch (_) { /* not JSON: keep the text */ }
    return new ShownError(`${what}: the service answered ${resp.status} ${resp.statusText}`.trim(), detail || '(no message)');
  }

  // ------------------------------------------------------------------ API key

  // A server started with --api-keys answers 401 without a valid key: the page then
  // asks for one, keeps it in sessionStorage (this tab only) and sends it as
  // "Authorization: Bearer <key>" on its API requests.
  const KEY_STORAGE = 'shapecomplete.apiKey';
  let keyPrompt = null;

  function storedKey() {
    try {
      return sessionStorage.getItem(KEY_STORAGE) || '';
    } catch (_) {
      return '';
    }
  }

  function storeKey(key) {
    try {
      if (key) sessionStorage.setItem(KEY_STORAGE, key);
      else sessionStorage.removeItem(KEY_STORAGE);
    } catch (_) { /* storage blocked: the key lives until the page is left */ }
  }

  /** Shows the key form and resolves with the key entered (one prompt for all waiters). */
  function askForKey(refused) {
    if (keyPrompt) return keyPrompt;
    keyPrompt = new Promise((resolve) => {
      const form = $('#auth');
      const input = $('#api-key');
      $('#auth-message').textContent = refused
        ? 'The service refused that API key. Enter a valid one.'
        : 'This service needs an API key.';
      form.hidden = false;
      document.body.dataset.auth = refused ? 'refused' : 'needed';
      input.value = '';
      input.focus();
      form.onsubmit = (e) => {
        e.preventDefault();
        const key = input.value.trim();
        if (!key) return;
        form.hidden = true;
        form.onsubmit = null;
        document.body.dataset.auth = 'sent';
        keyPrompt = null;
        resolve(key);
      };
    });
    return keyPrompt;
  }

  /** fetch() with the API key, if any; a 401 asks for a key and tries again. */
  async function apiFetch(url, init = {}) {
    let key = storedKey();
    for (;;) {
      const headers = new Headers(init.headers || {});
      if (key) headers.set('Authorization', `Bearer ${key}`);
      const resp = await fetch(url, { ...init, headers });
      if (resp.status !== 401) return resp;
      // Forget a refused key; use a key another request got meanwhile, else ask.
      if (key && storedKey() === key) storeKey('');
      const fresh = storedKey();
      key = fresh && fresh !== key ? fresh : await askForKey(Boolean(key));
      storeKey(key);
    }
  }

  async function fetchOrExplain(url, init, what) {
    try {
      return await apiFetch(url, init);
    } catch (e) {
      if (e.name === 'AbortError') throw e;
      throw new ShownError(`${what}: the service could not be reached`, e.message);
    }
  }

  /** Checks the .sdf layout and summarises it; throws a ShownError when it is not one. */
  function inspectSdf(buffer, name) {
    if (buffer.byteLength < 24) throw new ShownError(`${name} is not a .sdf file`, `it has ${buffer.byteLength} bytes, fewer than the 24-byte header`);
    const v = new DataView(buffer);
    const dims = [0, 8, 16].map((o) => Number(v.getBigUint64(o, true)));
    if (dims.some((d) => d < 1 || d > 512)) throw new ShownError(`${name} is not a .sdf file`, `its header gives dims ${dims.join(' × ')}; each must be 1 to 512`);
    const n = dims[0] * dims[1] * dims[2];
    if (buffer.byteLength !== 24 + 4 * n) {
      throw new ShownError(`${name} is not a .sdf file`, `dims ${dims.join(' × ')} need ${24 + 4 * n} bytes, the file has ${buffer.byteLength}`);
    }
    let known = 0;
    for (let i = 0; i < n; i++) if (v.getFloat32(24 + 4 * i, true) > -1) known++;
    return { dims, known: known / n };
  }

  async function chooseInput(input) {
    state.input = input;
    state.result = null;
    const info = inspectSdf(input.bytes, input.label);
    $('#input-summary').textContent = `${input.label}: ${info.dims.join(' × ')} voxels, ${fmt(info.known * 100, 0)}% of the voxels known${input.views ? `, ${input.views} depth views` : ''}.`;
    $('#input-summary').classList.remove('muted');
    $('#complete').disabled = state.busy;
    setStatus('Ready: press Complete.');
  }

  async function pickSample(sample, button) {
    for (const b of document.querySelectorAll('.sample')) b.setAttribute('aria-pressed', String(b === button));
    showError(null);
    setState('loading');
    setStatus(`Loading the ${sample.name} sample…`, true);
    try {
      const resp = await fetchOrExplain(sample.url, {}, `Loading the ${sample.name} sample`);
      if (!resp.ok) throw await responseError(resp, `Loading the ${sample.name} sample`);
      const bytes = await resp.arrayBuffer();
      await chooseInput({ name: sample.name, label: `${sample.name}.sdf (sample)`, bytes, class: sample.class, views: sample.views });
      setState('ready');
    } catch (e) {
      state.input = null;
      $('#complete').disabled = true;
      setStatus('');
      showError(e);
      setState('error');
    }
  }

  async function pickFile(file) {
    for (const b of document.querySelectorAll('.sample')) b.setAttribute('aria-pressed', 'false');
    showError(null);
    try {
      const bytes = await file.arrayBuffer();
      const stem = file.name.replace(/\.[^.]*$/, '') || 'scan';
      await chooseInput({ name: stem, label: file.name, bytes, class: null, views: null });
      setState('ready');
    } catch (e) {
      state.input = null;
      $('#complete').disabled = true;
      $('#input-summary').textContent = 'No scan chosen.';
      setStatus('');
      showError(e);
      setState('error');
    }
  }

  function base64ToBytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  /** Decodes one mesh object of the answer ({format, data_base64, ...}) into a mesh. */
  function decodeMesh(m, what) {
    if (!m || typeof m.data_base64 !== 'string') throw new ShownError('The answer is malformed', `${what} has no data_base64`);
    if (m.format && m.format !== 'ply') throw new ShownError('The answer is malformed', `${what} is ${m.format}, the viewer asked for ply`);
    let bytes;
    try {
      bytes = base64ToBytes(m.data_base64);
    } catch (e) {
      throw new ShownError('The answer is malformed', `${what} is not valid base64`);
    }
    try {
      return { mesh: parsePly(bytes.buffer), bytes };
    } catch (e) {
      throw new ShownError('The answer is malformed', `${what}: ${e.message}`);
    }
  }

  let views = null;
  let neighbourViews = [];

  function syncCameras(source, camera) {
    if (!$('#sync').checked) return;
    for (const v of views) if (v !== source) v.setCamera(camera, false);
  }

  function meta(mesh) {
    return mesh ? `${fmt(mesh.vertexCount)} vertices · ${fmt(mesh.triangleCount)} triangles` : '';
  }

  function completeQuery(format, resolution) {
    return new URLSearchParams({
      format,
      resolution: String(resolution),
      include_coarse: 'true',
      include_neighbours: 'true',
      include_input: 'true',
    });
  }

  async function complete() {
    if (!state.input || state.busy) return;
    const input = state.input;
    const resolution = Number($('#resolution').value);
    state.busy = true;
    state.abort = new AbortController();
    $('#complete').disabled = true;
    showError(null);
    setState('running');
    const t0 = performance.now();
    const tick = setInterval(() => setStatus(`Completing ${input.label} at ${resolution}³… ${fmt((performance.now() - t0) / 1000, 1)} s`, true), 100);
    setStatus(`Completing ${input.label} at ${resolution}³…`, true);
    try {
      const resp = await fetchOrExplain(`/v1/complete?${completeQuery('ply', resolution)}`, {
        method: 'POST',
        headers: { 'Content-Type': 'application/octet-stream', Accept: 'application/json' },
        body: input.bytes,
        signal: state.abort.signal,
      }, 'Completion failed');
      if (!resp.ok) throw await responseError(resp, 'Completion failed');
      const text = await resp.text();
      let json;
      try {
        json = JSON.parse(text);
      } catch (_) {
        throw new ShownError('The answer is not JSON', text.slice(0, 300));
      }
      const rtt = performance.now() - t0;
      const final = decodeMesh(json.mesh, 'mesh');
      const coarse = json.coarse_mesh ? decodeMesh(json.coarse_mesh, 'coarse_mesh') : null;
      const observed = json.input_mesh ? decodeMesh(json.input_mesh, 'input_mesh') : null;
      const neighbours = (Array.isArray(json.neighbours) ? json.neighbours : []).map((n, i) => ({
        ...n,
        parsed: n && n.mesh ? decodeMesh(n.mesh, `neighbours[${i}].mesh`).mesh : null,
      }));
      state.result = { json, input, resolution, meshBytes: final.bytes };
      views[0].setMesh(observed ? observed.mesh : null);
      views[1].setMesh(coarse ? coarse.mesh : null);
      views[2].setMesh(final.mesh);
      if (!observed) views[0].setPlaceholder('The service sent no input mesh.');
      if (!coarse) views[1].setPlaceholder('The service sent no coarse mesh.');
      const setMeta = (id, text) => {
        const m = document.querySelector(`${id} .meta`);
        m.textContent = text;
        m.title = text;
      };
      setMeta('#view-input', meta(observed && observed.mesh));
      setMeta('#view-coarse', meta(coarse && coarse.mesh));
      setMeta('#view-final', `${resolution}³ · ${meta(final.mesh)}`);
      renderClasses(json, input);
      renderNeighbours(neighbours);
      renderTimings(json.timings_ms || {}, rtt);
      $('#download-status').textContent = '';
      $('#results').hidden = false;
      clearInterval(tick);
      setStatus(`Completed ${input.label} in ${fmt(rtt, 0)} ms.`);
      // 'done' once the views have drawn their new meshes.
      await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
      setState('done');
    } catch (e) {
      if (e.name === 'AbortError') return;
      setStatus('');
      showError(e);
      setState('error');
    } finally {
      clearInterval(tick);
      state.busy = false;
      $('#complete').disabled = !state.input;
    }
  }

  function renderClasses(json, input) {
    const probs = Object.entries(json.class_probabilities || {}).sort((a, b) => b[1] - a[1]);
    const list = $('#classes');
    list.replaceChildren(...probs.map(([name, p]) => el('li', { class: name === json.class ? 'top' : '' },
      el('span', { textContent: name }),
      el('span', { class: 'bar' }, el('span')),
      el('span', { class: 'p', textContent: `${fmt(p * 100, 1)}%` }))));
    // The page's CSP blocks style attributes; widths are set through the CSSOM.
    list.querySelectorAll('.bar > span').forEach((s, i) => { s.style.width = `${Math.max(0, Math.min(1, probs[i][1])) * 100}%`; });
    const verdict = $('#class-verdict');
    verdict.replaceChildren(document.createTextNode('Predicted: '), el('strong', { textContent: json.class || '?' }));
    if (input.class) {
      const ok = input.class === json.class;
      verdict.append(document.createTextNode(' · sample is a '), el('span', { class: ok ? 'ok' : 'bad', textContent: input.class }));
    }
  }

  function renderNeighbours(neighbours) {
    const list = $('#neighbours');
    list.replaceChildren();
    if (!neighbours.length) {
      list.append(el('li', { class: 'empty muted', textContent: 'The service returned no neighbours.' }));
      return;
    }
    neighbours.forEach((n, i) => {
      const thumb = el('div', { class: 'thumb' });
      if (n.parsed) {
        if (!neighbourViews[i]) {
          neighbourViews[i] = new MeshView(el('canvas', { 'aria-label': `Neighbour ${i + 1}` }), { color: '#8c96a6' });
        }
        const v = neighbourViews[i];
        v.showGrid = false;
        thumb.append(v.canvas);
        v.setMesh(n.parsed);
      } else {
        thumb.append(el('span', { class: 'none muted', textContent: 'no mesh' }));
      }
      const d = Number(n.distance);
      list.append(el('li', {}, thumb, el('div', {},
        el('div', { class: 'id', textContent: String(n.id ?? '?') }),
        el('div', { textContent: `${n.class ?? '?'} · distance ${Number.isFinite(d) ? fmt(d, 3) : '?'}` }))));
    });
  }

  function renderTimings(t, rtt) {
    const body = $('#timings tbody');
    body.replaceChildren();
    const stages = Object.entries(t).filter(([k, v]) => k !== 'total' && Number.isFinite(Number(v)));
    const total = Number.isFinite(Number(t.total)) ? Number(t.total) : stages.reduce((s, [, v]) => s + Number(v), 0);
    const row = (name, ms, cls = '', bar = true) => {
      const b = el('div', { class: 'bar' });
      b.style.width = `${total > 0 ? Math.min(100, (100 * ms) / total) : 0}%`;
      body.append(el('tr', { class: cls }, el('td', { textContent: name.replace(/_/g, ' ') }),
        el('td', { class: 'barcell' }, bar ? b : ''), el('td', { class: 'ms', textContent: `${fmt(ms, 1)} ms` })));
    };
    for (const [k, v] of stages) row(k, Number(v));
    row('total', total, 'total', false);
    row('round trip (browser)', rtt, 'rtt', false);
  }

  function saveBlob(blob, filename) {
    const url = URL.createObjectURL(blob);
    const a = el('a', { href: url, download: filename });
    a.hidden = true;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 60_000);
  }

  async function download(format) {
    const r = state.result;
    if (!r) return;
    const name = `${r.input.name}_completed_${r.resolution}.${format}`;
    const status = $('#download-status');
    showError(null);
    if (format === 'ply') {
      saveBlob(new Blob([r.meshBytes], { type: 'application/octet-stream' }), name);
      status.textContent = `Saved ${name}.`;
      return;
    }
    // OBJ, GLB and USDZ: ask the service for the same completion in that format.
    const buttons = document.querySelectorAll('.download');
    buttons.forEach((b) => { b.disabled = true; });
    status.textContent = `Preparing ${name}…`;
    try {
      const resp = await fetchOrExplain(`/v1/complete?${new URLSearchParams({ format, resolution: String(r.resolution) })}`, {
        method: 'POST',
        headers: { 'Content-Type': 'application/octet-stream' },
        body: r.input.bytes,
      }, `Downloading ${format.toUpperCase()}`);
      if (!resp.ok) throw await responseError(resp, `Downloading ${format.toUpperCase()}`);
      const blob = await resp.blob();
      saveBlob(blob, name);
      status.textContent = `Saved ${name} (${fmt(blob.size / 1024, 0)} KiB).`;
    } catch (e) {
      status.textContent = '';
      showError(e);
    } finally {
      buttons.forEach((b) => { b.disabled = false; });
    }
  }

  async function loadSamples() {
    const box = $('#samples');
    try {
      const resp = await fetchOrExplain('/v1/samples', {}, 'Loading the sample list');
      if (!resp.ok) throw await responseError(resp, 'Loading the sample list');
      const samples = await resp.json();
      box.replaceChildren(...samples.map((s) => {
        const b = el('button', { type: 'button', class: 'sample', 'aria-pressed': 'false', dataset: { sample: s.name } },
          document.createTextNode(s.name), el('span', { class: 'nviews', textContent: `${s.views} views` }));
        b.title = `A ${s.views}-view virtual scan of a procedural ${s.class}`;
        b.addEventListener('click', () => pickSample(s, b));
        return b;
      }));
    } catch (e) {
      box.replaceChildren(el('span', { class: 'muted', textContent: 'No samples available.' }));
      showError(e);
    }
  }

  async function loadModelInfo() {
    const out = $('#model-info');
    for (let attempt = 0; attempt < 120; attempt++) {
      try {
        const ready = await fetch('/v2/health/ready');
        if (ready.ok) break;
        out.textContent = 'The service is starting (loading models and the shape database)…';
      } catch (_) {
        out.textContent = 'The service cannot be reached.';
      }
      await new Promise((r) => setTimeout(r, 2000));
    }
    try {
      const resp = await apiFetch('/v1/models');
      if (!resp.ok) { out.textContent = ''; return; }
      const j = await resp.json();
      const parts = [];
      if (j.version) parts.push(`shapecomplete ${j.version}`);
      if (Array.isArray(j.classes)) parts.push(`${j.classes.length} classes`);
      const db = j.database;
      if (db && Number.isFinite(Number(db.shapes))) parts.push(`${fmt(db.shapes)} database shapes`);
      for (const key of ['epn', 'classifier']) {
        const m = j[key] || (j.models && j.models[key]);
        if (m && typeof m === 'object' && (m.name || m.file || m.sha256)) parts.push(`${key}: ${m.name || m.file || String(m.sha256).slice(0, 12)}`);
      }
      out.textContent = parts.join(' · ');
    } catch (_) {
      out.textContent = '';
    }
  }

  function init() {
    setState('idle');
    const stageColors = { input: '#e8893a', coarse: '#5b8bd6', final: '#3fa68a' };
    views = ['input', 'coarse', 'final'].map((stage) => {
      const fig = document.querySelector(`.view[data-stage="${stage}"]`);
      return new MeshView(fig.querySelector('canvas'), {
        color: stageColors[stage],
        placeholder: fig.querySelector('.placeholder'),
        onCamera: syncCameras,
      });
    });
    $('#complete').addEventListener('click', complete);
    $('#file').addEventListener('change', (e) => {
      if (e.target.files && e.target.files[0]) pickFile(e.target.files[0]);
      e.target.value = '';
    });
    const drop = $('#drop');
    drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
    drop.addEventListener('dragleave', () => drop.classList.remove('over'));
    drop.addEventListener('drop', (e) => {
      e.preventDefault();
      drop.classList.remove('over');
      const f = e.dataTransfer && e.dataTransfer.files[0];
      if (f) pickFile(f);
    });
    $('#reset-view').addEventListener('click', () => { for (const v of views) v.setCamera(DEFAULT_CAMERA, false); });
    $('#sync').addEventListener('change', () => {
      if ($('#sync').checked) for (const v of views.slice(1)) v.setCamera(views[0].camera, false);
    });
    $('#show-grid').addEventListener('change', () => {
      for (const v of views) { v.showGrid = $('#show-grid').checked; v.requestDraw(); }
    });
    for (const b of document.querySelectorAll('.download')) b.addEventListener('click', () => download(b.dataset.format));
    loadSamples();
    loadModelInfo();
  }

  // Exposed for tests and for the browser console.
  window.shapecomplete = { parsePly, computeNormals };

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', init);
  else init();
})();
