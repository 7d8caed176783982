// The cell editor: a world of the worlds store (/api/worlds) built and changed as a robotics
// engineer does at a new cell. Classes and objects as a tree (inheritance), a form for each,
// objects placed by dragging their footprints in a top view; positions taken by jogging the
// arm of the world's editing cell (/api/worlds/{name}/jog, /capture) as at a teach pendant; a
// plan composed from the declared operators and the world's objects, checked line by line
// while it is composed (/api/plans/check); undo and the change history; the viewer beside it
// shows the world's editing cell (its recording on the live stream). Every change goes
// through the server's world loader: a refusal (400 with `field`) is shown in words next to
// the field it names. The document speaks metres and degrees of yaw; the page mm, degrees, N.

import { $, el } from './dom.js';
import { attribute, num, value as shownValue } from './units.js';
import { liveViewerSrc, showRecording } from './viewer.js';

const SVG = 'http://www.w3.org/2000/svg';

const state = {
  worlds: null, // GET /api/worlds
  name: null, // the world open
  doc: null, // its document DTO (GET /api/worlds/{name})
  model: null, // its resolved model (GET /api/world?world=)
  arm: null, // its editing cell's arm (GET /api/worlds/{name}/arm), null if unavailable
  operators: [],
  selected: null, // {kind: 'class' | 'object', name} or {kind, name: null} for a new one
  plan: [], // the plan editor's lines: {operator, gripped, target}
};

const operator = () => $('operator').value.trim();
const enc = encodeURIComponent;
const worldPath = (p = '') => `/api/worlds/${enc(state.name)}${p}`;
const withOperator = (path) => (operator() ? `${path}${path.includes('?') ? '&' : '?'}operator=${enc(operator())}` : path);
const toM = (mmText) => Number(mmText) / 1000;
const toMm = (m) => Math.round(m * 10000) / 10;
const mmText = (v) => `(${v.map((x) => num(x * 1000, 1)).join(', ')}) mm`;

/** Marks that the page has handled one more request (the browser tests wait on it). */
function settled() {
  document.body.dataset.seq = String(Number(document.body.dataset.seq ?? 0) + 1);
}

/** One request: `{ok, status, body}`; a body that is not JSON is `{error}`. */
async function call(method, path, body) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['content-type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let json = null;
  try { json = text ? JSON.parse(text) : null; } catch { json = { error: `HTTP ${res.status}: not JSON` }; }
  return { ok: res.ok, status: res.status, body: json };
}

// ----- errors next to their fields -----------------------------------------------------------

function clearErrors(scope) {
  for (const e of document.querySelectorAll('.field-error')) {
    if (!scope || e.dataset.for.startsWith(scope)) e.textContent = '';
  }
}

function showAt(key, message) {
  const box = document.querySelector(`.field-error[data-for="${key}"]`) ?? document.querySelector('.field-error[data-for="new"]');
  box.textContent = message;
  box.dataset.shown = String(Number(box.dataset.shown ?? 0) + 1);
}

/** The form field a refusal's `field` (a JSON path of the document or the body) names. */
function fieldKey(form, field = '') {
  const f = String(field);
  if (form === 'class') {
    if (/\.slots\b/.test(f)) return 'class-slots';
    if (/\.stack_offset_m/.test(f)) return 'class-stack';
    if (/\.attributes\.capacity/.test(f)) return 'class-capacity';
    if (/\.attributes\.grip_force_n/.test(f)) return 'class-grip';
    if (/\.attributes\.movable/.test(f)) return 'class-movable';
    if (/\.attributes/.test(f)) return 'class-attrs';
    if (/\.parent/.test(f)) return 'class-parent';
    if (f === 'name' || f === 'classes' || /^classes\[\d+\](\.name)?$/.test(f)) return 'class-name';
    return 'class-form';
  }
  if (form === 'object') {
    if (/\.class\b/.test(f)) return 'obj-class';
    if (/\.geometry/.test(f)) return 'obj-shape';
    if (/\.placement\.parent/.test(f)) return 'obj-on';
    if (/\.placement/.test(f)) return 'obj-at';
    if (/\.attributes/.test(f)) return 'obj-attrs';
    if (f === 'name' || /^objects\[\d+\]\.name$/.test(f)) return 'obj-name';
    return 'object-form';
  }
  return form;
}

/** Shows a refusal in words next to the field it names (`form`: which form sent it). */
function refusal(form, res) {
  const b = res.body ?? {};
  let words = b.error ?? `HTTP ${res.status}`;
  if (b.controller) words = `${words} (controlled by ${b.controller}: take control first)`;
  const key = fieldKey(form, b.field);
  showAt(key, b.field ? `${words} — at ${b.field}` : words);
}

// ----- the world open ------------------------------------------------------------------------

async function loadWorlds() {
  const res = await call('GET', '/api/worlds');
  if (!res.ok) throw new Error(res.body?.error ?? `GET /api/worlds: ${res.status}`);
  state.worlds = res.body;
  const pick = $('world-pick');
  const keep = pick.value;
  pick.replaceChildren(...res.body.worlds.map((w) => el('option', { value: w.name },
    `${w.name}${w.writable ? '' : ' (shipped, read-only)'}`)));
  if (keep) pick.value = keep;
  const [copy, robot] = [$('new-copy').value, $('new-robot').value];
  $('new-copy').replaceChildren(...res.body.worlds.map((w) => el('option', { value: w.name }, w.name)));
  $('new-robot').replaceChildren(...res.body.robots.map((r) => el('option', { value: r.replace(/\.urdf$/, '') }, r.replace(/\.urdf$/, ''))));
  if (copy) $('new-copy').value = copy;
  if (robot) $('new-robot').value = robot;
}

async function openWorld(name) {
  state.name = name;
  $('world-pick').value = name;
  const q = new URLSearchParams(location.search);
  q.set('world', name);
  history.replaceState(null, '', `${location.pathname}?${q}${location.hash}`);
  state.selected = null;
  state.plan = [];
  await refresh();
  const first = state.doc?.document?.plans?.[0];
  if (first) loadPlan(first.name);
  else renderPlan();
}

/** Reads the world again (document, model, arm, history) and redraws everything. */
async function refresh(doc) {
  if (!state.name) return;
  if (doc) state.doc = doc;
  else {
    const res = await call('GET', worldPath());
    if (!res.ok) { $('world-error').textContent = res.body?.error ?? `HTTP ${res.status}`; return; }
    state.doc = res.body;
  }
  const [model, arm, hist] = await Promise.all([
    call('GET', `/api/world?world=${enc(state.name)}`),
    call('GET', worldPath('/arm')),
    call('GET', worldPath('/history')),
  ]);
  state.model = model.ok ? model.body : null;
  $('world-error').textContent = model.ok ? '' : `the world does not load: ${model.body?.error}`;
  state.arm = arm.ok ? arm.body : null;
  if (!arm.ok) $('jog-error').textContent = `jogging is not available: ${arm.body?.error ?? `HTTP ${arm.status}`}`;
  renderWorld();
  renderHistory(hist.ok ? hist.body.changes : []);
  followInViewer();
  await checkPlan();
}

/** Shows the world's editing cell in the viewer: its recording on the live stream
 * (`GET /api/viz?world=`), which every edit and jog updates. */
async function followInViewer() {
  const frame = $('viewer');
  if (!frame.getAttribute('src')) return;
  const res = await call('GET', `/api/viz?world=${enc(state.name)}`);
  const id = res.ok ? res.body.recording_id : null;
  if (id && frame.dataset.wanted !== id) showRecording(frame, id);
}

function renderWorld() {
  const d = state.doc;
  const w = d.document;
  $('status').textContent = `${d.name} · ${d.writable ? 'yours' : 'shipped, read-only'} · ${d.changes} changes`;
  $('status').dataset.world = d.name;
  document.body.dataset.changes = String(d.changes);
  $('world-description').textContent = w.description ?? '';
  $('editor-status').textContent = d.editor ? `controlled by ${d.editor}` : 'nobody controls its editing';
  $('editor-status').dataset.editor = d.editor ?? '';
  renderTree();
  renderForm();
  renderTop();
  renderArm();
  renderTake();
  renderFacts();
  renderPlan();
}

// ----- the tree of classes and objects -------------------------------------------------------

const classes = () => state.doc?.document?.classes ?? [];
const objects = () => state.doc?.document?.objects ?? [];
const modelObject = (name) => state.model?.objects?.find((o) => o.name === name);

function positionsText(positions) {
  return Object.entries(positions ?? {}).map(([n, p]) => {
    const v = p.offset_m ?? p.position_m ?? [0, 0, 0];
    const where = p.type === 'world' ? 'world' : p.type === 'relative' ? `of ${p.object}` : 'Δ';
    return `${n} ${where} ${mmText(v)}`;
  }).join(' · ');
}

function renderTree() {
  const names = new Set(classes().map((c) => c.name));
  const kids = new Map();
  for (const c of classes()) {
    const parent = c.parent && names.has(c.parent) ? c.parent : null;
    if (!kids.has(parent)) kids.set(parent, []);
    kids.get(parent).push(c);
  }
  const isSel = (kind, name) => state.selected?.kind === kind && state.selected?.name === name;
  const branch = (parent) => (kids.get(parent) ?? []).map((c) => {
    const attrs = Object.entries(c.attributes ?? {}).map(([k, v]) => `${k}=${attribute(k, v)}`);
    const layout = c.slots ? ` · ${c.slots.length} slots` : c.stack_offset_m ? ` · stack ${mmText(c.stack_offset_m)}` : '';
    const own = objects().filter((o) => o.class === c.name).map((o) => {
      const m = modelObject(o.name);
      return el('li', { class: `obj${isSel('object', o.name) ? ' selected' : ''}`, 'data-object': o.name },
        el('span', { class: 'item mono', onclick: () => select('object', o.name) }, o.name),
        el('span', { class: 'pos' }, m ? `at ${mmText(m.pose.position_m)}` : ''),
        el('span', { class: 'pos', 'data-positions': o.name }, positionsText(o.positions)));
    });
    return el('li', { class: isSel('class', c.name) ? 'selected' : '', 'data-class': c.name },
      el('span', { class: 'item mono', onclick: () => select('class', c.name) }, c.name),
      el('span', { class: 'dim small' }, `  ${attrs.join(' ')}${layout}`),
      el('span', { class: 'pos', 'data-positions': c.name }, positionsText(c.positions)),
      el('ul', {}, ...own, ...branch(c.name)));
  });
  $('tree').replaceChildren(...branch(null));
}

function select(kind, name) {
  state.selected = { kind, name };
  clearErrors('class');
  clearErrors('obj');
  clearErrors('object');
  renderTree();
  renderForm();
  renderTop();
}

// ----- the class form ------------------------------------------------------------------------

const ATTR_FIELDS = ['movable', 'grip_force_n', 'capacity'];

function attrsText(attrs, skip = []) {
  return Object.entries(attrs ?? {}).filter(([k]) => !skip.includes(k)).map(([k, v]) => `${k} = ${v}`).join('\n');
}

/** `name = value` lines as attributes; a bad line throws its words. */
function parseAttrs(text) {
  const out = {};
  for (const [i, raw] of text.split('\n').entries()) {
    const line = raw.trim();
    if (!line) continue;
    const m = /^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.+)$/.exec(line);
    if (!m) throw new Error(`line ${i + 1}: write \`name = value\`, found \`${line}\``);
    const v = m[2].trim();
    out[m[1]] = v === 'true' ? true : v === 'false' ? false : Number.isFinite(Number(v)) ? Number(v) : v;
  }
  return out;
}

/** One `x, y, z` (mm) a line as slots in the container's frame; a bad line throws. */
function parseSlots(text) {
  const slots = [];
  for (const [i, raw] of text.split('\n').entries()) {
    const line = raw.trim();
    if (!line) continue;
    const parts = line.split(/[,\s]+/).filter(Boolean).map(Number);
    if (parts.length !== 3 || !parts.every(Number.isFinite)) {
      throw new Error(`slot ${slots.length + 1} (line ${i + 1}): write three numbers in mm, x, y, z — found \`${line}\``);
    }
    slots.push({ type: 'object', offset_m: parts.map((x) => x / 1000) });
  }
  return slots;
}

function renderForm() {
  const s = state.selected;
  $('class-form').hidden = s?.kind !== 'class';
  $('object-form').hidden = s?.kind !== 'object';
  if (s?.kind === 'class') fillClass(classes().find((c) => c.name === s.name));
  if (s?.kind === 'object') fillObject(objects().find((o) => o.name === s.name));
}

function fillClass(c) {
  $('class-name').value = c?.name ?? '';
  $('class-name').disabled = Boolean(c);
  $('class-parent').replaceChildren(el('option', { value: '' }, '(none: a root class)'),
    ...classes().filter((x) => x.name !== c?.name).map((x) => el('option', { value: x.name }, x.name)));
  $('class-parent').value = c?.parent ?? (c ? '' : 'object');
  const a = c?.attributes ?? {};
  $('class-movable').value = a.movable === undefined ? '' : String(a.movable);
  $('class-grip').value = a.grip_force_n ?? '';
  $('class-capacity').value = a.capacity ?? '';
  $('class-layout').value = c?.slots ? 'slots' : c?.stack_offset_m ? 'stack' : '';
  $('class-slots').value = (c?.slots ?? []).map((p) => (p.offset_m ?? p.position_m).map((x) => toMm(x)).join(', ')).join('\n');
  const st = c?.stack_offset_m ?? ['', '', ''];
  ['x', 'y', 'z'].forEach((ax, i) => { $(`class-stack-${ax}`).value = st[i] === '' ? '' : toMm(st[i]); });
  $('class-attrs').value = attrsText(a, ATTR_FIELDS);
  $('class-delete').disabled = !c;
  showLayoutRows();
}

function showLayoutRows() {
  const layout = $('class-layout').value;
  for (const e of document.querySelectorAll('.slots-row')) e.hidden = layout !== 'slots';
  for (const e of document.querySelectorAll('.stack-row')) e.hidden = layout !== 'stack';
}

async function saveClass() {
  clearErrors('class');
  const name = $('class-name').value.trim();
  if (!name) return showAt('class-name', 'give the class a name');
  const old = classes().find((c) => c.name === name);
  if (old && !$('class-name').disabled) return showAt('class-name', `a class \`${name}\` exists; choose it in the tree to change it`);
  const body = { name };
  if ($('class-parent').value) body.parent = $('class-parent').value;
  let attrs;
  try { attrs = parseAttrs($('class-attrs').value); } catch (e) { return showAt('class-attrs', e.message); }
  if ($('class-movable').value) attrs.movable = $('class-movable').value === 'true';
  if ($('class-grip').value !== '') {
    const n = Number($('class-grip').value);
    if (!(n > 0)) return showAt('class-grip', 'the grip force is a positive number of newtons');
    attrs.grip_force_n = n;
  }
  if ($('class-capacity').value !== '') attrs.capacity = Number($('class-capacity').value);
  if (Object.keys(attrs).length) body.attributes = attrs;
  if (old?.positions) body.positions = old.positions;
  if ($('class-layout').value === 'slots') {
    try { body.slots = parseSlots($('class-slots').value); } catch (e) { return showAt('class-slots', e.message); }
    if (!body.slots.length) return showAt('class-slots', 'give at least one slot, or choose no layout');
  } else if ($('class-layout').value === 'stack') {
    const v = ['x', 'y', 'z'].map((ax) => $(`class-stack-${ax}`).value);
    if (v.some((x) => x === '' || !Number.isFinite(Number(x)))) return showAt('class-stack', 'give the step from one place to the next as x, y, z in mm');
    body.stack_offset_m = v.map(toM);
  }
  const res = await call('PUT', withOperator(worldPath(`/classes/${enc(name)}`)), body);
  if (!res.ok) { refusal('class', res); settled(); return; }
  state.selected = { kind: 'class', name };
  await refresh(res.body);
  settled();
}

async function deleteSelected() {
  const s = state.selected;
  if (!s?.name) return;
  const section = s.kind === 'class' ? 'classes' : 'objects';
  const res = await call('DELETE', withOperator(worldPath(`/${section}/${enc(s.name)}`)));
  if (!res.ok) { refusal(s.kind, res); settled(); return; }
  state.selected = null;
  await refresh(res.body);
  settled();
}

// ----- the object form -----------------------------------------------------------------------

let meshFile = null; // `parts/<file>` of the mesh uploaded for the object in the form

function fillObject(o) {
  $('obj-name').value = o?.name ?? '';
  $('obj-name').disabled = Boolean(o);
  $('obj-class').replaceChildren(...classes().map((c) => el('option', { value: c.name }, c.name)));
  $('obj-class').value = o?.class ?? classes()[classes().length - 1]?.name ?? '';
  $('obj-on').replaceChildren(el('option', { value: '' }, '(the floor: world frame)'),
    ...objects().filter((x) => x.name !== o?.name).map((x) => el('option', { value: x.name }, x.name)));
  const g = o?.geometry ?? { box: { size_m: [0.1, 0.1, 0.1] } };
  meshFile = null;
  $('obj-mesh-status').textContent = '';
  $('obj-mesh-progress').hidden = true;
  $('obj-mesh-file').value = '';
  if (g.box) {
    $('obj-shape').value = 'box';
    ['sx', 'sy', 'sz'].forEach((k, i) => { $(`obj-${k}`).value = toMm(g.box.size_m[i]); });
  } else if (g.cylinder) {
    $('obj-shape').value = 'cylinder';
    $('obj-radius').value = toMm(g.cylinder.radius_m);
    $('obj-height').value = toMm(g.cylinder.height_m);
  } else if (g.mesh) {
    $('obj-shape').value = 'mesh';
    meshFile = g.mesh.file;
    $('obj-mesh-scale').value = g.mesh.scale ?? 1;
    $('obj-mesh-status').textContent = `${g.mesh.file}`;
  }
  const p = o?.placement ?? { type: 'world', position_m: [0.6, 0, 0] };
  $('obj-on').value = p.type === 'part_of' ? p.parent : '';
  const v = p.offset_m ?? p.position_m;
  ['x', 'y', 'z'].forEach((ax, i) => { $(`obj-${ax}`).value = toMm(v[i]); });
  $('obj-yaw').value = p.yaw_deg ?? 0;
  $('obj-fixed').checked = Boolean(o?.fixed);
  $('obj-mass').value = o?.mass_kg ?? 0.3;
  $('obj-attrs').value = attrsText(o?.attributes);
  $('obj-delete').disabled = !o;
  showShapeRows();
}

function showShapeRows() {
  const shape = $('obj-shape').value;
  for (const k of ['box', 'cylinder', 'mesh']) {
    for (const e of document.querySelectorAll(`.shape-${k}`)) e.hidden = shape !== k;
  }
}

/** The height of the top of `name`'s shape above its frame, metres (0 if it has none). */
function topOf(name) {
  const g = modelObject(name)?.geometry;
  if (!g) return 0;
  return g.type === 'box' ? g.size_m[2] : g.height_m;
}

/** Uploads the chosen mesh file (`PUT /api/worlds/{name}/parts/{file}`) with its progress. */
function uploadMesh() {
  const file = $('obj-mesh-file').files[0];
  if (!file) return;
  clearErrors('obj-shape');
  const safe = file.name.toLowerCase().replace(/[^a-z0-9._-]/g, '_');
  const bar = $('obj-mesh-progress');
  const status = $('obj-mesh-status');
  bar.hidden = false;
  bar.value = 0;
  status.textContent = `uploading ${safe}…`;
  meshFile = null;
  const xhr = new XMLHttpRequest();
  xhr.open('PUT', withOperator(worldPath(`/parts/${enc(safe)}`)));
  const token = sessionStorage.getItem('wismo-token');
  if (token) xhr.setRequestHeader('Authorization', `Bearer ${token}`);
  xhr.setRequestHeader('content-type', 'application/octet-stream');
  xhr.upload.onprogress = (e) => {
    if (!e.lengthComputable) return;
    bar.value = e.loaded / e.total;
    status.textContent = `uploading ${safe}: ${num((100 * e.loaded) / e.total, 0)} % of ${num(e.total / 1024, 0)} kB`;
  };
  xhr.onload = () => {
    let body = null;
    try { body = JSON.parse(xhr.responseText); } catch { body = { error: `HTTP ${xhr.status}` }; }
    if (xhr.status === 201) {
      bar.value = 1;
      meshFile = body.file;
      status.textContent = `${body.file}: ${body.triangles} triangles${body.warnings.length ? ` · ${body.warnings.join('; ')}` : ''}`;
      status.dataset.file = body.file;
    } else {
      status.textContent = '';
      bar.hidden = true;
      refusal('obj-shape', { status: xhr.status, body });
    }
    settled();
  };
  xhr.onerror = () => { showAt('obj-shape', 'the upload failed: the server did not answer'); settled(); };
  xhr.send(file);
}

function objectBody() {
  const name = $('obj-name').value.trim();
  if (!name) throw Object.assign(new Error('give the object a name'), { key: 'obj-name' });
  const body = { name, class: $('obj-class').value };
  const shape = $('obj-shape').value;
  const positive = (id, what) => {
    const v = Number($(id).value);
    if (!(v > 0)) throw Object.assign(new Error(`${what} must be a positive number of mm`), { key: 'obj-shape' });
    return v / 1000;
  };
  if (shape === 'box') body.geometry = { box: { size_m: [positive('obj-sx', 'x'), positive('obj-sy', 'y'), positive('obj-sz', 'z')] } };
  if (shape === 'cylinder') body.geometry = { cylinder: { radius_m: positive('obj-radius', 'the radius'), height_m: positive('obj-height', 'the height') } };
  if (shape === 'mesh') {
    if (!meshFile) throw Object.assign(new Error('choose an STL or OBJ file and wait for its upload'), { key: 'obj-shape' });
    const scale = Number($('obj-mesh-scale').value);
    if (!(scale > 0)) throw Object.assign(new Error('the scale must be positive (0.001 for a file in mm)'), { key: 'obj-shape' });
    body.geometry = { mesh: { file: meshFile, scale } };
  }
  const at = ['x', 'y', 'z'].map((ax) => Number($(`obj-${ax}`).value));
  const yaw = Number($('obj-yaw').value);
  if (!at.every(Number.isFinite) || !Number.isFinite(yaw)) throw Object.assign(new Error('x, y, z (mm) and the yaw (°) must be numbers'), { key: 'obj-at' });
  const on = $('obj-on').value;
  body.placement = on
    ? { type: 'part_of', parent: on, offset_m: at.map((v) => v / 1000), yaw_deg: yaw }
    : { type: 'world', position_m: at.map((v) => v / 1000), yaw_deg: yaw };
  if ($('obj-fixed').checked) body.fixed = true;
  const mass = Number($('obj-mass').value);
  if ($('obj-mass').value !== '' && !(mass > 0)) throw Object.assign(new Error('the mass must be a positive number of kg'), { key: 'object-form' });
  if ($('obj-mass').value !== '') body.mass_kg = mass;
  const attrs = (() => {
    try { return parseAttrs($('obj-attrs').value); } catch (e) { throw Object.assign(e, { key: 'obj-attrs' }); }
  })();
  if (Object.keys(attrs).length) body.attributes = attrs;
  const old = objects().find((o) => o.name === name);
  if (old?.positions) body.positions = old.positions;
  if (old?.slots) body.slots = old.slots;
  if (old?.stack_offset_m) body.stack_offset_m = old.stack_offset_m;
  return body;
}

/** Whether objects of `cls` are handled (`movable` along its classes). */
function movableClass(cls) {
  for (let c = classes().find((x) => x.name === cls); c; c = classes().find((x) => x.name === c.parent)) {
    if (c.attributes?.movable !== undefined) return c.attributes.movable === true;
  }
  return false;
}

async function saveObject() {
  clearErrors('obj');
  clearErrors('object');
  let body;
  try { body = objectBody(); } catch (e) { showAt(e.key ?? 'object-form', e.message); settled(); return; }
  const exists = objects().some((o) => o.name === body.name);
  if (exists && !$('obj-name').disabled) { showAt('obj-name', `an object \`${body.name}\` exists; choose it in the tree to change it`); settled(); return; }
  const res = await call('PUT', withOperator(worldPath(`/objects/${enc(body.name)}`)), body);
  if (!res.ok) { refusal('object', res); settled(); return; }
  let doc = res.body;
  // A part that stands on something starts out located there (the symbolic state of a put).
  const parent = body.placement.parent;
  const located = doc.document.initial_state?.[body.name]?.location;
  if (parent && !body.fixed && movableClass(body.class) && located !== parent) {
    const loc = await call('PUT', withOperator(worldPath(`/initial_state/${enc(body.name)}`)), { location: parent });
    if (loc.ok) doc = loc.body;
    else refusal('object-form', loc);
  }
  state.selected = { kind: 'object', name: body.name };
  await refresh(doc);
  settled();
}

// ----- the top view --------------------------------------------------------------------------

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

let drag = null;
let view = null; // {cx, cy, side}

function renderTop() {
  const svg = $('top-view');
  if (drag) return;
  const objs = state.model?.objects ?? [];
  let lo = [-0.4, -0.4];
  let hi = [0.4, 0.4];
  for (const o of objs) {
    const [x, y] = o.pose.position_m;
    const r = o.geometry ? (o.geometry.type === 'box' ? Math.hypot(o.geometry.size_m[0], o.geometry.size_m[1]) / 2 : o.geometry.radius_m) : 0;
    lo = [Math.min(lo[0], x - r), Math.min(lo[1], y - r)];
    hi = [Math.max(hi[0], x + r), Math.max(hi[1], y + r)];
  }
  const side = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1.6) + 0.3;
  view = { cx: (lo[0] + hi[0]) / 2, cy: (lo[1] + hi[1]) / 2, side };
  svg.setAttribute('viewBox', `${view.cx - side / 2} ${-view.cy - side / 2} ${side} ${side}`);
  const layer = [];
  // A 100 mm grid and the world axes.
  const g0 = Math.floor((view.cx - side / 2) * 10) / 10;
  for (let v = g0; v < view.cx + side / 2; v += 0.1) layer.push(svgEl('line', { class: 'grid-line', x1: v, x2: v, y1: -view.cy - side / 2, y2: -view.cy + side / 2 }));
  const h0 = Math.floor((view.cy - side / 2) * 10) / 10;
  for (let v = h0; v < view.cy + side / 2; v += 0.1) layer.push(svgEl('line', { class: 'grid-line', y1: -v, y2: -v, x1: view.cx - side / 2, x2: view.cx + side / 2 }));
  layer.push(svgEl('line', { class: 'axis', x1: 0, y1: 0, x2: 0.2, y2: 0 }), svgEl('line', { class: 'axis', x1: 0, y1: 0, x2: 0, y2: -0.2 }));
  layer.push(svgEl('circle', { class: 'base', cx: 0, cy: 0, r: 0.12 }), svgEl('text', { class: 'label', x: 0.13, y: 0.05 }, 'arm base'));
  // Bigger footprints first: a part on a table is drawn over it.
  const area = (o) => (o.geometry?.type === 'box' ? o.geometry.size_m[0] * o.geometry.size_m[1] : Math.PI * (o.geometry?.radius_m ?? 0) ** 2);
  for (const o of [...objs].sort((a, b) => area(b) - area(a))) {
    if (!o.geometry) continue;
    const [x, y] = o.pose.position_m;
    const yaw = o.pose.rpy_deg[2];
    const selected = state.selected?.kind === 'object' && state.selected.name === o.name;
    const cls = `footprint${o.fixed ? '' : ' movable'}${selected ? ' selected' : ''}`;
    const g = svgEl('g', { transform: `translate(${x} ${-y}) rotate(${-yaw})`, 'data-object': o.name, 'data-x': x, 'data-y': y });
    const shape = o.geometry.type === 'box'
      ? svgEl('rect', { class: cls, x: -o.geometry.size_m[0] / 2, y: -o.geometry.size_m[1] / 2, width: o.geometry.size_m[0], height: o.geometry.size_m[1] })
      : svgEl('circle', { class: cls, cx: 0, cy: 0, r: o.geometry.radius_m });
    g.append(shape);
    shape.addEventListener('pointerdown', (ev) => startDrag(ev, o, g));
    layer.push(g);
    layer.push(svgEl('text', { class: 'label', x: x + 0.015, y: -y - 0.015 }, o.name));
  }
  const tcp = svgEl('circle', { class: 'tcp', r: 0.012, cx: -99, cy: -99, id: 'top-tcp' });
  layer.push(tcp);
  svg.replaceChildren(...layer);
  drawTcp();
}

function drawTcp() {
  const t = state.arm?.tool;
  const dot = $('top-tcp');
  if (!dot || !t) return;
  dot.setAttribute('cx', t.x_mm / 1000);
  dot.setAttribute('cy', -t.y_mm / 1000);
}

function worldPoint(ev) {
  const svg = $('top-view');
  const pt = svg.createSVGPoint();
  pt.x = ev.clientX;
  pt.y = ev.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  return [p.x, -p.y];
}

/** World x, y (m) as the object's placement x, y (mm) relative to what it stands on. */
function placementXY(name, [x, y]) {
  const o = objects().find((v) => v.name === name);
  const parent = o?.placement?.type === 'part_of' ? modelObject(o.placement.parent) : null;
  if (!parent) return [x * 1000, y * 1000];
  const [px, py] = parent.pose.position_m;
  const a = (-parent.pose.rpy_deg[2] * Math.PI) / 180;
  const dx = x - px;
  const dy = y - py;
  return [(Math.cos(a) * dx - Math.sin(a) * dy) * 1000, (Math.sin(a) * dx + Math.cos(a) * dy) * 1000];
}

function startDrag(ev, o, g) {
  if (ev.button !== 0) return;
  ev.preventDefault();
  if (state.selected?.kind !== 'object' || state.selected.name !== o.name) select('object', o.name);
  const svg = $('top-view');
  svg.setPointerCapture(ev.pointerId);
  const start = worldPoint(ev);
  const node = svg.querySelector(`g[data-object="${CSS.escape(o.name)}"]`) ?? g;
  drag = { name: o.name, start, from: o.pose.position_m.slice(0, 2), yaw: o.pose.rpy_deg[2], node, moved: false };
}

function moveDrag(ev) {
  if (!drag) return;
  const p = worldPoint(ev);
  const at = [drag.from[0] + p[0] - drag.start[0], drag.from[1] + p[1] - drag.start[1]];
  drag.at = at;
  drag.moved = true;
  drag.node.setAttribute('transform', `translate(${at[0]} ${-at[1]}) rotate(${-drag.yaw})`);
  const [fx, fy] = placementXY(drag.name, at);
  $('obj-x').value = Math.round(fx);
  $('obj-y').value = Math.round(fy);
}

async function endDrag() {
  if (!drag) return;
  const d = drag;
  drag = null;
  if (!d.moved) { renderTop(); return; }
  await saveObject();
}

// ----- jog and capture -----------------------------------------------------------------------

function renderArm() {
  const a = state.arm;
  const on = Boolean(a);
  for (const b of document.querySelectorAll('#jog-panel button')) b.disabled = !on;
  if (!a) {
    $('pose').textContent = '';
    $('joints').replaceChildren();
    return;
  }
  $('jog-error').textContent = '';
  $('arm-note').textContent = a.note ?? '';
  const t = a.tool;
  $('pose').replaceChildren(
    'tool ',
    el('span', { id: 'pose-x' }, `x ${num(t.x_mm, 1)}`), ' ',
    el('span', { id: 'pose-y' }, `y ${num(t.y_mm, 1)}`), ' ',
    el('span', { id: 'pose-z' }, `z ${num(t.z_mm, 1)}`), ' mm · ',
    el('span', { id: 'pose-yaw' }, `yaw ${num(t.yaw_deg, 1)}°`),
    ` · ${a.hand_down ? 'hand down' : 'hand not down'} · jaws `,
    el('span', { id: 'jaws' }, `${num(a.gripper_width_mm, 1)} mm`), ' apart');
  Object.assign($('pose').dataset, { x: t.x_mm, y: t.y_mm, z: t.z_mm, yaw: t.yaw_deg, jaws: a.gripper_width_mm });
  $('joints').replaceChildren(...a.joint_names.map((n, i) => el('tr', { 'data-joint': i },
    el('td', { class: 'mono' }, n),
    el('td', { class: 'mono' }, `${num(a.joints_deg[i], 1)}°`),
    el('td', { class: 'mono dim' }, `[${num(a.limits_deg[i][0], 0)}°, ${num(a.limits_deg[i][1], 0)}°]`),
    el('td', {}, el('button', { 'data-dir': '-1', onclick: () => jogJoint(i, -1) }, '−'),
      el('button', { 'data-dir': '1', onclick: () => jogJoint(i, 1) }, '+')))));
  drawTcp();
}

const CAUSES = { limits: 'a joint limit', ik: 'out of reach', contact: 'a collision' };

async function jog(body) {
  if (!state.arm) return;
  const res = await call('POST', withOperator(worldPath('/jog')), body);
  if (res.ok) {
    state.arm = res.body;
    renderArm();
  } else {
    const b = res.body ?? {};
    const why = b.cause ? ` (${CAUSES[b.cause] ?? b.cause})` : '';
    const who = b.controller ? ` — ${b.controller} controls this world's editing; take control first` : '';
    $('jog-error').textContent = `${b.error ?? `HTTP ${res.status}`}${why}${who}`;
    $('jog-error').dataset.cause = b.cause ?? '';
  }
  settled();
}

const stepMm = (times = 1) => (Number($('step-mm').value) || 10) * times;
const stepDeg = (times = 1) => (Number($('step-deg').value) || 5) * times;

function jogJoint(i, dir, times = 1) {
  return jog({ joint: i, step_deg: dir * stepDeg(times) });
}

function jogTool(axis, dir, times = 1) {
  const tool = axis === 'yaw' ? { dyaw_deg: dir * stepDeg(times) } : { [`d${axis}_mm`]: dir * stepMm(times) };
  return jog({ tool, frame: $('jog-frame').value || 'world' });
}

function renderTake() {
  const frames = $('jog-frame');
  const keep = frames.value;
  frames.replaceChildren(el('option', { value: 'world' }, 'the world'),
    ...objects().map((o) => el('option', { value: o.name }, o.name)));
  frames.value = [...frames.options].some((o) => o.value === keep) ? keep : 'world';
  const owner = $('take-owner');
  const was = owner.value;
  owner.replaceChildren(
    el('optgroup', { label: 'objects' }, ...objects().map((o) => el('option', { value: `object:${o.name}` }, o.name))),
    el('optgroup', { label: 'classes' }, ...classes().map((c) => el('option', { value: `class:${c.name}` }, `${c.name} (every one)`))));
  if ([...owner.options].some((o) => o.value === was)) owner.value = was;
  renderTakeRelative();
}

/** The objects of `cls` or of a subclass. */
function objectsOf(cls) {
  const isA = (c) => c === cls || (() => { const k = classes().find((x) => x.name === c); return k?.parent ? isA(k.parent) : false; })();
  return objects().filter((o) => isA(o.class));
}

function renderTakeRelative() {
  const [kind, name] = $('take-owner').value.split(':');
  const row = $('take-relative-row');
  row.hidden = kind !== 'class' || $('take-frame').value !== 'object';
  const rel = $('take-relative');
  const keep = rel.value;
  rel.replaceChildren(...(kind === 'class' ? objectsOf(name) : []).map((o) => el('option', { value: o.name }, o.name)));
  if ([...rel.options].some((o) => o.value === keep)) rel.value = keep;
}

async function take() {
  clearErrors('take');
  const position = $('take-position').value.trim();
  if (!position) { showAt('take', 'name the position (pre, grip, place, …)'); settled(); return; }
  const [kind, name] = $('take-owner').value.split(':');
  if (!name) { showAt('take', 'choose the object or class the position belongs to'); settled(); return; }
  const body = { position, [kind]: name, frame: $('take-frame').value };
  if (kind === 'class' && body.frame === 'object') {
    if (!$('take-relative').value) { showAt('take', `no object of class \`${name}\` to take the offset from`); settled(); return; }
    body.relative_to = $('take-relative').value;
  }
  const res = await call('POST', withOperator(worldPath('/capture')), body);
  if (!res.ok) { refusal('take', res); settled(); return; }
  await refresh(res.body);
  settled();
}

function onKey(ev) {
  const t = ev.target;
  if (t instanceof HTMLInputElement || t instanceof HTMLTextAreaElement || t instanceof HTMLSelectElement) return;
  const times = ev.shiftKey ? 10 : 1;
  const keys = {
    ArrowLeft: ['x', -1], ArrowRight: ['x', 1], ArrowUp: ['y', 1], ArrowDown: ['y', -1],
    PageUp: ['z', 1], PageDown: ['z', -1], '[': ['yaw', -1], ']': ['yaw', 1],
  };
  const k = keys[ev.key];
  if (!k || !state.arm) return;
  ev.preventDefault();
  jogTool(k[0], k[1], times);
}

// ----- the initial state ---------------------------------------------------------------------

function renderFacts() {
  const st = state.doc.document.initial_state ?? {};
  $('initial-state').replaceChildren(...Object.entries(st).flatMap(([subject, attrs]) =>
    Object.entries(attrs).map(([a, v]) => el('li', { 'data-fact': `${subject}.${a}` }, `${subject}.${a} = ${shownValue(v)}`))));
}

async function setFact() {
  clearErrors('fact');
  const subject = $('fact-subject').value.trim();
  const attr = $('fact-attribute').value.trim();
  const raw = $('fact-value').value.trim();
  if (!subject || !attr || !raw) { showAt('fact', 'give a subject, an attribute and a value'); settled(); return; }
  const v = raw === 'true' ? true : raw === 'false' ? false : Number.isFinite(Number(raw)) ? Number(raw) : raw;
  const attrs = { ...(state.doc.document.initial_state?.[subject] ?? {}), [attr]: v };
  const res = await call('PUT', withOperator(worldPath(`/initial_state/${enc(subject)}`)), attrs);
  if (!res.ok) { refusal('fact', res); settled(); return; }
  await refresh(res.body);
  settled();
}

// ----- the plan editor -----------------------------------------------------------------------

const planText = () => state.plan.map((l) => `${l.operator}, ${l.gripped}, ${l.target}`).join('\n');

function renderPlan() {
  const pick = $('plan-pick');
  const keep = pick.value;
  pick.replaceChildren(el('option', { value: '' }, '(a new plan)'),
    ...(state.doc?.document?.plans ?? []).map((p) => el('option', { value: p.name }, `${p.name} (${p.operations.length})`)));
  pick.value = [...pick.options].some((o) => o.value === keep) ? keep : '';
  const ops = state.operators.map((o) => o.name);
  const objs = objects().map((o) => o.name);
  const selectOf = (values, current, onchange, cls) => {
    const s = el('select', { class: cls }, ...values.map((v) => el('option', { value: v }, v)));
    if (current && !values.includes(current)) s.prepend(el('option', { value: current }, `${current} (unknown)`));
    s.value = current;
    s.onchange = () => { onchange(s.value); checkPlan(); };
    return s;
  };
  $('plan-lines').replaceChildren(...state.plan.map((line, i) => el('li', { 'data-line': i + 1 },
    selectOf(ops, line.operator, (v) => { line.operator = v; }, 'p-operator'), ' ',
    selectOf(objs, line.gripped, (v) => { line.gripped = v; }, 'p-gripped'), ' → ',
    selectOf(objs, line.target, (v) => { line.target = v; }, 'p-target'), ' ',
    el('button', { class: 'p-remove', title: 'remove the line', onclick: () => { state.plan.splice(i, 1); renderPlan(); checkPlan(); } }, '×'),
    el('span', { class: 'verdict' }))));
}

let checking = 0;

/** Checks the plan as it stands (`POST /api/plans/check`) and shows each line's verdict. */
async function checkPlan() {
  const verdict = $('plan-verdict');
  if (!state.name) return;
  if (!state.plan.length) {
    verdict.textContent = 'no lines yet';
    verdict.className = 'small';
    verdict.dataset.ok = 'false';
    return;
  }
  const mine = ++checking;
  const res = await call('POST', '/api/plans/check', { world: state.name, text: planText() });
  if (mine !== checking) return;
  if (!res.ok) {
    verdict.textContent = `the plan cannot be checked: ${res.body?.error ?? res.status}`;
    verdict.className = 'small bad';
    verdict.dataset.ok = 'false';
    return;
  }
  const items = [...$('plan-lines').children];
  for (const l of res.body.lines) {
    const box = items[l.line - 1]?.querySelector('.verdict');
    if (!box) continue;
    box.textContent = l.problems.length ? l.problems.join('; ') : '✓';
    box.className = `verdict ${l.problems.length ? 'bad' : 'ok'}`;
  }
  verdict.textContent = res.body.ok ? `✓ a session would run it (${res.body.operations} operations)` : res.body.problems.join('; ') || 'fix the lines marked';
  verdict.className = `small ${res.body.ok ? 'ok' : 'bad'}`;
  verdict.dataset.ok = String(res.body.ok);
  verdict.dataset.checked = planText();
}

function addLine() {
  const objs = objects();
  const movable = objs.filter((o) => !o.fixed);
  const used = new Set(state.plan.map((l) => l.gripped));
  const gripped = movable.find((o) => !used.has(o.name)) ?? movable[0] ?? objs[0];
  const last = state.plan[state.plan.length - 1];
  state.plan.push({
    operator: last?.operator ?? (state.operators.some((o) => o.name === 'put') ? 'put' : state.operators[0]?.name ?? ''),
    gripped: gripped?.name ?? '',
    target: last?.target ?? objs.find((o) => o.fixed)?.name ?? '',
  });
  renderPlan();
  checkPlan();
}

function loadPlan(name) {
  const p = (state.doc?.document?.plans ?? []).find((x) => x.name === name);
  if (!p) return;
  state.plan = p.operations.map((o) => ({ ...o }));
  $('plan-name').value = p.name;
  $('plan-description').value = p.description ?? '';
  renderPlan();
  $('plan-pick').value = name;
  checkPlan();
}

async function savePlan() {
  clearErrors('plan');
  const name = $('plan-name').value.trim();
  if (!name) { showAt('plan', 'give the plan a name'); settled(); return; }
  if (!state.plan.length) { showAt('plan', 'add at least one line'); settled(); return; }
  const body = { operations: state.plan.map((l) => ({ ...l })) };
  if ($('plan-description').value.trim()) body.description = $('plan-description').value.trim();
  const res = await call('PUT', withOperator(worldPath(`/plans/${enc(name)}`)), body);
  if (!res.ok) { refusal('plan', res); settled(); return; }
  await refresh(res.body);
  $('plan-pick').value = name;
  settled();
}

// ----- history and undo ----------------------------------------------------------------------

function renderHistory(changes) {
  const when = (s) => new Date(s * 1000).toISOString().slice(11, 19);
  $('history').replaceChildren(...[...changes].reverse().map((c) => el('li', { class: c.undoable ? 'undoable' : '', 'data-seq': c.seq },
    `#${c.seq} ${when(c.unix_time_s)} ${c.change}`)));
  $('undo').disabled = !changes.some((c) => c.undoable);
}

async function undo() {
  const res = await call('POST', withOperator(worldPath('/undo')));
  if (!res.ok) { $('world-error').textContent = res.body?.error ?? `HTTP ${res.status}`; settled(); return; }
  await refresh(res.body);
  settled();
}

// ----- worlds: create, control ---------------------------------------------------------------

async function createWorld() {
  clearErrors('new');
  const name = $('new-name').value.trim();
  const kind = $('new-kind').value;
  const body = { name };
  if (kind === 'robot') body.robot = $('new-robot').value;
  if (kind === 'copy') body.from = $('new-copy').value;
  if (kind === 'document') {
    const file = $('new-document').files[0];
    if (!file) { showAt('new', 'choose a world.json file'); settled(); return; }
    try { body.document = JSON.parse(await file.text()); } catch (e) { showAt('new', `the file is not JSON: ${e.message}`); settled(); return; }
  }
  const res = await call('POST', '/api/worlds', body);
  if (!res.ok) { refusal('new', res); settled(); return; }
  await loadWorlds();
  await openWorld(name);
  // A new empty cell starts as every cell does: the arm at home, the gripper closed and empty.
  if (kind === 'robot') {
    const st = await call('PUT', withOperator(worldPath('/initial_state')),
      { robot: { at: 'home' }, gripper: { state: 'closed', holding: 'none' } });
    if (st.ok) await refresh(st.body);
    else refusal('new', st);
  }
  settled();
}

async function control(what) {
  const res = await call('POST', withOperator(worldPath(`/${what}`)));
  if (!res.ok) { $('world-error').textContent = `${res.body?.error ?? res.status}${res.body?.controller ? ` (controlled by ${res.body.controller})` : ''}`; settled(); return; }
  $('world-error').textContent = '';
  await refresh(res.body);
  settled();
}

// ----- set-up --------------------------------------------------------------------------------

async function setupViewer() {
  const note = $('viewer-note');
  const wanted = new URLSearchParams(location.search).get('viewer') !== 'off';
  const res = await call('GET', '/api/viz');
  if (res.ok && res.body.viewer_url && wanted) {
    // Through the workbench itself, as on the workbench page: the viewer's page refuses every
    // request to another origin, the gRPC server's own port included.
    $('viewer').src = liveViewerSrc();
    note.textContent = `Rerun ${res.body.rerun_version} · live through this workbench`;
  } else {
    note.textContent = wanted ? 'This server runs without a live stream.' : 'viewer off';
  }
}

async function main() {
  try {
    const query = new URLSearchParams(location.search);
    if (query.get('operator')) $('operator').value = query.get('operator');
    await loadWorlds();
    const ops = await call('GET', '/api/operators');
    state.operators = ops.ok ? ops.body : [];
    $('open-world').onclick = () => openWorld($('world-pick').value);
    $('new-kind').onchange = () => {
      $('new-robot').hidden = $('new-kind').value !== 'robot';
      $('new-copy').hidden = $('new-kind').value !== 'copy';
      $('new-document').hidden = $('new-kind').value !== 'document';
    };
    $('create-world').onclick = createWorld;
    $('take-control').onclick = () => control('control');
    $('release-control').onclick = () => control('release');
    $('new-class').onclick = () => select('class', null);
    $('new-object').onclick = () => select('object', null);
    $('class-layout').onchange = showLayoutRows;
    $('class-save').onclick = saveClass;
    $('class-delete').onclick = deleteSelected;
    $('obj-shape').onchange = showShapeRows;
    $('obj-mesh-file').onchange = uploadMesh;
    $('obj-on').onchange = () => {
      // Standing on something: at its top, in its frame.
      $('obj-z').value = toMm(topOf($('obj-on').value));
    };
    $('obj-save').onclick = saveObject;
    $('obj-delete').onclick = deleteSelected;
    const svg = $('top-view');
    svg.addEventListener('pointermove', moveDrag);
    svg.addEventListener('pointerup', endDrag);
    for (const b of document.querySelectorAll('.tool-jog button')) {
      b.onclick = (ev) => jogTool(b.dataset.tool, Number(b.dataset.dir), ev.shiftKey ? 10 : 1);
    }
    $('jog-home').onclick = () => jog({ home: true });
    $('jaws-open').onclick = () => jog({ gripper: 'open' });
    $('jaws-close').onclick = () => jog({ gripper: 'close' });
    $('take-owner').onchange = renderTakeRelative;
    $('take-frame').onchange = renderTakeRelative;
    $('take').onclick = take;
    $('fact-set').onclick = setFact;
    $('plan-add').onclick = addLine;
    $('plan-save').onclick = savePlan;
    $('plan-pick').onchange = () => {
      if ($('plan-pick').value) loadPlan($('plan-pick').value);
      else { state.plan = []; renderPlan(); checkPlan(); }
    };
    $('undo').onclick = undo;
    document.addEventListener('keydown', onKey);
    await setupViewer();
    const start = query.get('world') ?? state.worlds.worlds.find((w) => w.writable)?.name ?? state.worlds.default;
    await openWorld(start);
    document.body.dataset.ready = 'true';
  } catch (err) {
    $('status').textContent = String(err.message ?? err);
    $('status').classList.add('error');
    document.body.dataset.ready = 'error';
  }
}

main();
