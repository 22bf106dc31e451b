// End-to-end test of the shapecomplete viewer in headless Chromium.
//
// BASE_URL=http://127.0.0.1:PORT node viewer.test.mjs
//
// Loads the page of a running `shapecomplete serve`, completes a bundled sample in two
// clicks, checks that each of the three views drew its mesh (pixels of the canvas
// screenshots against the background), that the class, neighbours and timings are
// shown, that orbiting moves the linked views, that PLY / OBJ / GLB / USDZ downloads are real
// meshes, and that a bad upload and a service error are shown plainly. Saves a
// screenshot of the completed page. Exits non-zero on the first failure.
//
// Environment: BASE_URL (required), CHROMIUM (default /usr/bin/chromium),
// SCREENSHOT (default ../../target/browser/viewer.png), SAMPLE (default chair),
// RESOLUTION (default 128), COMPLETE_TIMEOUT_MS (default 180000).

import { launchChromium, runTest } from './chromium.mjs';
import { mkdirSync, readFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { inflateSync } from 'node:zlib';

const here = dirname(fileURLToPath(import.meta.url));
const BASE_URL = process.env.BASE_URL;
const SCREENSHOT = resolve(process.env.SCREENSHOT || join(here, '../../target/browser/viewer.png'));
const SAMPLE = process.env.SAMPLE || 'chair';
const RESOLUTION = process.env.RESOLUTION || '128';
const COMPLETE_TIMEOUT_MS = Number(process.env.COMPLETE_TIMEOUT_MS || 180000);
/** A pixel belongs to a mesh when it differs from the background by more than this (|ΔR|+|ΔG|+|ΔB|). */
const PIXEL_THRESHOLD = 60;
/** A view has drawn its mesh when this share of its pixels are mesh pixels. */
const MIN_COVERAGE = 0.02;

if (!BASE_URL) {
  console.error('BASE_URL is not set (e.g. BASE_URL=http://127.0.0.1:8080)');
  process.exit(2);
}

let step = 'start';
const started = Date.now();
const log = (msg) => console.log(`[viewer +${((Date.now() - started) / 1000).toFixed(1)}s] ${msg}`);
function check(cond, msg) {
  if (!cond) throw new Error(`${step}: ${msg}`);
}

/** Parses a PLY header; checks the binary body's size against the declared counts. */
function checkPly(buf) {
  const end = buf.indexOf('end_header\n');
  check(end > 0, 'downloaded PLY has no end_header');
  const header = buf.subarray(0, end).toString('ascii');
  check(header.startsWith('ply\n'), 'downloaded PLY does not start with "ply"');
  check(header.includes('format binary_little_endian 1.0'), 'downloaded PLY is not binary little endian');
  const vertices = Number((header.match(/element vertex (\d+)/) || [])[1]);
  const faces = Number((header.match(/element face (\d+)/) || [])[1]);
  check(vertices > 0 && faces > 0, `downloaded PLY has ${vertices} vertices and ${faces} faces`);
  const vertexHeader = header.split('element face')[0];
  const floats = (vertexHeader.match(/property float /g) || []).length;
  check(floats >= 3, 'PLY vertices lack x y z floats');
  check(/property list uchar u?int vertex_indices/.test(header), 'PLY faces are not "list uchar int"');
  const body = buf.length - (end + 'end_header\n'.length);
  const expected = vertices * floats * 4 + faces * 13;
  check(body === expected, `PLY body is ${body} bytes, expected ${expected} for ${vertices} vertices and ${faces} triangles`);
  // Every index in range.
  let off = end + 'end_header\n'.length + vertices * floats * 4;
  for (let f = 0; f < faces; f++, off += 13) {
    check(buf[off] === 3, `PLY face ${f} is not a triangle`);
    for (let k = 0; k < 3; k++) {
      const i = buf.readUInt32LE(off + 1 + 4 * k);
      check(i < vertices, `PLY face ${f} has index ${i} >= ${vertices}`);
    }
  }
  return { vertices, faces };
}

function checkObj(buf) {
  const text = buf.toString('utf8');
  const v = (text.match(/^v /gm) || []).length;
  const f = (text.match(/^f /gm) || []).length;
  check(v > 0 && f > 0, `downloaded OBJ has ${v} vertices and ${f} faces`);
  return { vertices: v, faces: f };
}

function checkGlb(buf) {
  check(buf.length >= 20 && buf.toString('ascii', 0, 4) === 'glTF', 'downloaded GLB has no glTF magic');
  check(buf.readUInt32LE(4) === 2, `GLB version ${buf.readUInt32LE(4)}`);
  check(buf.readUInt32LE(8) === buf.length, `GLB header length ${buf.readUInt32LE(8)} != file size ${buf.length}`);
  const jsonLen = buf.readUInt32LE(12);
  check(buf.toString('ascii', 16, 20) === 'JSON', 'GLB first chunk is not JSON');
  const gltf = JSON.parse(buf.toString('utf8', 20, 20 + jsonLen));
  check(Array.isArray(gltf.meshes) && gltf.meshes.length > 0, 'GLB has no meshes');
  return { meshes: gltf.meshes.length };
}

/** A USDZ: a zip whose first entry (stored, its data 64-byte aligned) is a USD layer. */
function checkUsdz(buf) {
  check(buf.length > 30 && buf.readUInt32LE(0) === 0x04034b50, 'downloaded USDZ is not a zip');
  check(buf.readUInt16LE(8) === 0, 'USDZ entry is compressed');
  const nameLen = buf.readUInt16LE(26);
  const extraLen = buf.readUInt16LE(28);
  const name = buf.toString('utf8', 30, 30 + nameLen);
  const at = 30 + nameLen + extraLen;
  check(/\.usd[ac]?$/.test(name), `USDZ first entry is ${name}`);
  check(at % 64 === 0, `USDZ data of ${name} at ${at}, not 64-byte aligned`);
  const layer = buf.toString('utf8', at, at + buf.readUInt32LE(22));
  const faces = ((layer.match(/int\[\] faceVertexCounts = \[([^\]]*)\]/) || [])[1] || '').split(',').length;
  check(layer.startsWith('#usda 1.0') && faces > 1, `USDZ layer has ${faces} faces`);
  return { layer: name, faces };
}

/** Decodes an 8-bit, non-interlaced RGB or RGBA PNG (what Chromium's screenshots are). */
function decodePng(buf) {
  check(buf.readUInt32BE(0) === 0x89504e47, 'screenshot is not a PNG');
  let off = 8, width = 0, height = 0, channels = 0;
  const idat = [];
  while (off < buf.length) {
    const len = buf.readUInt32BE(off);
    const type = buf.toString('ascii', off + 4, off + 8);
    const data = buf.subarray(off + 8, off + 8 + len);
    if (type === 'IHDR') {
      width = data.readUInt32BE(0);
      height = data.readUInt32BE(4);
      const [depth, color, , , interlace] = data.subarray(8, 13);
      check(depth === 8 && (color === 2 || color === 6) && interlace === 0, `unsupported PNG (depth ${depth}, colour type ${color}, interlace ${interlace})`);
      channels = color === 6 ? 4 : 3;
    } else if (type === 'IDAT') {
      idat.push(data);
    } else if (type === 'IEND') {
      break;
    }
    off += 12 + len;
  }
  const raw = inflateSync(Buffer.concat(idat));
  const stride = width * channels;
  const pixels = Buffer.alloc(stride * height);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)];
    const src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const row = y * stride;
    for (let x = 0; x < stride; x++) {
      const a = x >= channels ? pixels[row + x - channels] : 0;
      const b = y > 0 ? pixels[row - stride + x] : 0;
      const c = x >= channels && y > 0 ? pixels[row - stride + x - channels] : 0;
      let v = src[x];
      if (filter === 1) v += a;
      else if (filter === 2) v += b;
      else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) {
        const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      } else check(filter === 0, `PNG row ${y} has filter ${filter}`);
      pixels[row + x] = v & 255;
    }
  }
  return { width, height, channels, pixels };
}

async function main() {
  const browser = await launchChromium();
  const pageErrors = [];
  try {
    const context = await browser.newContext({ viewport: { width: 1440, height: 1100 }, acceptDownloads: true });
    const page = await context.newPage();
    page.on('pageerror', (e) => pageErrors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error') log(`console error: ${m.text()}`); });
    /** Mesh-pixel statistics of a canvas: coverage and the mean colour of its mesh pixels. */
    async function canvasStats(selector) {
      // The canvas's box, less a few pixels that may catch its frame's border.
      const box = await page.locator(selector).boundingBox();
      const clip = { x: Math.ceil(box.x) + 3, y: Math.ceil(box.y) + 3, width: Math.floor(box.width) - 6, height: Math.floor(box.height) - 6 };
      const { width, height, channels, pixels: d } = decodePng(await page.screenshot({ clip }));
      // The background is the colour of a corner (the mesh never fills it).
      const c0 = channels * (2 * width + 2);
      const bg = [d[c0], d[c0 + 1], d[c0 + 2]];
      let n = 0, r = 0, g = 0, b = 0, sig = 0;
      for (let i = 0; i < d.length; i += channels) {
        const diff = Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]);
        if (diff > PIXEL_THRESHOLD) {
          n++; r += d[i]; g += d[i + 1]; b += d[i + 2];
        }
        sig = (sig * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) % 1000000007;
      }
      const total = width * height;
      return { coverage: n / total, pixels: n, total, bg, mean: n ? [r / n, g / n, b / n] : null, signature: sig };
    }

    step = 'load';
    const resp = await page.goto(`${BASE_URL}/`);
    check(resp && resp.status() === 200, `GET / answered ${resp && resp.status()}`);
    check((await page.title()).includes('shapecomplete'), `title is "${await page.title()}"`);
    const webgl = await page.evaluate(() => !!document.createElement('canvas').getContext('webgl2') || !!document.createElement('canvas').getContext('webgl'));
    check(webgl, 'WebGL is not available in this Chromium');
    await page.waitForSelector(`.sample[data-sample="${SAMPLE}"]`, { timeout: 30000 });
    const samples = await page.$$eval('.sample', (bs) => bs.map((b) => b.dataset.sample));
    check(samples.length >= 4, `only ${samples.length} samples listed`);
    log(`samples: ${samples.join(', ')}`);
    const stages = ['#view-input canvas', '#view-coarse canvas', '#view-final canvas'];
    // Empty views draw nothing (their placeholder text, an overlay, is hidden for this).
    await page.$$eval('.placeholder', (ps) => ps.forEach((p) => { p.style.visibility = 'hidden'; }));
    for (const s of stages) {
      const st = await canvasStats(s);
      check(st.coverage < 0.001, `${s} shows ${st.pixels} non-background pixels before any completion`);
    }
    await page.$$eval('.placeholder', (ps) => ps.forEach((p) => { p.style.visibility = ''; }));

    step = 'complete';
    await page.selectOption('#resolution', RESOLUTION);
    const t0 = Date.now();
    await page.click(`.sample[data-sample="${SAMPLE}"]`); // click 1
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30000 });
    await page.click('#complete'); // click 2
    await page.waitForSelector('body[data-state="done"], body[data-state="error"]', { timeout: COMPLETE_TIMEOUT_MS });
    if ((await page.getAttribute('body', 'data-state')) === 'error') {
      throw new Error(`${step}: the page shows an error: ${await page.textContent('#error')}`);
    }
    log(`completed ${SAMPLE} at ${RESOLUTION}³ in ${Date.now() - t0} ms (page: ${await page.textContent('#status')})`);

    step = 'views';
    // Each view in its own colour: orange input, blue prediction, green final mesh.
    const hue = {
      '#view-input canvas': (m) => m[0] > m[2] + 20,
      '#view-coarse canvas': (m) => m[2] > m[0] + 20,
      '#view-final canvas': (m) => m[1] > m[0] + 20,
    };
    const before = {};
    for (const s of stages) {
      const triangles = Number(await page.getAttribute(s, 'data-triangles'));
      check(triangles > 0, `${s} has no mesh (data-triangles=${triangles})`);
      const st = await canvasStats(s);
      log(`${s}: ${triangles} triangles, ${(st.coverage * 100).toFixed(1)}% mesh pixels, mean colour ${st.mean && st.mean.map((v) => v.toFixed(0)).join(',')}`);
      check(st.coverage >= MIN_COVERAGE, `${s} drew only ${st.pixels} of ${st.total} pixels (${(st.coverage * 100).toFixed(2)}%)`);
      check(st.coverage < 0.9, `${s} is covered ${(st.coverage * 100).toFixed(1)}%: the camera is inside the mesh or the background is wrong`);
      check(hue[s](st.mean), `${s} mesh pixels have mean colour ${st.mean.map((v) => v.toFixed(0))}, not the view's colour`);
      before[s] = st;
    }
    for (const s of stages) {
      const visible = await page.isVisible(`${s.replace(' canvas', '')} .placeholder`);
      check(!visible, `${s} still shows its placeholder`);
    }

    step = 'results';
    const classes = await page.$$eval('#classes li', (ls) => ls.map((l) => l.textContent));
    check(classes.length >= 2, `${classes.length} class probabilities shown`);
    const verdict = await page.textContent('#class-verdict');
    check(/Predicted: \S+/.test(verdict), `class verdict "${verdict}"`);
    const timings = await page.$$eval('#timings tr', (rs) => rs.map((r) => r.textContent));
    check(timings.length >= 3, `${timings.length} timing rows`);
    check(timings.some((t) => t.startsWith('total')), 'no total timing');
    const neighbours = await page.$$eval('#neighbours li:not(.empty)', (ls) => ls.map((l) => l.textContent));
    check(neighbours.length >= 1, `no retrieved neighbours shown: "${await page.textContent('#neighbours')}"`);
    for (const [i, t] of (await page.$$eval('#neighbours canvas', (cs) => cs.map((c) => Number(c.dataset.triangles)))).entries()) {
      check(t > 0, `neighbour ${i}'s thumbnail has no mesh`);
    }
    log(`class: ${verdict}; neighbours: ${neighbours.join(' | ')}`);
    log(`timings: ${timings.join(' | ')}`);
    check(pageErrors.length === 0, `page errors: ${pageErrors.join('; ')}`);

    step = 'screenshot';
    mkdirSync(dirname(SCREENSHOT), { recursive: true });
    await page.screenshot({ path: SCREENSHOT, fullPage: true });
    log(`screenshot: ${SCREENSHOT}`);

    step = 'orbit';
    const box = await page.locator('#view-final canvas').boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 120, box.y + box.height / 2 + 30, { steps: 6 });
    await page.mouse.up();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.wheel(0, 300);
    await page.waitForTimeout(200);
    for (const s of stages) {
      const st = await canvasStats(s);
      check(st.signature !== before[s].signature, `${s} did not change after dragging the final view (cameras linked)`);
      check(st.coverage >= MIN_COVERAGE / 2, `${s} lost its mesh after orbiting`);
    }

    step = 'downloads';
    const saved = {};
    for (const [format, parse] of [['ply', checkPly], ['obj', checkObj], ['glb', checkGlb], ['usdz', checkUsdz]]) {
      const [dl] = await Promise.all([
        page.waitForEvent('download', { timeout: COMPLETE_TIMEOUT_MS }),
        page.click(`#download-${format}`),
      ]);
      const name = dl.suggestedFilename();
      check(name === `${SAMPLE}_completed_${RESOLUTION}.${format}`, `download is named ${name}`);
      const failure = await dl.failure();
      check(!failure, `download of ${name} failed: ${failure}`);
      const buf = readFileSync(await dl.path());
      saved[format] = parse(buf);
      if (format === 'ply') saved.plyBytes = buf;
      log(`${name}: ${buf.length} bytes, ${JSON.stringify(saved[format])}`);
    }
    const shown = Number(await page.getAttribute('#view-final canvas', 'data-triangles'));
    check(saved.ply.faces === shown, `the PLY has ${saved.ply.faces} triangles, the view shows ${shown}`);
    check(saved.usdz.faces === shown, `the USDZ has ${saved.usdz.faces} faces, the view shows ${shown}`);

    step = 'ply reader';
    // The page's own PLY reader on the downloaded file, whole and cut short.
    const parsed = await page.evaluate((b64) => {
      const bin = atob(b64);
      const bytes = new Uint8Array(bin.length);
      for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
      const m = window.shapecomplete.parsePly(bytes.buffer);
      let truncated = null;
      try {
        window.shapecomplete.parsePly(bytes.slice(0, bytes.length - 7).buffer);
      } catch (e) {
        truncated = e.message;
      }
      let notPly = null;
      try {
        window.shapecomplete.parsePly(new TextEncoder().encode('solid cube').buffer);
      } catch (e) {
        notPly = e.message;
      }
      return { vertices: m.vertexCount, triangles: m.triangleCount, normals: !!m.normals, truncated, notPly };
    }, saved.plyBytes.toString('base64'));
    check(parsed.vertices === saved.ply.vertices && parsed.triangles === saved.ply.faces,
      `the page's reader gives ${parsed.vertices} vertices / ${parsed.triangles} triangles, the file declares ${saved.ply.vertices} / ${saved.ply.faces}`);
    check(/truncated/.test(parsed.truncated || ''), `a truncated PLY gives "${parsed.truncated}"`);
    check(/not a PLY file/.test(parsed.notPly || ''), `a non-PLY file gives "${parsed.notPly}"`);

    step = 'every sample';
    // Each bundled sample completes (at 32³, quickly) and fills the three views.
    await page.selectOption('#resolution', '32');
    const predicted = [];
    for (const name of samples) {
      await page.click(`.sample[data-sample="${name}"]`);
      await page.waitForSelector('body[data-state="ready"]', { timeout: 30000 });
      await page.click('#complete');
      await page.waitForSelector('body[data-state="done"], body[data-state="error"]', { timeout: COMPLETE_TIMEOUT_MS });
      check((await page.getAttribute('body', 'data-state')) === 'done', `${name}: ${await page.textContent('#error')}`);
      for (const s of stages) {
        const triangles = Number(await page.getAttribute(s, 'data-triangles'));
        check(triangles > 0, `${name}: ${s} has no mesh`);
      }
      predicted.push(`${name}→${(await page.textContent('#class-verdict')).replace(/^Predicted: (\S+).*$/, '$1')}`);
    }
    log(`every sample completed at 32³; predicted classes: ${predicted.join(', ')}`);

    step = 'bad upload';
    await page.setInputFiles('#file', { name: 'garbage.sdf', mimeType: 'application/octet-stream', buffer: Buffer.from('this is not a grid file at all') });
    await page.waitForSelector('#error:not([hidden])', { timeout: 10000 });
    const localError = await page.textContent('#error');
    check(/garbage\.sdf is not a \.sdf file/.test(localError), `bad upload error reads "${localError}"`);
    check(await page.isDisabled('#complete'), 'Complete is enabled after a bad upload');

    step = 'service error';
    // A well-formed .sdf of the wrong size: the service must refuse it, and the page show why.
    const dims = 8;
    const small = Buffer.alloc(24 + 4 * dims ** 3);
    for (let a = 0; a < 3; a++) small.writeBigUInt64LE(BigInt(dims), 8 * a);
    for (let i = 0; i < dims ** 3; i++) small.writeFloatLE(i % 3 === 0 ? -Infinity : 1.5, 24 + 4 * i);
    await page.setInputFiles('#file', { name: 'small.sdf', mimeType: 'application/octet-stream', buffer: small });
    await page.waitForSelector('body[data-state="ready"]', { timeout: 10000 });
    await page.click('#complete');
    await page.waitForSelector('body[data-state="error"], body[data-state="done"]', { timeout: COMPLETE_TIMEOUT_MS });
    check((await page.getAttribute('body', 'data-state')) === 'error', 'the service completed an 8³ scan instead of refusing it');
    const { title, text } = await page.$eval('#error', (e) => ({ title: e.querySelector('strong').textContent, text: e.textContent }));
    check(/^Completion failed: the service answered 4\d\d/.test(title), `service error title reads "${title}"`);
    const detail = text.slice(title.length).trim();
    check(detail.length > 0 && detail !== '(no message)', `the service's error has no message: "${text}"`);
    log(`service error shown: ${title} / ${detail}`);
    check(pageErrors.length === 0, `page errors: ${pageErrors.join('; ')}`);
    log('all checks passed');
  } finally {
    await browser.close();
  }
}

runTest('viewer', main, () => step);
