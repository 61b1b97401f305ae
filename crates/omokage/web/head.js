// head.js - show an omokage talking head (.glb) in a WebGL2 canvas.
//
// Plain ES module, no dependencies. It parses the glTF 2.0 binary written by
// `omokage` (one mesh, one primitive: POSITION, NORMAL, TEXCOORD_0, indices,
// an embedded PNG base colour texture and POSITION-only morph targets named in
// mesh.extras.targetNames), morphs on the CPU and draws with a soft key light.
//
//   import { loadHead } from './head.js';
//   const head = await loadHead(canvas, 'person.glb', { background: [1, 1, 1] });
//   head.setWeights({ a: 1 });            // open the mouth
//   head.setPose({ yaw: 0.1 });           // the head's own motion (radians)
//   head.view.yaw = 0.6; head.render();   // the user's orbit (drag / wheel)
//
// There is no animation loop here: call render() from requestAnimationFrame.
// Pointer drag and the wheel change `view` and schedule one re-render.

const GLB_MAGIC = 0x46546c67; // 'glTF'
const CHUNK_JSON = 0x4e4f534a;
const CHUNK_BIN = 0x004e4942;

const VERT = `#version 300 es
layout(location = 0) in vec3 aPos;
layout(location = 1) in vec3 aNor;
layout(location = 2) in vec2 aUv;
uniform mat4 uModelView, uProj;
out vec3 vNor, vToEye;
out vec2 vUv;
void main() {
  vec4 p = uModelView * vec4(aPos, 1.0);
  vNor = mat3(uModelView) * aNor;   // rotation + translation only: no scale
  vToEye = -p.xyz;
  vUv = aUv;
  gl_Position = uProj * p;
}`;

const FRAG = `#version 300 es
precision highp float;
in vec3 vNor, vToEye;
in vec2 vUv;
uniform sampler2D uTex;
uniform vec3 uLight;                // unit vector towards the key light, eye space
out vec4 outColor;
void main() {
  vec3 n = normalize(vNor);
  vec3 e = normalize(vToEye);
  if (dot(n, e) < 0.0) n = -n;      // inside of the mesh (e.g. through the neck)
  vec3 albedo = texture(uTex, vUv).rgb;
  float wrap = clamp((dot(n, uLight) + 0.3) / 1.3, 0.0, 1.0);   // soft Lambert
  float spec = pow(max(dot(n, normalize(uLight + e)), 0.0), 40.0) * 0.06;
  outColor = vec4(albedo * (0.38 + 0.72 * wrap) + spec, 1.0);
}`;

// ---------------------------------------------------------------- glb parsing

const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
const ARRAYS = { 5121: Uint8Array, 5123: Uint16Array, 5125: Uint32Array, 5126: Float32Array };

function parseGlb(buffer) {
  if (!(buffer instanceof ArrayBuffer) || buffer.byteLength < 20) {
    throw new Error('head.js: not a .glb file (too short)');
  }
  const dv = new DataView(buffer);
  if (dv.getUint32(0, true) !== GLB_MAGIC) throw new Error("head.js: not a .glb file (no 'glTF' magic)");
  const version = dv.getUint32(4, true);
  if (version !== 2) throw new Error(`head.js: unsupported glTF version ${version} (need 2)`);
  const total = Math.min(dv.getUint32(8, true), buffer.byteLength);
  let json = null, bin = null;
  for (let at = 12; at + 8 <= total;) {
    const len = dv.getUint32(at, true), type = dv.getUint32(at + 4, true);
    const start = at + 8;
    if (start + len > total) throw new Error('head.js: truncated .glb chunk');
    if (type === CHUNK_JSON && !json) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, start, len)));
    else if (type === CHUNK_BIN && !bin) bin = new Uint8Array(buffer, start, len);
    at = start + len + ((4 - (len % 4)) % 4);
  }
  if (!json) throw new Error('head.js: .glb has no JSON chunk');
  if (!bin) throw new Error('head.js: .glb has no BIN chunk');
  return { json, bin };
}

function viewBytes(gltf, index) {
  const bv = gltf.json.bufferViews[index];
  if (!bv) throw new Error(`head.js: missing bufferView ${index}`);
  return gltf.bin.subarray(bv.byteOffset || 0, (bv.byteOffset || 0) + bv.byteLength);
}

// Returns a fresh, tightly packed typed array (copied, so alignment never matters).
function readAccessor(gltf, index) {
  const acc = gltf.json.accessors[index];
  if (!acc) throw new Error(`head.js: missing accessor ${index}`);
  const Type = ARRAYS[acc.componentType];
  const n = COMPONENTS[acc.type];
  if (!Type || !n) throw new Error(`head.js: unsupported accessor type ${acc.type}/${acc.componentType}`);
  const out = new Type(acc.count * n);
  if (acc.bufferView === undefined) return out; // all zeros, as the spec says
  const bv = gltf.json.bufferViews[acc.bufferView];
  const size = n * Type.BYTES_PER_ELEMENT, stride = bv.byteStride || size;
  const bytes = viewBytes(gltf, acc.bufferView);
  const start = acc.byteOffset || 0;
  if (stride === size) {
    new Uint8Array(out.buffer).set(bytes.subarray(start, start + out.byteLength));
  } else { // interleaved: copy element by element
    const dst = new Uint8Array(out.buffer);
    for (let i = 0; i < acc.count; i++) dst.set(bytes.subarray(start + i * stride, start + i * stride + size), i * size);
  }
  return out;
}

function readMesh(gltf) {
  const mesh = (gltf.json.meshes || [])[0];
  const prim = mesh && mesh.primitives && mesh.primitives[0];
  if (!prim) throw new Error('head.js: .glb has no mesh primitive');
  const a = prim.attributes || {};
  for (const k of ['POSITION', 'NORMAL', 'TEXCOORD_0']) {
    if (a[k] === undefined) throw new Error(`head.js: mesh has no ${k} attribute`);
  }
  if (prim.indices === undefined) throw new Error('head.js: mesh has no indices');
  const posAcc = gltf.json.accessors[a.POSITION];
  const targets = (prim.targets || []).map((t) => (t.POSITION !== undefined ? readAccessor(gltf, t.POSITION) : null));
  const names = (mesh.extras && mesh.extras.targetNames) || targets.map((_, i) => `target${i}`);
  return {
    positions: readAccessor(gltf, a.POSITION),
    normals: readAccessor(gltf, a.NORMAL),
    uvs: readAccessor(gltf, a.TEXCOORD_0),
    indices: readAccessor(gltf, prim.indices),
    min: posAcc.min, max: posAcc.max,
    targets, names: names.slice(0, targets.length),
    material: (gltf.json.materials || [])[prim.material],
  };
}

async function readBaseColorImage(gltf, material) {
  const texRef = material && material.pbrMetallicRoughness && material.pbrMetallicRoughness.baseColorTexture;
  const tex = texRef && (gltf.json.textures || [])[texRef.index];
  const img = tex && (gltf.json.images || [])[tex.source];
  if (!img || img.bufferView === undefined) return null;
  const blob = new Blob([viewBytes(gltf, img.bufferView)], { type: img.mimeType || 'image/png' });
  return createImageBitmap(blob, { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
}

function boundsOf(p) {
  const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.length; i++) {
    const c = i % 3;
    if (p[i] < min[c]) min[c] = p[i];
    if (p[i] > max[c]) max[c] = p[i];
  }
  return { min, max };
}

// ---------------------------------------------------------------- matrices (column-major)

function mul(a, b) {
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
  }
  return o;
}
const translate = (x, y, z) => new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, x, y, z, 1]);
function rotate(axis, t) {
  const c = Math.cos(t), s = Math.sin(t);
  if (axis === 'x') return new Float32Array([1, 0, 0, 0, 0, c, s, 0, 0, -s, c, 0, 0, 0, 0, 1]);
  if (axis === 'y') return new Float32Array([c, 0, -s, 0, 0, 1, 0, 0, s, 0, c, 0, 0, 0, 0, 1]);
  return new Float32Array([c, s, 0, 0, -s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
}
function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
}

// ---------------------------------------------------------------- WebGL helpers

function compile(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('head.js: shader error: ' + gl.getShaderInfoLog(s));
  return s;
}

function makeProgram(gl) {
  const p = gl.createProgram();
  const vs = compile(gl, gl.VERTEX_SHADER, VERT), fs = compile(gl, gl.FRAGMENT_SHADER, FRAG);
  gl.attachShader(p, vs);
  gl.attachShader(p, fs);
  gl.linkProgram(p);
  gl.deleteShader(vs);
  gl.deleteShader(fs);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error('head.js: link error: ' + gl.getProgramInfoLog(p));
  return p;
}

function makeBuffer(gl, target, data, usage) {
  const b = gl.createBuffer();
  gl.bindBuffer(target, b);
  gl.bufferData(target, data, usage);
  return b;
}

function makeTexture(gl, image) {
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false); // glTF UV (0,0) is the image's top-left
  if (image) {
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, image);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
  } else { // no texture: plain light skin-ish grey
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, 1, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array([200, 190, 180, 255]));
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
  }
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return t;
}

// ---------------------------------------------------------------- the head

async function toArrayBuffer(src) {
  if (src instanceof ArrayBuffer) return src;
  if (ArrayBuffer.isView(src)) return src.buffer.slice(src.byteOffset, src.byteOffset + src.byteLength);
  const res = await fetch(src);
  if (!res.ok) throw new Error(`head.js: cannot load ${src}: HTTP ${res.status}`);
  return res.arrayBuffer();
}

export async function loadHead(canvas, glbUrlOrArrayBuffer, options = {}) {
  const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true });
  if (!gl) throw new Error('head.js: WebGL2 is not available in this browser');

  const gltf = parseGlb(await toArrayBuffer(glbUrlOrArrayBuffer));
  const mesh = readMesh(gltf);
  const image = await readBaseColorImage(gltf, mesh.material);

  const program = makeProgram(gl);
  const loc = {
    modelView: gl.getUniformLocation(program, 'uModelView'),
    proj: gl.getUniformLocation(program, 'uProj'),
    tex: gl.getUniformLocation(program, 'uTex'),
    light: gl.getUniformLocation(program, 'uLight'),
  };
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  const attribute = (index, data, size, usage) => {
    const b = makeBuffer(gl, gl.ARRAY_BUFFER, data, usage);
    gl.enableVertexAttribArray(index);
    gl.vertexAttribPointer(index, size, gl.FLOAT, false, 0, 0);
    return b;
  };
  const morphed = new Float32Array(mesh.positions);
  const posBuffer = attribute(0, morphed, 3, gl.DYNAMIC_DRAW);
  const norBuffer = attribute(1, mesh.normals, 3, gl.STATIC_DRAW);
  const uvBuffer = attribute(2, mesh.uvs, 2, gl.STATIC_DRAW);
  const indexBuffer = makeBuffer(gl, gl.ELEMENT_ARRAY_BUFFER, mesh.indices, gl.STATIC_DRAW);
  const indexType = { 1: gl.UNSIGNED_BYTE, 2: gl.UNSIGNED_SHORT, 4: gl.UNSIGNED_INT }[mesh.indices.BYTES_PER_ELEMENT];
  gl.bindVertexArray(null);
  const texture = makeTexture(gl, image);
  if (image && image.close) image.close();

  // Framing: the bounding sphere of the POSITION box fits the fov.
  const box = mesh.min && mesh.max ? { min: mesh.min, max: mesh.max } : boundsOf(mesh.positions);
  const centre = [0, 1, 2].map((i) => (box.min[i] + box.max[i]) / 2);
  const radius = Math.max(1e-6, Math.hypot(...[0, 1, 2].map((i) => box.max[i] - box.min[i])) / 2);
  const fov = ((options.fov || 25) * Math.PI) / 180;
  const fitDistance = (radius / Math.sin(fov / 2)) * 0.92;
  const background = options.background || [0.93, 0.94, 0.95];
  const lightDir = (() => { const l = [-0.45, 0.55, 0.7], n = Math.hypot(...l); return l.map((v) => v / n); })();

  const view = { yaw: 0, pitch: 0, distance: fitDistance };
  const pose = { yaw: 0, pitch: 0, roll: 0 };
  let disposed = false, pending = 0;

  function setWeights(obj = {}) {
    morphed.set(mesh.positions);
    mesh.names.forEach((name, t) => {
      const w = Number(obj[name]) || 0, d = mesh.targets[t];
      if (w === 0 || !d) return;
      for (let i = 0; i < d.length; i++) morphed[i] += w * d[i];
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, posBuffer);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, morphed);
  }

  function setPose(p = {}) {
    for (const k of ['yaw', 'pitch', 'roll']) pose[k] = Number(p[k]) || 0;
  }

  function render() {
    if (disposed) return;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round((canvas.clientWidth || canvas.width / dpr) * dpr));
    const h = Math.max(1, Math.round((canvas.clientHeight || canvas.height / dpr) * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, w, h);
    gl.clearColor(background[0], background[1], background[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);

    // Keep the head fully in frame in portrait canvases too.
    const aspect = w / h;
    const fovy = aspect >= 1 ? fov : 2 * Math.atan(Math.tan(fov / 2) / aspect);
    const d = view.distance;
    const proj = perspective(fovy, aspect, Math.max(d - 2 * radius, d * 0.01), d + 2 * radius);
    // eye <- orbit (view) <- head's own pose <- centre the box
    let mv = mul(translate(0, 0, -d), rotate('x', view.pitch));
    mv = mul(mv, rotate('y', view.yaw));
    mv = mul(mv, rotate('y', pose.yaw));
    mv = mul(mv, rotate('x', pose.pitch));
    mv = mul(mv, rotate('z', pose.roll));
    mv = mul(mv, translate(-centre[0], -centre[1], -centre[2]));

    gl.useProgram(program);
    gl.uniformMatrix4fv(loc.modelView, false, mv);
    gl.uniformMatrix4fv(loc.proj, false, proj);
    gl.uniform3fv(loc.light, lightDir);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.uniform1i(loc.tex, 0);
    gl.bindVertexArray(vao);
    gl.drawElements(gl.TRIANGLES, mesh.indices.length, indexType, 0);
    gl.bindVertexArray(null);
  }

  const requestRender = () => {
    if (!pending && !disposed) pending = requestAnimationFrame(() => { pending = 0; render(); });
  };

  // User orbit: drag rotates, wheel zooms.
  let drag = null;
  const onDown = (e) => {
    drag = { id: e.pointerId, x: e.clientX, y: e.clientY };
    canvas.setPointerCapture(e.pointerId);
  };
  const onMove = (e) => {
    if (!drag || e.pointerId !== drag.id) return;
    view.yaw += (e.clientX - drag.x) * 0.01;
    view.pitch = Math.max(-1.4, Math.min(1.4, view.pitch + (e.clientY - drag.y) * 0.01));
    drag.x = e.clientX;
    drag.y = e.clientY;
    requestRender();
  };
  const onUp = (e) => { if (drag && e.pointerId === drag.id) drag = null; };
  const onWheel = (e) => {
    e.preventDefault();
    const f = Math.exp(Math.max(-100, Math.min(100, e.deltaY)) * 0.002);
    view.distance = Math.max(fitDistance * 0.25, Math.min(fitDistance * 4, view.distance * f));
    requestRender();
  };
  const listeners = [['pointerdown', onDown], ['pointermove', onMove], ['pointerup', onUp], ['pointercancel', onUp], ['wheel', onWheel]];
  for (const [type, fn] of listeners) canvas.addEventListener(type, fn, type === 'wheel' ? { passive: false } : undefined);
  const oldTouchAction = canvas.style.touchAction;
  canvas.style.touchAction = 'none';

  function dispose() {
    if (disposed) return;
    disposed = true;
    if (pending) cancelAnimationFrame(pending);
    for (const [type, fn] of listeners) canvas.removeEventListener(type, fn);
    canvas.style.touchAction = oldTouchAction;
    for (const b of [posBuffer, norBuffer, uvBuffer, indexBuffer]) gl.deleteBuffer(b);
    gl.deleteVertexArray(vao);
    gl.deleteTexture(texture);
    gl.deleteProgram(program);
  }

  return {
    targetNames: mesh.names.slice(),
    setWeights,
    setPose,
    render,
    dispose,
    get view() { return view; },
    set view(v) { Object.assign(view, v); },
  };
}
