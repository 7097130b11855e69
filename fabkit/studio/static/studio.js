// fabkit studio page: three.js 3D view (drag = DesignSolver step), 2D crease pattern and
// flat-folded views, readouts. Talks to the Python server through /api/* (JSON).
import * as THREE from "/static/vendor/three.module.min.js";

// Origami Simulator's colours: mountain red, valley blue, boundary black; the paper's
// Fig. 4 shows complementary fold lines lighter (pink / light blue).
const COLORS = {
  M: 0xff0000, V: 0x0000ff, B: 0x000000, F: 0x9a9a9a, U: 0x9a9a9a,
  CM: 0xff8fb8, CV: 0x7fb2ff,
};
const css = (c) => "#" + c.toString(16).padStart(6, "0");
const $ = (id) => document.getElementById(id);

let S = null;          // last full state from the server
let positions = null;  // vertices currently shown in 3D (design or folded)
let selected = new Set();
let atDesign = true;

// ------------------------------------------------------------------ server calls
function status(text, error = false) {
  const el = $("status");
  el.textContent = text;
  el.classList.toggle("error", !!error);
}

async function api(path, body, method = "POST") {
  let resp;
  try {
    const opts = { method, headers: {} };
    if (body instanceof FormData) opts.body = body;
    else if (body !== undefined) {
      opts.body = JSON.stringify(body);
      opts.headers["Content-Type"] = "application/json";
    }
    resp = await fetch(path, opts);
  } catch (e) {
    status("the studio server does not answer (was it stopped?): " + e, true);
    throw e;
  }
  let data;
  try { data = await resp.json(); } catch (e) { data = { error: "bad reply: " + e }; }
  if (!resp.ok || data.error) {
    status(data.error || ("HTTP " + resp.status), true);
    const err = new Error(data.error || resp.status);
    err.handled = true;
    throw err;
  }
  return data;
}

// ------------------------------------------------------------------ 3D view
const view = $("view3d");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(0xf4f5f7);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1e6);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
scene.add(sun);
const controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;

const faceGeom = new THREE.BufferGeometry();
const faceMat = [
  new THREE.MeshLambertMaterial({ color: 0xec008b, side: THREE.FrontSide,
    polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1 }),
  new THREE.MeshLambertMaterial({ color: 0xffffff, side: THREE.BackSide,
    polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1 }),
];
const faceFront = new THREE.Mesh(faceGeom, faceMat[0]);
const faceBack = new THREE.Mesh(faceGeom, faceMat[1]);
scene.add(faceFront, faceBack);
const lineGeom = new THREE.BufferGeometry();
const lines = new THREE.LineSegments(lineGeom, new THREE.LineBasicMaterial({ vertexColors: true }));
scene.add(lines);
const pointGeom = new THREE.BufferGeometry();
const points = new THREE.Points(pointGeom, new THREE.PointsMaterial({
  vertexColors: true, size: 7, sizeAttenuation: false }));
scene.add(points);
let target3d = null;  // target surface wireframe

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  draw2d();
}
new ResizeObserver(resize).observe(view);

function frameCamera(X) {
  const box = new THREE.Box3();
  for (const p of X) box.expandByPoint(new THREE.Vector3(p[0], p[1], p[2]));
  const c = box.getCenter(new THREE.Vector3());
  const r = box.getSize(new THREE.Vector3()).length() / 2 || 1;
  controls.target.copy(c);
  const dist = r / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  const dir = new THREE.Vector3(0.45, -0.8, 0.65).normalize();
  camera.position.copy(c).addScaledVector(dir, dist);
  camera.up.set(0, 0, 1);
  camera.near = r / 100; camera.far = r * 100;
  camera.updateProjectionMatrix();
  controls.update();
}

function edgeColor(i) {
  const a = S.assignment[i], k = S.kind[i];
  if (k === "CFL" && (a === "M" || a === "V")) return COLORS["C" + a];
  return COLORS[a] ?? COLORS.F;
}

function buildTopology() {
  const tri = [];
  for (const f of S.faces) tri.push(f[0], f[1], f[2], f[0], f[2], f[3]);
  faceGeom.setIndex(tri);
  const lc = new Float32Array(S.edges.length * 6);
  const col = new THREE.Color();
  S.edges.forEach((e, i) => {
    col.setHex(edgeColor(i));
    lc.set([col.r, col.g, col.b, col.r, col.g, col.b], 6 * i);
  });
  lineGeom.setAttribute("color", new THREE.BufferAttribute(lc, 3));
}

function setPositions(X) {
  positions = X;
  const n = X.length;
  const pos = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) pos.set(X[i], 3 * i);
  faceGeom.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  faceGeom.computeVertexNormals();
  faceGeom.computeBoundingSphere();
  const lp = new Float32Array(S.edges.length * 6);
  S.edges.forEach(([a, b], i) => { lp.set(X[a], 6 * i); lp.set(X[b], 6 * i + 3); });
  lineGeom.setAttribute("position", new THREE.BufferAttribute(lp, 3));
  lineGeom.computeBoundingSphere();
  pointGeom.setAttribute("position", new THREE.BufferAttribute(pos.slice(), 3));
  colorPoints();
  pointGeom.computeBoundingSphere();
}

function colorPoints() {
  if (!positions) return;
  const n = positions.length;
  const pc = new Float32Array(n * 3);
  const pins = new Set(S.pins);
  const onPlane = new Set(S.planes.flat());
  for (let i = 0; i < n; i++) {
    let c = [0.25, 0.25, 0.3];
    if (onPlane.has(i)) c = [0.1, 0.6, 0.2];
    if (pins.has(i)) c = [0.0, 0.0, 0.0];
    if (selected.has(i)) c = [1.0, 0.6, 0.0];
    if (i === dragVertex) c = [1.0, 0.85, 0.0];
    pc.set(c, 3 * i);
  }
  pointGeom.setAttribute("color", new THREE.BufferAttribute(pc, 3));
}

function render() {
  sun.position.copy(camera.position);
  renderer.render(scene, camera);
  requestAnimationFrame(render);
}

// ------------------------------------------------------------------ 2D views
function draw2dInto(canvas, P, faceAlpha) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (!w || !h) return;
  canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.fillStyle = "#ffffff"; g.fillRect(0, 0, w, h);
  if (!P || !P.length) return;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [x, y] of P) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  const m = 14, s = Math.min((w - 2 * m) / (x1 - x0 || 1), (h - 2 * m) / (y1 - y0 || 1));
  const ox = (w - s * (x1 - x0)) / 2, oy = (h - s * (y1 - y0)) / 2;
  const tx = (p) => [ox + s * (p[0] - x0), h - (oy + s * (p[1] - y0))];
  g.fillStyle = `rgba(236, 0, 139, ${faceAlpha})`;
  for (const f of S.faces) {
    g.beginPath();
    f.forEach((v, j) => { const [x, y] = tx(P[v]); j ? g.lineTo(x, y) : g.moveTo(x, y); });
    g.closePath(); g.fill();
  }
  g.lineWidth = 1.2;
  S.edges.forEach(([a, b], i) => {
    g.strokeStyle = css(edgeColor(i));
    g.beginPath();
    const pa = tx(P[a]), pb = tx(P[b]);
    g.moveTo(pa[0], pa[1]); g.lineTo(pb[0], pb[1]); g.stroke();
  });
}

function draw2d() {
  if (!S) return;
  draw2dInto($("developed"), S.developed, 0.06);
  draw2dInto($("flatfolded"), S.flat_folded, 0.05);
}

// ------------------------------------------------------------------ readouts
function fmt(x) { return (x === undefined || x === null) ? "–" : Number(x).toExponential(2); }
function readouts(st) {
  const r = st.residuals || {};
  const put = (id, v) => {
    const el = $(id); el.textContent = fmt(v);
    el.className = v < 1e-8 ? "good" : "bad";
  };
  put("r-dev", r.dev); put("r-ff", r.ff); put("r-planar", r.planar);
  put("r-extra", Math.max(r.plane || 0, r.bar || 0)); put("r-max", st.residual);
  $("undo").disabled = !st.can_undo; $("redo").disabled = !st.can_redo;
  $("rigid").checked = !!st.rigid;
  $("constraints").textContent = `${st.pins.length} pinned · ${st.planes.length} plane(s)` +
    (st.rigid ? " · rigid boundary loops" : "") + (selected.size ? ` · ${selected.size} selected` : "");
  $("target").textContent = st.target ? "target: " + st.target : "no target surface";
}

function decodeF32(b64) {
  // (n, 3) vertices from base64 of little-endian float32, row-major (POST /api/drag)
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  const dv = new DataView(bytes.buffer);
  const n = bytes.length / 12, X = new Array(n);
  for (let i = 0; i < n; i++) {
    X[i] = [dv.getFloat32(12 * i, true), dv.getFloat32(12 * i + 4, true),
            dv.getFloat32(12 * i + 8, true)];
  }
  return X;
}

function applyState(st, full, reframe = false) {
  if (full) {
    const first = !S || reframe;
    S = st;
    buildTopology();
    setPositions(st.vertices);
    if (first) frameCamera(st.vertices);
    const deg = st.t_design * 180 / Math.PI;
    $("fold").value = deg.toFixed(1);
    $("fold-value").textContent = deg.toFixed(1) + "°";
    $("t-label").textContent = "(design state, t = " + deg.toFixed(1) + "°)";
    atDesign = true;
    draw2d();
  } else {
    if (st.vertices_f32 !== undefined) {
      st.vertices = decodeF32(st.vertices_f32);
      delete st.vertices_f32;
    }
    Object.assign(S, st);
    setPositions(st.vertices);
  }
  readouts(S);
  scheduleAnalysis();
}

async function refresh() {
  const st = await api("/api/state", undefined, "GET");
  applyState(st, true);
  return st;
}

// ------------------------------------------------------------------ picking and dragging
const raycaster = new THREE.Raycaster();
let dragVertex = -1, dragPlane = null, pending = null, inFlight = false, begin = false;
let updates = [];

function screenOf(p) {
  const v = new THREE.Vector3(p[0], p[1], p[2]).project(camera);
  const r = renderer.domElement.getBoundingClientRect();
  return [(v.x + 1) / 2 * r.width, (1 - v.y) / 2 * r.height, v.z];
}

function pick(ev) {
  if (!positions) return -1;
  const r = renderer.domElement.getBoundingClientRect();
  const mx = ev.clientX - r.left, my = ev.clientY - r.top;
  let best = -1, bd = 12 * 12, bz = Infinity;
  positions.forEach((p, i) => {
    const [x, y, z] = screenOf(p);
    const d = (x - mx) ** 2 + (y - my) ** 2;
    if (d < bd || (d === bd && z < bz)) { bd = d; best = i; bz = z; }
  });
  return best;
}

function mouseRay(ev) {
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2((ev.clientX - r.left) / r.width * 2 - 1,
    -((ev.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  return raycaster.ray;
}

async function toDesign() {
  if (atDesign) return;
  setPositions(S.vertices);
  const deg = S.t_design * 180 / Math.PI;
  $("fold").value = deg.toFixed(1);
  $("fold-value").textContent = deg.toFixed(1) + "°";
  $("t-label").textContent = "(design state)";
  atDesign = true;
}

renderer.domElement.addEventListener("pointerdown", async (ev) => {
  if (ev.button !== 0) return;
  const k = pick(ev);
  if (k < 0) return;           // orbit
  controls.enabled = false;
  ev.preventDefault();
  if (ev.shiftKey) {
    try { applyState(await api("/api/pin", { vertex: k }), false); status(`vertex ${k} pin toggled`); }
    catch (e) { if (!e.handled) throw e; }
    controls.enabled = true;
    return;
  }
  if (ev.altKey) {
    selected.has(k) ? selected.delete(k) : selected.add(k);
    colorPoints(); readouts(S);
    controls.enabled = true;
    return;
  }
  await toDesign();
  dragVertex = k; begin = true;
  const p = new THREE.Vector3(...positions[k]);
  const n = new THREE.Vector3(); camera.getWorldDirection(n);
  dragPlane = new THREE.Plane().setFromNormalAndCoplanarPoint(n, p);
  renderer.domElement.setPointerCapture(ev.pointerId);
  colorPoints();
  status(`dragging vertex ${k}`);
}, { capture: true });

renderer.domElement.addEventListener("pointermove", (ev) => {
  if (dragVertex < 0) return;
  const hit = new THREE.Vector3();
  if (!mouseRay(ev).intersectPlane(dragPlane, hit)) return;
  pending = { vertex: dragVertex, target: [hit.x, hit.y, hit.z] };
  pump();
});

async function pump() {
  if (inFlight || !pending) return;
  // the reply's vertices as base64 float32 (what three.js draws), not a list of lists
  const body = { ...pending, mode: $("drag-mode").value, begin, encoding: "f32" };
  pending = null; inFlight = true;
  begin = false;
  try {
    const st = await api("/api/drag", body);
    applyState(st, false);
    updates.push(performance.now());
    updates = updates.filter((t) => t > performance.now() - 1000);
    $("rate").textContent = String(updates.length);
    if (st.message) status(st.message, true);
    else status(`vertex ${body.vertex}: ${st.steps} step(s), max |c| = ${fmt(st.residual)}`);
  } catch (e) { if (!e.handled) status(String(e), true); }
  inFlight = false;
  if (pending) pump();
  else if (dragVertex < 0) finishDrag();
}

async function finishDrag() {
  if (inFlight || pending) return;  // pump() calls again when the last update is back
  try { await refresh(); } catch (e) { if (!e.handled) status(String(e), true); }
}

renderer.domElement.addEventListener("pointerup", (ev) => {
  if (dragVertex < 0) { controls.enabled = true; return; }
  dragVertex = -1; dragPlane = null;
  controls.enabled = true;
  colorPoints();
  finishDrag();
});

// ------------------------------------------------------------------ fold slider
let foldBusy = false, foldWant = null;
$("fold").addEventListener("input", () => {
  foldWant = parseFloat($("fold").value);
  $("fold-value").textContent = foldWant.toFixed(1) + "°";
  foldPump();
});
async function foldPump() {
  if (foldBusy || foldWant === null) return;
  const deg = foldWant; foldWant = null; foldBusy = true;
  try {
    const r = await api("/api/fold", { t: deg * Math.PI / 180 });
    setPositions(r.vertices);
    atDesign = false;
    $("t-label").textContent = `(folded to t = ${deg.toFixed(1)}°)`;
    status(`folded to t = ${deg.toFixed(1)}° (Eq. 3)`);
  } catch (e) { if (!e.handled) status(String(e), true); }
  foldBusy = false;
  if (foldWant !== null) foldPump();
}
$("to-design").onclick = () => { toDesign(); status("design state"); };

// ------------------------------------------------------------------ buttons
const act = (id, fn) => $(id).addEventListener("click", async () => {
  try { await fn(); } catch (e) { if (!e.handled) status(String(e), true); }
});
act("undo", async () => { applyState(await api("/api/undo", {}), true); status("undone"); });
act("redo", async () => { applyState(await api("/api/redo", {}), true); status("redone"); });
act("plane", async () => {
  applyState(await api("/api/plane", { vertices: [...selected] }), false);
  status(`${selected.size} vertices kept on their plane`); selected.clear(); colorPoints();
});
act("clear", async () => { applyState(await api("/api/clear", {}), false); status("constraints cleared"); });
$("rigid").addEventListener("change", async () => {
  try { applyState(await api("/api/rigid", { on: $("rigid").checked }), false);
    status($("rigid").checked ? "boundary loop strips are rigid" : "rigid loops off"); }
  catch (e) { $("rigid").checked = !$("rigid").checked; }
});
act("open", async () => {
  const v = $("open-path").value.trim();
  if (!v) { status("type a .fold/.svg path or a generator spec (miura:rows=8,cols=8)", true); return; }
  const body = /\.(fold|svg)$/i.test(v) ? { path: v } : { generate: v };
  applyState(await api("/api/open", body), true, true); status("opened " + v);
});
$("open-file").addEventListener("change", async () => {
  const f = $("open-file").files[0]; if (!f) return;
  const fd = new FormData(); fd.append("file", f);
  try { applyState(await api("/api/open", fd), true, true); status("opened " + f.name); }
  catch (e) { /* the message is shown; the design is the one before */ }
});
act("save", async () => {
  const r = await api("/api/save", { path: $("save-path").value.trim() || null });
  status("saved " + r.saved);
});
act("analyse", () => analyse(false));
act("collide", () => analyse(true));
act("pull", async () => {
  const p = $("target-path").value.trim();
  if (p) await api("/api/target", { path: p });
  const r = await api("/api/pull", { steps: 10 });
  applyState(r, true); status(`pulled towards the target: largest gap ${r.gap.toPrecision(3)}`);
});
$("target-file").addEventListener("change", async () => {
  const f = $("target-file").files[0]; if (!f) return;
  const fd = new FormData(); fd.append("file", f);
  try { applyState(await api("/api/target", fd), false); status("target surface " + f.name); }
  catch (e) { /* shown */ }
});
act("export", async () => {
  status("running the fabkit origami pipeline…");
  const r = await api("/api/export", {
    out: $("export-out").value.trim() || null, thickness: +$("thickness").value,
    min_angle_deg: +$("min-angle").value, fold_deg: +$("fold-deg").value,
    sheet: $("sheet").value.trim() });
  const el = $("export-result");
  el.innerHTML = "";
  const p = document.createElement("div");
  p.textContent = `${r.files.length} files in ${r.out}`;
  el.appendChild(p);
  for (const s of r.sheets.slice(0, 4)) {
    const img = document.createElement("img"); img.src = "/files/" + s + "?v=" + Date.now();
    img.alt = s; el.appendChild(img);
  }
  status("exported to " + r.out);
});

let analysisTimer = null, analysisVersion = -1;
function scheduleAnalysis() {
  if (!S || S.version === analysisVersion) return;
  clearTimeout(analysisTimer);
  analysisTimer = setTimeout(() => { if (dragVertex < 0) analyse(false).catch(() => {}); }, 700);
}
async function analyse(collisions) {
  const v = S.version;
  $("analysis").textContent = collisions ? "checking collisions…" : "computing…";
  const r = await api("/api/analysis", { thickness: +$("thickness").value,
    min_angle_deg: +$("min-angle").value, collisions });
  analysisVersion = v;
  let text = `folding range t ∈ [${r.range_deg[0].toFixed(1)}°, ${r.range_deg[1].toFixed(1)}°]`;
  if (r.collisions) text += r.collisions.clean ? " · no collisions" :
    ` · panels ${r.collisions.first_pair.join(" & ")} collide at ${r.collisions.first_t_deg.toFixed(1)}°`;
  $("analysis").textContent = text;
}
window.addEventListener("keydown", (ev) => {
  if (ev.target.tagName === "INPUT") return;
  if ((ev.ctrlKey || ev.metaKey) && ev.key === "z") $("undo").click();
  if ((ev.ctrlKey || ev.metaKey) && ev.key === "y") $("redo").click();
});

// ------------------------------------------------------------------ tabs and panels view
document.querySelectorAll(".tab").forEach((b) => b.addEventListener("click", () => {
  document.querySelectorAll(".tab").forEach((x) => x.classList.toggle("active", x === b));
  document.querySelectorAll(".page").forEach((p) => p.classList.toggle("active", p.id === b.dataset.tab));
  if (b.dataset.tab === "panels") panelsView.resize(); else resize();
}));

const panelsView = (() => {
  const el = $("panels3d");
  const r2 = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  r2.setClearColor(0xf4f5f7);
  el.appendChild(r2.domElement);
  const sc = new THREE.Scene();
  const cam = new THREE.PerspectiveCamera(40, 1, 0.1, 1e7);
  sc.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.8));
  const ctl = new THREE.OrbitControls(cam, r2.domElement);
  let group = new THREE.Group(); sc.add(group);
  function resize() {
    const w = el.clientWidth, h = el.clientHeight;
    if (!w || !h) return;
    r2.setSize(w, h); cam.aspect = w / h; cam.updateProjectionMatrix();
  }
  new ResizeObserver(resize).observe(el);
  (function loop() { r2.render(sc, cam); requestAnimationFrame(loop); })();
  function show(data) {
    sc.remove(group); group = new THREE.Group(); sc.add(group);
    const sg = new THREE.BufferGeometry();
    sg.setAttribute("position", new THREE.BufferAttribute(new Float32Array(data.surface.vertices.flat()), 3));
    sg.setIndex(data.surface.faces.flat());
    sg.computeVertexNormals();
    group.add(new THREE.Mesh(sg, new THREE.MeshLambertMaterial({ color: 0xdddddd, side: THREE.DoubleSide,
      polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 })));
    for (const c of data.curves) {
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(c.flat()), 3));
      group.add(new THREE.Line(g, new THREE.LineBasicMaterial({ color: 0x222222 })));
    }
    const col = new THREE.Color();
    data.strips.forEach((s) => {
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(s.vertices.flat()), 3));
      g.setIndex(s.faces.flat()); g.computeVertexNormals();
      col.setHSL(0.66 * (1 - s.value), 0.85, 0.5);
      group.add(new THREE.Mesh(g, new THREE.MeshLambertMaterial({ color: col.getHex(), side: THREE.DoubleSide })));
    });
    const box = new THREE.Box3().setFromObject(group);
    const c = box.getCenter(new THREE.Vector3()), r = box.getSize(new THREE.Vector3()).length() / 2;
    ctl.target.copy(c); cam.up.set(0, 0, 1);
    const dist = r / Math.sin(THREE.MathUtils.degToRad(cam.fov / 2)) * 1.05;
    cam.position.copy(c).addScaledVector(new THREE.Vector3(0.45, -0.8, 0.65).normalize(), dist); cam.near = r / 100; cam.far = r * 100;
    cam.updateProjectionMatrix(); ctl.update();
  }
  return { resize, show };
})();

act("p-run", async () => {
  status("running the panels pipeline (pattern, strips, unfolding, sheets)…");
  const r = await api("/api/panels", { surface: $("p-surface").value.trim(),
    width: +$("p-width").value, color_by: $("p-color").value });
  panelsView.show(r);
  $("p-result").textContent = `${r.summary.panels} strips, ${r.summary.curves} geodesics, ` +
    `${r.summary.sheets} sheet(s); colour: ${r.color_label} ` +
    `${r.range[0].toPrecision(3)} (blue) … ${r.range[1].toPrecision(3)} (red)`;
  const el = $("p-sheets"); el.innerHTML = "";
  for (const s of r.sheets) {
    const img = document.createElement("img"); img.src = "/files/" + s + "?v=" + Date.now();
    img.alt = s; el.appendChild(img);
  }
  status(`panels: ${r.summary.panels} strips in ${r.out}`);
});

// ------------------------------------------------------------------ start
// for scripts and tests: the state, shown positions and a vertex's position on screen
window.studio = {
  state: () => S, positions: () => positions, camera, renderer,
  screenOf: (i) => {
    const r = renderer.domElement.getBoundingClientRect();
    const [x, y] = screenOf(positions[i]);
    return [r.left + x, r.top + y];
  },
  busy: () => inFlight || pending !== null || foldBusy || foldWant !== null,
};
refresh().then(() => {
  resize(); status("ready: drag a vertex of the 3D view"); window.studio.ready = true;
})
  .catch((e) => { if (!e.handled) status("could not load the design: " + e, true); });
render();
