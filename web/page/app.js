// The FIND viewer: the model (the library compiled to WebAssembly, pkg/) on its template,
// sliders along each code's principal directions, and meshes and find-measure output
// opened or dropped on the view. Drawing is three.js; every number shown comes from the
// library (the network, the mesh readers, find-eval's error colours) or from the files.
// The network runs in workers (worker.js), one a core, each on a share of the vertices:
// the page stays responsive while they work, and a slider's update uses every core.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import init, { Info, DroppedMesh, error_colours, read_matrix4 } from './pkg/find_web.js';

const $ = (id) => document.getElementById(id);
const KINDS = ['shape', 'pose', 'texture'];
// At most this many sliders a kind (the official latents.json has 3 directions a kind).
const MAX_SLIDERS = 10;
// find-eval's --errors-max default: the colour scale saturates here.
const ERRORS_MAX_MM = 10;
const params = new URLSearchParams(location.search);
const MODEL = params.get('model') || 'model/';
const WORKERS = Math.max(1, Math.min(8, Number(params.get('workers')) || navigator.hardwareConcurrency || 1));

// The page's state, also what tests and the console read (window.findView).
const state = {
  ready: false,
  loading: 'starting',  // where loading is (a test that waits says where it stopped)
  info: null,        // the model's template and code distribution (no network)
  workers: [],       // {worker, start, end}
  sigmas: { shape: [], pose: [], texture: [] },
  shown: null,       // the sigmas of the mesh on screen
  pending: false,    // an update is asked for or under way
  inFlight: null,    // the update the workers are computing
  updates: [],       // {at, ms, eval_ms} of every update (ms: from the request to the draw)
  files: [],         // {name, ok, error?}: a fit folder is one entry
  batches: 0,        // how many openings (a choice of files, a drop) have been read
  frame: null,       // an opened scan fit's frame.npy (scan → canonical), a THREE.Matrix4
  measurements: null,
  message: '',
};
window.findView = state;

function message(text) {
  state.message = text;
  $('message').textContent = text;
}

// --- three.js scene -------------------------------------------------------------------
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.prepend(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef0f2);
const camera = new THREE.PerspectiveCamera(35, 1, 0.001, 50);
camera.up.set(0, 0, 1); // +Z up (docs/conventions.md)
scene.add(camera);
scene.add(new THREE.HemisphereLight(0xffffff, 0x556070, 2.0));
const key = new THREE.DirectionalLight(0xffffff, 1.6);
key.position.set(0.4, 0.6, 1.0);
camera.add(key);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', render);

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = w + 'px';
  renderer.domElement.style.height = h + 'px';
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', () => { resize(); render(); });

function render() {
  renderer.render(scene, camera);
}

// Looks at `box` from the front-left, above (the foot's +X toward the right of the view).
function frame(box) {
  if (box.isEmpty()) return;
  const sphere = box.getBoundingSphere(new THREE.Sphere());
  const dir = new THREE.Vector3(-0.35, -1.0, 0.55).normalize();
  const dist = sphere.radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  camera.position.copy(sphere.center).addScaledVector(dir, dist);
  camera.near = dist / 100;
  camera.far = dist * 10;
  camera.updateProjectionMatrix();
  controls.target.copy(sphere.center);
  controls.update();
}

function geometry(positions, faces, colours) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(positions), 3));
  if (colours && colours.length === positions.length) {
    g.setAttribute('color', new THREE.BufferAttribute(new Float32Array(colours), 3));
  }
  if (faces.length) {
    g.setIndex(new THREE.BufferAttribute(new Uint32Array(faces), 1));
    g.computeVertexNormals();
  }
  g.computeBoundingBox();
  g.computeBoundingSphere();
  return g;
}

function surface(g, colour, opacity = 1) {
  const vertexColors = g.getAttribute('color') !== undefined;
  const base = vertexColors ? 0xffffff : colour;
  if (g.index === null) {
    return new THREE.Points(g, new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors, color: base }));
  }
  return new THREE.Mesh(g, new THREE.MeshStandardMaterial({
    color: base, vertexColors, roughness: 0.8, metalness: 0,
    side: THREE.DoubleSide, transparent: opacity < 1, opacity,
  }));
}

// --- the model ------------------------------------------------------------------------
let model = null; // the THREE.Mesh of the model

async function fetchOk(path, how) {
  const r = await fetch(MODEL + path);
  if (!r.ok) throw new Error(`${MODEL}${path}: ${r.status} ${r.statusText}`);
  return how === 'text' ? r.text() : new Uint8Array(await r.arrayBuffer());
}

async function loadModel() {
  state.loading = 'fetching the model files';
  const [config, weights, frameJson, latents, template] = await Promise.all([
    fetchOk('config.json', 'text'), fetchOk('weights.safetensors'), fetchOk('template.json', 'text'),
    fetchOk('latents.json', 'text'), fetchOk('template.obj'),
  ]);
  state.loading = 'reading the template';
  const info = new Info(config, latents, template);
  state.info = info;
  const n = info.vertices();
  const parts = Math.min(WORKERS, n);
  let started = 0;
  state.loading = `workers ready: 0 of ${parts}`;
  const positions = new Float32Array(3 * n), colours = new Float32Array(3 * n);
  await Promise.all(Array.from({ length: parts }, (_, k) => new Promise((ready, fail) => {
    const start = Math.floor((k * n) / parts), end = Math.floor(((k + 1) * n) / parts);
    const worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    const w = { worker, start, end };
    state.workers.push(w);
    worker.onmessage = (e) => {
      const m = e.data;
      if (m.type === 'ready') {
        positions.set(m.positions, 3 * start);
        colours.set(m.colours, 3 * start);
        worker.onmessage = (e2) => reply(w, e2.data);
        state.loading = `workers ready: ${++started} of ${parts}`;
        ready();
      } else {
        fail(new Error(m.message));
      }
    };
    worker.onerror = (e) => fail(new Error(e.message || 'a worker failed to start'));
    worker.postMessage({ type: 'load', config, weights, frame: frameJson, latents, template, start, end });
  })));
  model = surface(geometry(positions, info.faces(), colours), 0xd8b8a0);
  scene.add(model);
  for (const kind of KINDS) {
    const k = Math.min(info.directions(kind), MAX_SLIDERS);
    state.sigmas[kind] = new Array(k).fill(0);
    const box = $(kind);
    if (k === 0) box.textContent = 'none in this model';
    for (let i = 0; i < k; i++) box.appendChild(slider(kind, i));
  }
  const examples = JSON.parse(info.pose_examples());
  const select = $('pose-example');
  examples.forEach((e, i) => select.add(new Option(`${i}: ${e.label}`, String(i))));
  select.onchange = () => {
    if (select.value === '') return;
    const s = examples[Number(select.value)].sigmas;
    setKind('pose', state.sigmas.pose.map((_, i) => s[i] ?? 0));
  };
  $('status').textContent =
    `${n} vertices, ${info.faces().length / 3} triangles; ` +
    KINDS.map((k) => `${k} ${info.directions(k)}`).join(', ') + ` directions; ${parts} worker${parts > 1 ? 's' : ''}`;
  state.shown = structuredClone(state.sigmas);
  resize();
  frame(model.geometry.boundingBox);
  render();
}

// What the page shows, for tests and the console.
state.positions = () => Array.from(model.geometry.getAttribute('position').array);
state.colours = () => Array.from(model.geometry.getAttribute('color').array);
state.codes = () => {
  const s = state.shown;
  return JSON.parse(state.info.codes_json(Float32Array.from(s.shape), Float32Array.from(s.pose), Float32Array.from(s.texture)));
};

function slider(kind, i) {
  const row = document.createElement('div');
  row.className = 'slider';
  const label = document.createElement('label');
  label.textContent = `σ${i + 1}`;
  const input = document.createElement('input');
  Object.assign(input, { type: 'range', min: -3, max: 3, step: 0.01, value: 0, id: `${kind}-${i}` });
  input.setAttribute('aria-label', `${kind} direction ${i + 1}, in σ`);
  const out = document.createElement('output');
  out.textContent = '0.00';
  input.addEventListener('input', () => {
    state.sigmas[kind][i] = Number(input.value);
    out.textContent = Number(input.value).toFixed(2);
    scheduleUpdate();
  });
  row.append(label, input, out);
  return row;
}

function setKind(kind, values) {
  values.forEach((v, i) => {
    const input = $(`${kind}-${i}`);
    input.value = String(v);
    state.sigmas[kind][i] = Number(input.value);
    input.nextElementSibling.textContent = Number(input.value).toFixed(2);
  });
  scheduleUpdate();
}

// One update at a time, as fast as the workers go: a change while they work is sent when
// they finish, with the latest values (moves in between are skipped, never queued).
const same = (a, b) => KINDS.every((k) => a[k].length === b[k].length && a[k].every((v, i) => v === b[k][i]));

function scheduleUpdate() {
  if (!model) return;
  state.pending = true;
  if (state.inFlight) return;
  if (same(state.sigmas, state.shown)) {
    state.pending = false;
    return;
  }
  const sigmas = structuredClone(state.sigmas);
  state.inFlight = { id: state.updates.length, sigmas, t0: performance.now(), replies: 0, evalMs: 0 };
  for (const w of state.workers) w.worker.postMessage({ type: 'eval', id: state.inFlight.id, sigmas });
}

function reply(w, m) {
  const job = state.inFlight;
  if (m.type === 'error') {
    message(m.message);
    state.inFlight = null;
    state.pending = false;
    return;
  }
  if (!job || m.id !== job.id) return;
  const g = model.geometry;
  if (m.positions) {
    g.getAttribute('position').array.set(m.positions, 3 * w.start);
    g.getAttribute('position').needsUpdate = true;
    job.moved = true;
  }
  if (m.colours) {
    g.getAttribute('color').array.set(m.colours, 3 * w.start);
    g.getAttribute('color').needsUpdate = true;
  }
  job.evalMs = Math.max(job.evalMs, m.ms);
  if (++job.replies < state.workers.length) return;
  if (job.moved) {
    g.computeVertexNormals();
    g.computeBoundingSphere();
  }
  render();
  const t = performance.now();
  state.shown = job.sigmas;
  state.updates.push({ at: t, ms: t - job.t0, eval_ms: job.evalMs });
  const recent = state.updates.filter((u) => u.at > t - 1000);
  $('rate').textContent =
    `${recent.length} updates in the last second; last ${(t - job.t0).toFixed(1)} ms (network ${job.evalMs.toFixed(1)} ms)`;
  state.inFlight = null;
  scheduleUpdate();
}

// A seeded generator for the Random button (mulberry32), normal draws by Box–Muller.
function rng(seed) {
  let a = seed >>> 0;
  const u = () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
  return () => Math.sqrt(-2 * Math.log(1 - u())) * Math.cos(2 * Math.PI * u());
}

$('mean').onclick = () => KINDS.forEach((k) => setKind(k, state.sigmas[k].map(() => 0)));
$('random').onclick = () => {
  const seed = Number($('seed').value) || 0;
  const normal = rng(seed);
  // Within the sliders' ±3σ.
  KINDS.forEach((k) => setKind(k, state.sigmas[k].map(() => Math.max(-3, Math.min(3, normal())))));
  $('seed').value = String(seed + 1);
};
$('show-model').onchange = (e) => {
  if (model) model.visible = e.target.checked;
  render();
};

// --- opened and dropped files ---------------------------------------------------------
const PALETTE = [0xb0b0b0, 0x4f86c6, 0xe07b39, 0x5aa469];
const dropped = new THREE.Group();
scene.add(dropped);

// A fit folder's files (find-fit writes report.json and fit.ply; make fit-scans adds
// measurements.json) are recognised among what is opened, however they came: the folder
// chosen, dropped, or its files picked. A scan fit is shown in its canonical frame
// (fit-canonical.ply, where measurements.json was measured), and every other mesh opened
// with or after it is placed there by its frame.npy — the scan it was fitted to lands under it.
// Every file find-fit writes (fit/folder.rs: IMAGE_FILES, SCAN_FILES) and make fit-scans'
// measurements.json; those not shown are left aside, anything else opens on its own.
const FIT_FILES = ['fit.ply', 'fit-canonical.ply', 'model-canonical.ply', 'frame.npy', 'shape.npy', 'pose.npy',
  'texture.npy', 'registration.npy', 'overlay.png', 'parts.png', 'report.json', 'log.csv', 'curves.png',
  'measurements.json'];

async function openFiles(list) {
  const files = [...list];
  const errors = [];
  const fits = new Map();
  for (const f of files) {
    const dir = (f.relPath || f.webkitRelativePath || '').split('/').slice(0, -1).join('/');
    if (!fits.has(dir)) fits.set(dir, []);
    fits.get(dir).push(f);
  }
  const loose = [];
  const fitted = [];
  for (const [dir, group] of fits) {
    const ofFit = group.filter((f) => FIT_FILES.includes(f.name));
    const names = new Map(ofFit.map((f) => [f.name, f]));
    if (names.has('report.json') && names.has('fit.ply')) {
      fitted.push([dir, names]);
      loose.push(...group.filter((f) => !FIT_FILES.includes(f.name)));
    } else {
      loose.push(...group);
    }
  }
  const attempt = async (name, work) => {
    try {
      await work();
      state.files.push({ name, ok: true });
    } catch (e) {
      const why = String(e.message || e);
      errors.push(why.startsWith(name) ? why : `${name}: ${why}`);
      state.files.push({ name, ok: false, error: why });
      addListItem(name, null, why);
    }
  };
  for (const [dir, names] of fitted) await attempt(dir || 'fit', () => openFit(dir || 'fit', names));
  // find-measure output last: its landmarks are drawn over the meshes.
  loose.sort((a, b) => a.name.endsWith('.json') - b.name.endsWith('.json'));
  for (const f of loose) await attempt(f.name, () => openFile(f));
  message(errors.join('\n'));
  state.batches += 1;
  const box = new THREE.Box3().setFromObject(dropped);
  if (!box.isEmpty()) {
    if (model) model.visible = false;
    $('show-model').checked = false;
    frame(box);
  }
  render();
}

async function openFit(dir, names) {
  let report;
  try {
    report = JSON.parse(await names.get('report.json').text());
  } catch (e) {
    throw new Error(`report.json: not JSON (${e.message})`);
  }
  const canonical = names.get('fit-canonical.ply');
  const d = report.mean_surface_distance_mm;
  const distance = d ? d.refined ?? d.fitted : null;
  const note = typeof distance === 'number' ? `mean surface distance ${distance.toFixed(2)} mm` : '';
  await openFile(canonical || names.get('fit.ply'), `${dir}/${(canonical || names.get('fit.ply')).name}`, note);
  if (canonical && names.has('frame.npy')) {
    const m = read_matrix4(new Uint8Array(await names.get('frame.npy').arrayBuffer()), `${dir}/frame.npy`);
    state.frame = new THREE.Matrix4().set(...m);
  }
  if (names.has('measurements.json')) {
    openMeasurements(`${dir}/measurements.json`, await names.get('measurements.json').text());
  }
}

async function openFile(file, label = file.name, fitNote = '') {
  const bytes = new Uint8Array(await file.arrayBuffer());
  const ext = file.name.toLowerCase().split('.').pop();
  if (ext === 'json') return openMeasurements(file.name, new TextDecoder().decode(bytes));
  if (!['obj', 'ply', 'stl'].includes(ext)) {
    throw new Error('not a mesh (OBJ, PLY, STL) or find-measure --json output');
  }
  const m = new DroppedMesh(bytes, file.name);
  const errors = m.error_mm();
  let colours = m.colours();
  let note = '';
  if (errors.length) {
    colours = error_colours(errors, ERRORS_MAX_MM);
    const mean = errors.reduce((a, b) => a + b, 0) / errors.length;
    const max = errors.reduce((a, b) => Math.max(a, b), 0);
    note = `error mean ${mean.toFixed(2)} mm, max ${max.toFixed(2)} mm`;
    showColourBar();
  }
  const n = dropped.children.length;
  const obj = surface(geometry(m.positions(), m.faces(), colours), PALETTE[n % PALETTE.length], n > 0 && !errors.length ? 0.65 : 1);
  obj.name = label;
  const placed = !fitNote && state.frame !== null;
  if (placed) obj.applyMatrix4(state.frame);
  dropped.add(obj);
  const notes = [`${m.positions().length / 3} vertices`, note, fitNote, placed ? "placed by the fit's frame.npy" : ''];
  addListItem(label, obj, '', notes.filter(Boolean).join('; '));
}

function addListItem(name, obj, error, info = '') {
  const li = document.createElement('li');
  if (obj) {
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = true;
    box.onchange = () => { obj.visible = box.checked; render(); };
    li.append(box);
  }
  li.append(document.createTextNode(`${obj || !error ? '' : '✗ '}${name}${info ? ' — ' + info : ''}`));
  li.title = error;
  $('files').append(li);
}

function showColourBar() {
  const bar = $('colourbar');
  const c = bar.querySelector('canvas');
  const ctx = c.getContext('2d');
  const n = c.width;
  const mm = Float32Array.from({ length: n }, (_, i) => (i / (n - 1)) * ERRORS_MAX_MM);
  const rgb = error_colours(mm, ERRORS_MAX_MM);
  for (let i = 0; i < n; i++) {
    ctx.fillStyle = `rgb(${rgb[3 * i] * 255},${rgb[3 * i + 1] * 255},${rgb[3 * i + 2] * 255})`;
    ctx.fillRect(i, 0, 1, 1);
  }
  $('colourbar-mid').textContent = String(ERRORS_MAX_MM / 2);
  $('colourbar-max').textContent = `≥ ${ERRORS_MAX_MM}`;
  bar.style.display = 'block';
}

// find-measure --json: the table, the landmarks and the tape lines (girth polygons).
const MEASURES = [
  ['foot_length_mm', 'foot length', 'mm'], ['ball_length_mm', 'ball length', 'mm'],
  ['ball_breadth_mm', 'ball breadth', 'mm'], ['heel_breadth_mm', 'heel breadth', 'mm'],
  ['ball_girth_mm', 'ball girth', 'mm'], ['instep_girth_mm', 'instep girth', 'mm'],
  ['instep_height_mm', 'instep height', 'mm'], ['arch_height_mm', 'arch height', 'mm'],
  ['arch_height_index', 'arch height index', ''], ['ankle_width_mm', 'ankle width', 'mm'],
];

function openMeasurements(name, text) {
  let m;
  try {
    m = JSON.parse(text);
  } catch (e) {
    throw new Error(`not JSON (${e.message})`);
  }
  // A --json run over several meshes writes one object a line: the first is shown.
  if (Array.isArray(m)) m = m[0];
  if (!m || typeof m.foot_length_mm !== 'number') {
    throw new Error('not find-measure --json output (no foot_length_mm)');
  }
  state.measurements = m;
  const rows = MEASURES.filter(([k]) => typeof m[k] === 'number').map(([k, label, unit]) =>
    `<tr data-key="${k}"><td>${label}</td><td class="v">${m[k].toFixed(unit ? 1 : 3)}</td><td>${unit}</td></tr>`);
  const s = m.sizes || {};
  const extra = [['side', m.side], ['toe shape', m.toe_shape], ['EU', s.eu], ['UK', s.uk], ['US men', s.us_men],
    ['Mondopoint', s.mondopoint], ['breadth', s.breadth_class]].filter(([, v]) => v !== undefined);
  for (const [label, v] of extra) {
    rows.push(`<tr data-key="${label}"><td>${label}</td><td class="v">${escapeHtml(String(v))}</td><td></td></tr>`);
  }
  $('measurements').innerHTML = `<h2>Measurements — ${escapeHtml(name)}</h2><table>${rows.join('')}</table>`;
  const marks = new THREE.Group();
  marks.name = name;
  const size = m.foot_length_mm ? m.foot_length_mm * 1e-3 * 0.012 : 0.003;
  const ball = new THREE.SphereGeometry(size, 12, 8);
  const red = new THREE.MeshStandardMaterial({ color: 0xd0203a });
  for (const p of Object.values(m.landmarks || {})) {
    if (!Array.isArray(p) || p.length !== 3) continue;
    const s3 = new THREE.Mesh(ball, red);
    s3.position.set(p[0], p[1], p[2]);
    marks.add(s3);
  }
  const tapes = [0x1a7f37, 0x8250df, 0xbf8700, 0x0969da];
  Object.values(m.girths || {}).forEach((g, i) => {
    if (!Array.isArray(g.polygon) || g.polygon.length < 2) return;
    const pts = g.polygon.map((p) => new THREE.Vector3(p[0], p[1], p[2]));
    const line = new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(pts),
      new THREE.LineBasicMaterial({ color: tapes[i % tapes.length], depthTest: false }));
    line.renderOrder = 1;
    marks.add(line);
  });
  dropped.add(marks);
  addListItem(name, marks, '', `${Object.keys(m.landmarks || {}).length} landmarks, ${Object.keys(m.girths || {}).length} tape lines`);
}

function escapeHtml(s) {
  return s.replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
}

// A dropped folder's files, each with its path in the folder (relPath).
async function entryFiles(entry, prefix = '') {
  if (entry.isFile) {
    const f = await new Promise((ok, fail) => entry.file(ok, fail));
    f.relPath = prefix + f.name;
    return [f];
  }
  const reader = entry.createReader();
  const all = [];
  for (;;) {
    const batch = await new Promise((ok, fail) => reader.readEntries(ok, fail));
    if (!batch.length) break;
    for (const e of batch) all.push(...(await entryFiles(e, `${prefix}${entry.name}/`)));
  }
  return all;
}

$('open').onchange = (e) => openFiles(e.target.files);
$('open-folder').onchange = (e) => openFiles(e.target.files);
view.addEventListener('dragover', (e) => { e.preventDefault(); $('drop').style.display = 'block'; });
view.addEventListener('dragleave', () => { $('drop').style.display = 'none'; });
view.addEventListener('drop', async (e) => {
  e.preventDefault();
  $('drop').style.display = 'none';
  const entries = [...e.dataTransfer.items].map((i) => i.webkitGetAsEntry && i.webkitGetAsEntry()).filter(Boolean);
  if (entries.length && entries.some((x) => x.isDirectory)) {
    const files = [];
    for (const x of entries) files.push(...(await entryFiles(x)));
    openFiles(files);
  } else {
    openFiles(e.dataTransfer.files);
  }
});

// What is drawn of the opened files, for tests: each object's name and its vertices where
// they are drawn (after any placement).
state.objects = () => dropped.children.filter((o) => o.geometry).map((o) => {
  o.updateMatrixWorld(true);
  const p = o.geometry.getAttribute('position');
  const v = new THREE.Vector3();
  const out = new Array(3 * p.count);
  for (let i = 0; i < p.count; i++) {
    v.fromBufferAttribute(p, i).applyMatrix4(o.matrixWorld);
    out[3 * i] = v.x; out[3 * i + 1] = v.y; out[3 * i + 2] = v.z;
  }
  return { name: o.name, positions: out };
});

// --- start ----------------------------------------------------------------------------
resize();
render();
state.loading = 'loading the WebAssembly';
init()
  .then(loadModel)
  .then(() => {
    state.loading = 'done';
    state.ready = true;
  })
  .catch((e) => {
    message(`the model could not be loaded: ${e.message || e}`);
    $('status').textContent = 'no model';
    state.ready = true;
  });
