// chomp-jax run viewer: a small WebGL 1 renderer of spheres, boxes, cylinders, capsules,
// planes, lines and triangle meshes, animating the collision spheres (and, when the robot has
// them, its visual meshes) of planned trajectories.
// No network and no library: the run's manifest and every problem's frames are inlined in
// view.html (window.chompViewRaw); a problem is decoded when it is first shown.
"use strict";
(function () {
  const M = JSON.parse(document.getElementById("chomp-manifest").textContent);
  const PALETTE = [[0.16, 0.42, 0.78], [0.20, 0.63, 0.25], [0.58, 0.33, 0.75],
                   [0.10, 0.65, 0.70], [0.55, 0.45, 0.25], [0.85, 0.45, 0.70]];
  const NEAR_RGB = [1.0, 0.62, 0.05];
  const HIT_RGB = [0.9, 0.05, 0.05];
  const SCENE_RGB = [0.62, 0.64, 0.68];
  const BG = [0.97, 0.97, 0.98];
  const state = {
    problem: null, data: null, visible: {}, time: 0, playing: false, speed: 1,
    near: M.near, ghosts: true, last: null, meshes: false,
    cam: { az: -2.2, el: 0.45, dist: 3, target: [0, 0, 0] },
  };
  window.chompViewData = window.chompViewData || {};
  const api = { ready: false, errors: [], frames: 0 };
  window.chompView = api;

  // ---------- small linear algebra (column-major 4x4) ----------
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1,
            0, 0, 2 * far * near * nf, 0];
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }
  function norm(a) { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function lookAt(eye, target, up) {
    const z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
    return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
            -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  }
  function mul(a, b) {
    const o = new Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
    return o;
  }
  function quatMat(q) {  // MuJoCo (w, x, y, z) -> 3x3 column-major
    const [w, x, y, z] = q;
    return [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
            2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x),
            2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)];
  }
  function model(pos, rot, scale) {  // rot 3x3 column-major, scale (3)
    return [rot[0] * scale[0], rot[1] * scale[0], rot[2] * scale[0], 0,
            rot[3] * scale[1], rot[4] * scale[1], rot[5] * scale[1], 0,
            rot[6] * scale[2], rot[7] * scale[2], rot[8] * scale[2], 0,
            pos[0], pos[1], pos[2], 1];
  }
  const EYE3 = [1, 0, 0, 0, 1, 0, 0, 0, 1];

  // ---------- GL setup ----------
  const canvas = document.getElementById("view");
  const gl = canvas.getContext("webgl", { alpha: false, antialias: true, preserveDrawingBuffer: true });
  if (!gl) { fail("WebGL is not available in this browser"); return; }
  const VS = "attribute vec3 aPos; attribute vec3 aNrm; uniform mat4 uMVP; uniform mat3 uRot;" +
    "varying vec3 vN; void main(){ vN = uRot * aNrm; gl_Position = uMVP * vec4(aPos, 1.0); }";
  const FS = "precision mediump float; varying vec3 vN; uniform vec4 uColor; uniform float uLit;" +
    "void main(){ vec3 n = normalize(vN); float d = 0.55 * max(dot(n, normalize(vec3(0.4, 0.3, 1.0))), 0.0)" +
    " + 0.25 * max(dot(n, normalize(vec3(-0.6, -0.8, 0.2))), 0.0) + 0.35;" +
    " vec3 c = mix(uColor.rgb, uColor.rgb * d, uLit); gl_FragColor = vec4(c, uColor.a); }";
  function shader(type, src) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, shader(gl.VERTEX_SHADER, VS));
  gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  gl.useProgram(prog);
  const loc = {
    pos: gl.getAttribLocation(prog, "aPos"), nrm: gl.getAttribLocation(prog, "aNrm"),
    mvp: gl.getUniformLocation(prog, "uMVP"), rot: gl.getUniformLocation(prog, "uRot"),
    color: gl.getUniformLocation(prog, "uColor"), lit: gl.getUniformLocation(prog, "uLit"),
  };

  function mesh(pos, nrm, idx, mode) {
    const m = { n: idx.length, mode: mode === undefined ? gl.TRIANGLES : mode };
    m.vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, m.vb);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(pos), gl.STATIC_DRAW);
    m.nb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, m.nb);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(nrm), gl.STATIC_DRAW);
    m.ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, m.ib);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint16Array(idx), gl.STATIC_DRAW);
    return m;
  }
  function sphereMesh(nu, nv) {  // unit sphere
    const p = [], idx = [];
    for (let j = 0; j <= nv; j++) {
      const v = Math.PI * j / nv;
      for (let i = 0; i <= nu; i++) {
        const u = 2 * Math.PI * i / nu;
        p.push(Math.sin(v) * Math.cos(u), Math.sin(v) * Math.sin(u), Math.cos(v));
      }
    }
    for (let j = 0; j < nv; j++) for (let i = 0; i < nu; i++) {
      const a = j * (nu + 1) + i, b = a + nu + 1;
      idx.push(a, b, a + 1, a + 1, b, b + 1);
    }
    return mesh(p, p, idx);
  }
  function boxMesh() {  // the cube [-1, 1]^3
    const p = [], n = [], idx = [];
    for (let axis = 0; axis < 3; axis++) for (const s of [-1, 1]) {
      const u = (axis + 1) % 3, v = (axis + 2) % 3, base = p.length / 3;
      for (const [a, b] of [[-1, -1], [1, -1], [1, 1], [-1, 1]]) {
        const q = [0, 0, 0], m = [0, 0, 0];
        q[axis] = s; q[u] = a; q[v] = b; m[axis] = s;
        p.push(...q); n.push(...m);
      }
      if (s > 0) idx.push(base, base + 1, base + 2, base, base + 2, base + 3);
      else idx.push(base, base + 2, base + 1, base, base + 3, base + 2);
    }
    return mesh(p, n, idx);
  }
  function cylinderMesh(nu) {  // radius 1, z in [-1, 1], capped
    const p = [], n = [], idx = [];
    for (let i = 0; i <= nu; i++) {
      const u = 2 * Math.PI * i / nu, c = Math.cos(u), s = Math.sin(u);
      p.push(c, s, -1, c, s, 1); n.push(c, s, 0, c, s, 0);
    }
    for (let i = 0; i < nu; i++) idx.push(2 * i, 2 * i + 2, 2 * i + 1, 2 * i + 1, 2 * i + 2, 2 * i + 3);
    for (const z of [-1, 1]) {
      const c0 = p.length / 3;
      p.push(0, 0, z); n.push(0, 0, z);
      for (let i = 0; i <= nu; i++) {
        const u = 2 * Math.PI * i / nu;
        p.push(Math.cos(u), Math.sin(u), z); n.push(0, 0, z);
      }
      for (let i = 0; i < nu; i++) {
        if (z > 0) idx.push(c0, c0 + 1 + i, c0 + 2 + i); else idx.push(c0, c0 + 2 + i, c0 + 1 + i);
      }
    }
    return mesh(p, n, idx);
  }
  const SPHERE = sphereMesh(20, 12), BOX = boxMesh(), CYL = cylinderMesh(28);
  const QUAD = mesh([-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0], [0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1],
                    [0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2]);
  // ---------- the robot's visual meshes (window.chompViewMeshes; see page.py) ----------
  function bytesOf(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return bytes.buffer;
  }
  function robotMesh(part) {  // link-frame vertices, smooth (area-weighted) vertex normals
    const g = new Int16Array(bytesOf(part.vertices)), f = new Uint16Array(bytesOf(part.faces));
    const p = new Float32Array(g.length), n = new Float32Array(g.length);
    for (let i = 0; i < g.length; i++) p[i] = part.origin[i % 3] + g[i] * part.scale;
    for (let t = 0; t < f.length; t += 3) {
      const a = 3 * f[t], b = 3 * f[t + 1], c = 3 * f[t + 2];
      const e = cross([p[b] - p[a], p[b + 1] - p[a + 1], p[b + 2] - p[a + 2]],
                      [p[c] - p[a], p[c + 1] - p[a + 1], p[c + 2] - p[a + 2]]);
      for (const v of [a, b, c]) for (let k = 0; k < 3; k++) n[v + k] += e[k];
    }
    for (let i = 0; i < n.length; i += 3) {
      const l = Math.hypot(n[i], n[i + 1], n[i + 2]) || 1;
      n[i] /= l; n[i + 1] /= l; n[i + 2] /= l;
    }
    const m = mesh(p, n, f);
    m.link = part.link;
    return m;
  }
  const MESHES = (window.chompViewMeshes ? window.chompViewMeshes.parts : []).map(robotMesh);
  state.meshes = MESHES.length > 0;
  let viewProj = null;
  function draw(m, mdl, rot, rgb, alpha, lit) {
    gl.bindBuffer(gl.ARRAY_BUFFER, m.vb);
    gl.vertexAttribPointer(loc.pos, 3, gl.FLOAT, false, 0, 0);
    gl.enableVertexAttribArray(loc.pos);
    gl.bindBuffer(gl.ARRAY_BUFFER, m.nb);
    gl.vertexAttribPointer(loc.nrm, 3, gl.FLOAT, false, 0, 0);
    gl.enableVertexAttribArray(loc.nrm);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, m.ib);
    gl.uniformMatrix4fv(loc.mvp, false, new Float32Array(mul(viewProj, mdl)));
    gl.uniformMatrix3fv(loc.rot, false, new Float32Array(rot));
    gl.uniform4f(loc.color, rgb[0], rgb[1], rgb[2], alpha);
    gl.uniform1f(loc.lit, lit === undefined ? 1 : lit);
    gl.drawElements(m.mode, m.n, gl.UNSIGNED_SHORT, 0);
  }
  const lineCache = new Map();
  function lineMesh(key, points) {  // points: flat xyz list
    if (!lineCache.has(key)) {
      const idx = [];
      for (let i = 0; i < points.length / 3; i++) idx.push(i);
      lineCache.set(key, mesh(points, new Array(points.length).fill(0), idx, gl.LINE_STRIP));
    }
    return lineCache.get(key);
  }

  // ---------- data ----------
  function decodeInt16(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Int16Array(bytes.buffer);
  }
  function prepare(data) {
    const S = M.robot.radii.length;
    for (const mo of data.motions) {
      const c = decodeInt16(mo.centers), d = decodeInt16(mo.dist);
      mo.F = mo.time.length;
      mo.xyz = new Float32Array(c.length);
      for (let i = 0; i < c.length; i++) mo.xyz[i] = mo.origin[i % 3] + c[i] * mo.scale;
      mo.d = new Float32Array(d.length);
      for (let i = 0; i < d.length; i++) mo.d[i] = d[i] * M.dist_unit;
      mo.S = S;
      if (mo.body_pos) {
        const bp = decodeInt16(mo.body_pos), bq = decodeInt16(mo.body_quat);
        mo.bpos = new Float32Array(bp.length);
        for (let i = 0; i < bp.length; i++) mo.bpos[i] = mo.body_origin[i % 3] + bp[i] * mo.body_scale;
        mo.bquat = new Float32Array(bq.length);
        for (let i = 0; i < bq.length; i++) mo.bquat[i] = bq[i] / 32767;
        mo.L = mo.bpos.length / 3 / mo.F;
      }
    }
    // Bounds of everything that moves, and of bounded obstacles, for the camera.
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const mo of data.motions) for (let i = 0; i < mo.xyz.length; i += 3) {
      for (let k = 0; k < 3; k++) {
        lo[k] = Math.min(lo[k], mo.xyz[i + k]); hi[k] = Math.max(hi[k], mo.xyz[i + k]);
      }
    }
    data.center = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
    data.radius = Math.max(0.3, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
    data.tmax = Math.max(...data.motions.map((mo) => mo.time[mo.F - 1]), 1e-9);
    data.timed = data.motions.some((mo) => mo.timed);
    return data;
  }
  function frameAt(mo, t) {  // index i and weight w: state = (1 - w) f_i + w f_{i+1}
    const ts = mo.time;
    if (t <= ts[0]) return [0, 0];
    if (t >= ts[mo.F - 1]) return [mo.F - 1, 0];
    let a = 0, b = mo.F - 1;
    while (b - a > 1) { const m = (a + b) >> 1; if (ts[m] <= t) a = m; else b = m; }
    return [a, (t - ts[a]) / (ts[b] - ts[a])];
  }

  // ---------- drawing ----------
  function drawScene(data) {
    const R = data.radius * 3;
    for (const g of data.scene) {
      const rot = quatMat(g.quat);
      if (g.kind === "spheres") {
        draw(SPHERE, model(g.pos, EYE3, [g.size[0], g.size[0], g.size[0]]), EYE3, SCENE_RGB, 1);
      } else if (g.kind === "boxes") {
        draw(BOX, model(g.pos, rot, g.size), rot, SCENE_RGB, 1);
      } else if (g.kind === "cylinders") {
        draw(CYL, model(g.pos, rot, [g.size[0], g.size[0], g.size[1]]), rot, SCENE_RGB, 1);
      } else if (g.kind === "capsules") {
        const r = g.size[0], h = g.size[1], ax = [rot[6], rot[7], rot[8]];
        draw(CYL, model(g.pos, rot, [r, r, h]), rot, SCENE_RGB, 1);
        for (const s of [-1, 1]) {
          const p = [g.pos[0] + s * h * ax[0], g.pos[1] + s * h * ax[1], g.pos[2] + s * h * ax[2]];
          draw(SPHERE, model(p, EYE3, [r, r, r]), EYE3, SCENE_RGB, 1);
        }
      }
    }
    return R;
  }
  function drawPlanes(data) {
    gl.depthMask(false);
    for (const g of data.scene) {
      if (g.kind !== "planes") continue;
      const rot = quatMat(g.quat), n = [rot[6], rot[7], rot[8]];
      const c = data.center, off = dot(sub(c, g.pos), n);
      const p = [c[0] - off * n[0], c[1] - off * n[1], c[2] - off * n[2]];
      const R = data.radius * 2.5;
      draw(QUAD, model(p, rot, [R, R, 1]), rot, [0.8, 0.8, 0.82], 0.5);
    }
    gl.depthMask(true);
  }
  function sphereColor(base, d) {
    if (d < 0) return HIT_RGB;
    if (d < state.near) return NEAR_RGB;
    return base;
  }
  function drawMeshes(mo, i, w, base) {  // each link's meshes at its interpolated pose
    const j = Math.min(i + 1, mo.F - 1), L = mo.L;
    const rgb = [0, 1, 2].map((k) => 0.55 * base[k] + 0.45 * 0.85);
    const poses = [];
    for (let l = 0; l < L; l++) {
      const a = i * L + l, b = j * L + l, p = [0, 0, 0], q = [0, 0, 0, 0];
      for (let k = 0; k < 3; k++) p[k] = (1 - w) * mo.bpos[3 * a + k] + w * mo.bpos[3 * b + k];
      let s = 0;
      for (let k = 0; k < 4; k++) s += mo.bquat[4 * a + k] * mo.bquat[4 * b + k];
      const wb = s < 0 ? -w : w;
      for (let k = 0; k < 4; k++) q[k] = (1 - w) * mo.bquat[4 * a + k] + wb * mo.bquat[4 * b + k];
      const qn = Math.hypot(q[0], q[1], q[2], q[3]) || 1;
      poses.push([p, quatMat(q.map((x) => x / qn))]);
    }
    for (const m of MESHES) {
      const [p, rot] = poses[m.link];
      draw(m, model(p, rot, [1, 1, 1]), rot, rgb, 1);
    }
  }
  function drawRobot(mo, i, w, base, alpha, highlight, shrink) {
    const S = mo.S, r = M.robot.radii, j = Math.min(i + 1, mo.F - 1);
    let dmin = Infinity;
    for (let s = 0; s < S; s++) {
      const a = (i * S + s) * 3, b = (j * S + s) * 3, p = [0, 0, 0];
      for (let k = 0; k < 3; k++) p[k] = (1 - w) * mo.xyz[a + k] + w * mo.xyz[b + k];
      const d = w < 0.5 ? mo.d[i * S + s] : mo.d[j * S + s];
      dmin = Math.min(dmin, d);
      const rr = Math.max(r[s], 0.004) * (shrink || 1);
      const rgb = highlight ? sphereColor(base, d) : base;
      draw(SPHERE, model(p, EYE3, [rr, rr, rr]), EYE3, rgb, rgb === base ? alpha : Math.max(alpha, 0.75));
    }
    return dmin;
  }
  function frameDmin(mo, i, w) {
    const S = mo.S, j = Math.min(i + 1, mo.F - 1), f = w < 0.5 ? i : j;
    let dmin = Infinity;
    for (let s = 0; s < S; s++) dmin = Math.min(dmin, mo.d[f * S + s]);
    return dmin;
  }
  function drawTips(mo, key, rgb) {
    for (let k = 0; k < mo.tips.length; k++) {
      draw(lineMesh(key + "/" + k, mo.tips[k]), model([0, 0, 0], EYE3, [1, 1, 1]), EYE3, rgb, 1, 0);
    }
  }
  function drawAxes(len) {
    const m = model([0, 0, 0], EYE3, [len, len, len]);
    draw(lineMesh("ax", [0, 0, 0, 1, 0, 0]), m, EYE3, [0.85, 0.1, 0.1], 1, 0);
    draw(lineMesh("ay", [0, 0, 0, 0, 1, 0]), m, EYE3, [0.1, 0.65, 0.1], 1, 0);
    draw(lineMesh("az", [0, 0, 0, 0, 0, 1]), m, EYE3, [0.1, 0.2, 0.9], 1, 0);
  }
  function render() {
    const data = state.data;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, w, h);
    gl.clearColor(BG[0], BG[1], BG[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!data) return;
    const c = state.cam, t = c.target;
    const eye = [t[0] + c.dist * Math.cos(c.el) * Math.cos(c.az),
                 t[1] + c.dist * Math.cos(c.el) * Math.sin(c.az), t[2] + c.dist * Math.sin(c.el)];
    viewProj = mul(perspective(0.75, w / h, c.dist * 0.02, c.dist * 20), lookAt(eye, t, [0, 0, 1]));
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    drawScene(data);
    drawAxes(data.radius * 0.25);
    const lines = [], overlay = [];
    data.motions.forEach((mo, n) => {
      if (!state.visible[mo.label]) return;
      const rgb = PALETTE[M.labels.indexOf(mo.label) % PALETTE.length];
      drawTips(mo, data.id + "/" + mo.label, rgb);
      const [i, wt] = frameAt(mo, state.time);
      // Planners drawn later are a hair smaller: where two coincide (the start) one shows.
      const shrink = 1 - 0.004 * lines.length;
      let dmin;
      if (state.meshes && mo.bpos) {  // meshes opaque now, the spheres see-through on top
        drawMeshes(mo, i, wt, rgb);
        overlay.push([mo, i, wt, rgb, shrink]);
        dmin = frameDmin(mo, i, wt);
      } else {
        dmin = drawRobot(mo, i, wt, rgb, 1, true, shrink);
      }
      lines.push(`<span style="color:rgb(${rgb.map((x) => Math.round(x * 255))})">■</span> ` +
        `${mo.label}: ${mo.status}; here min d ${dmin.toFixed(3)}` +
        (mo.timed ? `, motion ${mo.time[mo.F - 1].toFixed(2)} s` : "") + ` <span class="dim">` +
        `(frame ${i + 1}/${mo.F})</span>`);
    });
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    if (overlay.length) {
      gl.depthMask(false);
      for (const [mo, i, wt, rgb, shrink] of overlay) drawRobot(mo, i, wt, rgb, 0.25, true, shrink);
      gl.depthMask(true);
    }
    drawPlanes(data);
    const ghost = data.motions.find((mo) => state.visible[mo.label]);
    if (state.ghosts && ghost) {  // start and goal are the problem's, shared by the planners
      gl.depthMask(false);
      drawRobot(ghost, 0, 0, [0.7, 0.72, 0.78], 0.3, false);
      drawRobot(ghost, ghost.F - 1, 0, [0.7, 0.72, 0.78], 0.3, false);
      gl.depthMask(true);
    }
    document.getElementById("info").innerHTML = lines.join("<br>");
    const unit = data.timed ? " s" : "";
    document.getElementById("clock").textContent = (data.timed ? "t = " : "s = ") +
      state.time.toFixed(data.timed ? 2 : 3) + unit + " / " + data.tmax.toFixed(data.timed ? 2 : 0) + unit;
    api.frames += 1;
  }

  // ---------- UI ----------
  const slider = document.getElementById("slider");
  const playBtn = document.getElementById("play");
  function setTime(t, fromSlider) {
    const data = state.data;
    if (!data) return;
    state.time = Math.min(Math.max(t, 0), data.tmax);
    if (!fromSlider) slider.value = String(Math.round(1000 * state.time / data.tmax));
    render();
  }
  slider.addEventListener("input", () => setTime(Number(slider.value) / 1000 * state.data.tmax, true));
  playBtn.addEventListener("click", () => {
    state.playing = !state.playing;
    playBtn.textContent = state.playing ? "❚❚ pause" : "▶ play";
    if (state.playing && state.time >= state.data.tmax) setTime(0);
    state.last = null;
    if (state.playing) requestAnimationFrame(tick);
  });
  function tick(now) {
    if (!state.playing) return;
    if (state.last !== null) {
      const data = state.data, rate = data.timed ? 1 : 1 / 3;  // path parameter: 3 s per pass
      let t = state.time + (now - state.last) / 1000 * rate * state.speed;
      if (t > data.tmax) t = 0;
      setTime(t);
    }
    state.last = now;
    requestAnimationFrame(tick);
  }
  document.getElementById("speed").addEventListener("change", (e) => { state.speed = Number(e.target.value); });
  const nearBox = document.getElementById("near");
  nearBox.value = String(M.near);
  nearBox.addEventListener("change", () => { state.near = Number(nearBox.value) || 0; render(); });
  document.getElementById("ghosts").addEventListener("change", (e) => { state.ghosts = e.target.checked; render(); });
  const meshInfo = M.robot.meshes;
  if (MESHES.length) {  // only for a robot with visual meshes
    const el = document.createElement("label");
    el.innerHTML = '<input id="meshes" type="checkbox" checked> visual meshes';
    el.querySelector("input").addEventListener("change", (e) => { state.meshes = e.target.checked; render(); });
    document.getElementById("ghosts").parentElement.parentElement.appendChild(el);
  }
  if (meshInfo && meshInfo.skipped.length) {
    const note = document.createElement("div");
    note.id = "meshnote";
    note.className = "dim";
    note.textContent = "visual meshes skipped: " + meshInfo.skipped.join("; ");
    document.getElementById("ui").insertBefore(note, document.getElementById("help"));
  }
  document.addEventListener("keydown", (e) => {
    if (e.code === "Space" && e.target.tagName !== "INPUT" && e.target.tagName !== "SELECT") {
      e.preventDefault(); playBtn.click();
    }
  });
  const planners = document.getElementById("planners");
  M.labels.forEach((lab, n) => {
    state.visible[lab] = true;
    const rgb = PALETTE[n % PALETTE.length].map((x) => Math.round(x * 255));
    const el = document.createElement("label");
    el.innerHTML = `<input type="checkbox" checked data-label="${lab}"> ` +
      `<span style="color:rgb(${rgb})">■</span> ${lab}`;
    el.querySelector("input").addEventListener("change", (e) => {
      state.visible[lab] = e.target.checked; render();
    });
    planners.appendChild(el);
  });
  const select = document.getElementById("problem");
  M.problems.forEach((p) => {
    const o = document.createElement("option");
    o.value = p.id; o.textContent = p.id + "  (" + p.summary + ")";
    select.appendChild(o);
  });
  select.addEventListener("change", () => load(select.value));

  // Camera: drag rotates, shift-drag or right-drag pans, wheel zooms, double-click resets.
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y, c = state.cam;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const s = c.dist / canvas.clientHeight;
      const right = [-Math.sin(c.az), Math.cos(c.az), 0];
      const up = [-Math.sin(c.el) * Math.cos(c.az), -Math.sin(c.el) * Math.sin(c.az), Math.cos(c.el)];
      for (let k = 0; k < 3; k++) c.target[k] += s * (-dx * right[k] + dy * up[k]);
    } else {
      c.az -= dx * 0.008;
      c.el = Math.min(1.5, Math.max(-1.5, c.el + dy * 0.008));
    }
    render();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.cam.dist *= Math.exp(e.deltaY * 0.001);
    render();
  }, { passive: false });
  canvas.addEventListener("dblclick", () => { resetCamera(); render(); });
  window.addEventListener("resize", render);
  function resetCamera() {
    const d = state.data;
    state.cam = { az: M.camera.azimuth, el: M.camera.elevation, dist: d.radius / Math.tan(0.375) * 1.15,
                  target: d.center.slice() };
  }

  // ---------- loading ----------
  function show(id) {
    state.problem = id;
    state.data = window.chompViewData[id];
    const known = new Set(state.data.motions.map((mo) => mo.label));
    planners.querySelectorAll("input").forEach((box) => {
      box.disabled = !known.has(box.dataset.label);
      box.parentElement.classList.toggle("dim", box.disabled);
    });
    resetCamera();
    slider.value = "0";
    state.time = 0;
    if (startAt !== null) { setTime(startAt * state.data.tmax); startAt = null; }
    render();
    api.ready = true;
    api.problem = id;
  }
  function load(id) {
    api.ready = false;
    if (window.location.hash !== "#" + encodeURIComponent(id)) {
      history.replaceState(null, "", "#" + encodeURIComponent(id));
    }
    if (!window.chompViewData[id]) {
      const raw = (window.chompViewRaw || {})[id];
      if (!raw) { fail("no problem " + id + " in this run"); return; }
      window.chompViewData[id] = prepare(raw);
    }
    show(id);
  }
  function fail(msg) {
    api.errors.push(msg);
    const el = document.getElementById("error");
    if (el) { el.textContent = msg; el.style.display = "block"; }
    console.error("chomp-jax view: " + msg);
  }
  api.setTime = (t) => setTime(t);
  api.load = load;
  api.state = state;
  document.title = M.title;
  document.getElementById("title").textContent = M.title;
  // index.html?t=0.5#box%2F0001: that problem, shown halfway through its motion.
  let startAt = Number.parseFloat(new URLSearchParams(window.location.search).get("t"));
  startAt = Number.isFinite(startAt) ? Math.min(Math.max(startAt, 0), 1) : null;
  const wanted = decodeURIComponent(window.location.hash.slice(1));
  const first = M.problems.some((p) => p.id === wanted) ? wanted : (M.problems[0] || {}).id;
  if (first === undefined) fail("this run has no solved trajectory to show");
  else { select.value = first; load(first); }
})();
