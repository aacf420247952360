// The floe viewer: frames from the server's WebSocket drawn with WebGL2,
// an orbit camera, and the run's controls. Protocol: src/serve.rs.
"use strict";
const $ = (id) => document.getElementById(id);
const canvas = $("canvas");
const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
window.floe = { frames: 0, stats: null, glOk: !!gl, lastError: "" };
if (!gl) {
  $("nogl").style.display = "block";
}

// ---- GL setup -------------------------------------------------------------
function program(vs, fs) {
  const compile = (type, src) => {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  };
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  return p;
}
const pointsProg = gl && program(`#version 300 es
in vec3 pos; in vec3 col;
uniform mat4 view; uniform mat4 proj; uniform float radius; uniform float scale;
out vec3 vcol;
void main() {
  vec4 e = view * vec4(pos, 1.0);
  gl_Position = proj * e;
  gl_PointSize = max(2.0, scale * radius / -e.z);
  vcol = col;
}`, `#version 300 es
precision mediump float;
in vec3 vcol; out vec4 frag;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  vec3 n = vec3(d.x, -d.y, sqrt(1.0 - r2));
  float l = 0.3 + 0.7 * max(dot(n, normalize(vec3(-0.3, 0.7, 0.6))), 0.0);
  frag = vec4(vcol * l, 1.0);
}`);
const linesProg = gl && program(`#version 300 es
in vec3 pos; uniform mat4 view; uniform mat4 proj;
void main() { gl_Position = proj * view * vec4(pos, 1.0); }`, `#version 300 es
precision mediump float; uniform vec4 colour; out vec4 frag;
void main() { frag = colour; }`);
const buffers = gl && { pos: gl.createBuffer(), col: gl.createBuffer(), lines: gl.createBuffer() };

// ---- camera ---------------------------------------------------------------
const cam = { yaw: 0.5, pitch: 0.45, dist: 2.0, target: [0, 0, 0] };
function perspective(fov, aspect, near, far) {
  const f = 1 / Math.tan(fov / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
}
function lookAt(eye, t) {
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const norm = (v) => { const l = Math.hypot(...v); return v.map((x) => x / l); };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const z = norm(sub(eye, t)), x = norm(cross([0, 1, 0], z)), y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}
function eye() {
  const c = Math.cos(cam.pitch);
  return [cam.target[0] + cam.dist * c * Math.sin(cam.yaw), cam.target[1] + cam.dist * Math.sin(cam.pitch), cam.target[2] + cam.dist * c * Math.cos(cam.yaw)];
}
let dragging = null;
canvas.addEventListener("mousedown", (e) => { dragging = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { dragging = null; });
window.addEventListener("mousemove", (e) => {
  if (!dragging) return;
  cam.yaw -= (e.clientX - dragging[0]) * 0.01;
  cam.pitch = Math.max(-1.5, Math.min(1.5, cam.pitch + (e.clientY - dragging[1]) * 0.01));
  dragging = [e.clientX, e.clientY];
  draw();
});
canvas.addEventListener("wheel", (e) => { e.preventDefault(); cam.dist *= Math.exp(e.deltaY * 0.001); draw(); }, { passive: false });

// ---- frames -----------------------------------------------------------------
let frame = null, scene = null, colourBy = "phase";
function decode(buf) {
  const dv = new DataView(buf);
  const magic = String.fromCharCode(...new Uint8Array(buf, 0, 4));
  if (magic !== "FLOE") throw new Error("not a floe frame");
  const n = dv.getUint32(8, true), number = dv.getUint32(12, true), time = dv.getFloat64(16, true);
  const f = (k) => dv.getFloat32(24 + 4 * k, true);
  const lo = [f(0), f(1), f(2)], hi = [f(3), f(4), f(5)], t0 = f(6), t1 = f(7), radius = f(8);
  let at = 60;
  const q = new Uint16Array(buf.slice(at, at + 6 * n)); at += 6 * n;
  const tq = new Uint16Array(buf.slice(at, at + 2 * n)); at += 2 * n;
  const phase = new Uint8Array(buf, at, n); at += n;
  const beta = new Uint8Array(buf, at, n);
  const pos = new Float32Array(3 * n), temp = new Float32Array(n);
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < 3; k++) pos[3 * i + k] = lo[k] + (hi[k] - lo[k]) * q[3 * i + k] / 65535;
    temp[i] = t0 + (t1 - t0) * tq[i] / 65535;
  }
  return { n, number, time, lo, hi, t0, t1, radius, pos, temp, phase: phase.slice(), beta: beta.slice() };
}
function temperatureColour(s) {
  const stops = [[0.15, 0.25, 0.85], [0.2, 0.75, 0.9], [0.95, 0.95, 0.95], [0.98, 0.8, 0.2], [0.85, 0.15, 0.1]];
  const x = Math.max(0, Math.min(1, s)) * 4, k = Math.min(3, Math.floor(x)), t = x - k;
  return stops[k].map((c, j) => c * (1 - t) + stops[k + 1][j] * t);
}
function colours(fr) {
  const c = new Float32Array(3 * fr.n);
  for (let i = 0; i < fr.n; i++) {
    let v;
    if (colourBy === "temperature") v = temperatureColour((fr.temp[i] - fr.t0) / Math.max(1e-6, fr.t1 - fr.t0));
    else if (fr.phase[i] === 0) v = [0.16, 0.42, 0.85];
    else { const b = fr.beta[i] / 255; v = [0.86 * (1 - b) + 0.16 * b, 0.93 * (1 - b) + 0.42 * b, 0.98 * (1 - b) + 0.85 * b]; }
    c.set(v, 3 * i);
  }
  return c;
}
function boxLines(lo, hi) {
  const c = (k) => [k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1], k & 4 ? hi[2] : lo[2]];
  const out = [];
  for (let a = 0; a < 8; a++) for (const bit of [1, 2, 4]) if (!(a & bit)) out.push(...c(a), ...c(a | bit));
  return out;
}
function draw() {
  if (!gl || !frame) return;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  gl.viewport(0, 0, w, h);
  gl.clearColor(0.9, 0.92, 0.95, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  const fov = 0.7, proj = perspective(fov, w / h, 0.01, 100), view = lookAt(eye(), cam.target);
  // Container, floor (coloured when held hot or cold), obstacles.
  gl.useProgram(linesProg);
  gl.uniformMatrix4fv(gl.getUniformLocation(linesProg, "view"), false, view);
  gl.uniformMatrix4fv(gl.getUniformLocation(linesProg, "proj"), false, proj);
  const lineSets = [[boxLines(frame.lo, frame.hi), [0.3, 0.32, 0.38, 1]]];
  for (const o of (scene && scene.obstacles) || []) lineSets.push([boxLines(o.min, o.max), [0.55, 0.25, 0.2, 1]]);
  // The floor as a grid, red or blue while it is held hot or cold (the
  // hot plate), grey while insulated.
  const plate = stats && stats.controls && stats.controls.plate_temperature;
  {
    const [lo, hi] = [frame.lo, frame.hi], y = lo[1] + 1e-4, v = [];
    for (let k = 0; k <= 20; k++) {
      const t = k / 20;
      v.push(lo[0], y, lo[2] + t * (hi[2] - lo[2]), hi[0], y, lo[2] + t * (hi[2] - lo[2]));
      v.push(lo[0] + t * (hi[0] - lo[0]), y, lo[2], lo[0] + t * (hi[0] - lo[0]), y, hi[2]);
    }
    const held = plate !== null && plate !== undefined;
    lineSets.push([v, !held ? [0.6, 0.62, 0.66, 1] : plate > 30 ? [0.85, 0.3, 0.15, 1] : [0.2, 0.4, 0.85, 1]]);
  }
  for (const [v, colour] of lineSets) {
    gl.bindBuffer(gl.ARRAY_BUFFER, buffers.lines);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(v), gl.STREAM_DRAW);
    const at = gl.getAttribLocation(linesProg, "pos");
    gl.enableVertexAttribArray(at);
    gl.vertexAttribPointer(at, 3, gl.FLOAT, false, 0, 0);
    gl.uniform4fv(gl.getUniformLocation(linesProg, "colour"), colour);
    gl.drawArrays(gl.LINES, 0, v.length / 3);
  }
  gl.useProgram(pointsProg);
  gl.uniformMatrix4fv(gl.getUniformLocation(pointsProg, "view"), false, view);
  gl.uniformMatrix4fv(gl.getUniformLocation(pointsProg, "proj"), false, proj);
  gl.uniform1f(gl.getUniformLocation(pointsProg, "radius"), frame.radius);
  gl.uniform1f(gl.getUniformLocation(pointsProg, "scale"), 2 * h / (2 * Math.tan(fov / 2)));
  const bind = (buf, data, name) => {
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STREAM_DRAW);
    const at = gl.getAttribLocation(pointsProg, name);
    gl.enableVertexAttribArray(at);
    gl.vertexAttribPointer(at, 3, gl.FLOAT, false, 0, 0);
  };
  bind(buffers.pos, frame.pos, "pos");
  bind(buffers.col, colours(frame), "col");
  gl.drawArrays(gl.POINTS, 0, frame.n);
}
window.addEventListener("resize", draw);

// ---- socket, stats, controls ----------------------------------------------
let stats = null, ws = null, firstFrame = true;
const fpsTimes = [];
let airHistory = [];
function send(msg) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(msg)); }
function showError(m) { $("message").textContent = m; window.floe.lastError = m; }
function setIfIdle(id, v) { const el = $(id); if (document.activeElement !== el) el.value = v; }
function onStats(s) {
  stats = s; window.floe.stats = s;
  scene = s.scene || scene;
  const c = s.controls;
  setIfIdle("air", c.air_temperature); $("air_v").textContent = c.air_temperature.toFixed(1);
  setIfIdle("h", c.heat_transfer); $("h_v").textContent = c.heat_transfer.toFixed(0);
  const held = c.plate_temperature !== null;
  if (document.activeElement !== $("plate_on")) $("plate_on").checked = held;
  if (held) { setIfIdle("plate", c.plate_temperature); $("plate_v").textContent = c.plate_temperature.toFixed(0); }
  else $("plate_v").textContent = "(insulated)";
  $("plate").disabled = !held || !!(scene && scene.replay);
  setIfIdle("ts", Math.log10(Math.max(1, c.time_scale))); $("ts_v").textContent = c.time_scale.toFixed(0);
  $("s_frame").textContent = s.frame;
  $("s_time").textContent = s.time.toFixed(3) + " s";
  $("s_phase").textContent = s.liquid + " / " + s.solid;
  $("s_ms").textContent = s.ms_per_step.toFixed(2);
  $("s_ratio").textContent = s.sim_to_wall > 0 ? s.sim_to_wall.toFixed(3) : "-";
  $("s_air").textContent = s.air_energy_j.toFixed(1) + " J";
  $("s_temp").textContent = s.mean_temperature.toFixed(2) + " °C";
  airHistory.push([s.time, s.air_energy_j]);
  airHistory = airHistory.filter(([t]) => t > s.time - 0.5 && t <= s.time);
  if (airHistory.length > 1) {
    const [a, b] = [airHistory[0], airHistory[airHistory.length - 1]];
    window.floe.airRate = (b[1] - a[1]) / Math.max(1e-9, b[0] - a[0]);
    $("s_airrate").textContent = window.floe.airRate.toFixed(1) + " W";
  }
  if (scene && scene.replay) {
    $("mode").textContent = "replay";
    for (const el of document.querySelectorAll("#controls input")) el.disabled = true;
    $("endnote").textContent = "A recorded run: at its last frame it stops; Reset goes back to frame 0.";
  }
}
function onFrame(buf) {
  try { frame = decode(buf); } catch (e) { showError(String(e)); return; }
  if (firstFrame) {
    firstFrame = false;
    cam.target = frame.lo.map((v, k) => (v + frame.hi[k]) / 2);
    cam.dist = 1.6 * Math.hypot(...frame.hi.map((v, k) => v - frame.lo[k]));
  }
  $("trange").textContent = "(" + frame.t0.toFixed(1) + " to " + frame.t1.toFixed(1) + " °C)";
  draw();
  window.floe.frames += 1;
  window.floe.frame = frame.number;
  const now = performance.now();
  fpsTimes.push(now);
  while (fpsTimes.length && fpsTimes[0] < now - 1000) fpsTimes.shift();
  $("s_fps").textContent = fpsTimes.length;
  send({ type: "ack" });
}
function connect() {
  ws = new WebSocket("ws://" + location.host + "/ws");
  ws.binaryType = "arraybuffer";
  ws.onmessage = (e) => {
    if (typeof e.data !== "string") return onFrame(e.data);
    const m = JSON.parse(e.data);
    if (m.type === "stats") onStats(m);
    else if (m.type === "error") showError(m.message);
    else if (m.type === "controls_ok") showError("");
  };
  ws.onclose = () => showError("the connection to the run closed: reload the page once floe serve runs again");
}
function sendControls() {
  const msg = { type: "controls", air_temperature: +$("air").value, heat_transfer: +$("h").value,
    time_scale: Math.round(Math.pow(10, +$("ts").value)),
    plate_temperature: $("plate_on").checked ? +$("plate").value : null };
  send(msg);
}
for (const id of ["air", "h", "plate", "ts"]) $(id).addEventListener("change", sendControls);
$("plate_on").addEventListener("change", () => { $("plate").disabled = !$("plate_on").checked; sendControls(); });
$("play").onclick = () => send({ type: "play" });
$("pause").onclick = () => send({ type: "pause" });
$("step").onclick = () => send({ type: "step", frames: Math.max(1, +$("stepn").value | 0) });
$("reset").onclick = () => { airHistory = []; send({ type: "reset" }); };
for (const r of document.querySelectorAll("input[name=colour]")) r.addEventListener("change", (e) => { colourBy = e.target.value; draw(); });
window.floe.send = send;
connect();
