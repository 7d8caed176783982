// The teach-in page: starts an instruction session (`POST /api/teach`), drives it through the
// REST commands, answers questions with parameters relative to the operation's objects, reviews
// the proposed rules and shows the substrategy graph. A WebSocket (`/api/teach/{id}/events`)
// keeps the page current; `teach.html?session=N` (or "Open") watches a session someone else
// drives, and "Take control" takes it over once they release it. The Rerun viewer is embedded
// beside.

const $ = (id) => document.getElementById(id);
let doc = null; // the session's latest snapshot
let socket = null;
let corrections = 0;

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

function showError(msg) { $('error').textContent = msg ?? ''; }

async function post(path, body, type = 'application/json') {
  const res = await fetch(path, {
    method: 'POST',
    headers: { 'content-type': type },
    body: type === 'application/json' ? JSON.stringify(body) : body,
  });
  const json = await res.json().catch(() => ({ error: `HTTP ${res.status}` }));
  if (!res.ok) {
    let msg = json.error ?? `HTTP ${res.status}`;
    showError(msg);
    if (json.conflicts) renderFindings(json.conflicts);
    return null;
  }
  showError('');
  return json;
}

const operator = () => $('operator').value.trim();

async function command(name, extra = {}) {
  if (!doc) return null;
  const out = await post(`/api/teach/${doc.session}/${name}`, { operator: operator(), ...extra });
  if (out && out.kind === 'snapshot') render(out);
  return out;
}

function connect(id) {
  if (socket) socket.close();
  const proto = location.protocol === 'https:' ? 'wss' : 'ws';
  socket = new WebSocket(`${proto}://${location.host}/api/teach/${id}/events`);
  socket.onmessage = (m) => {
    const d = JSON.parse(m.data);
    if (d.kind === 'snapshot' && d.session === doc?.session) render(d);
  };
}

function fillTable(table, rows) {
  table.replaceChildren(...rows.map(([k, v]) =>
    el('tr', { 'data-key': k }, el('td', { text: k }), el('td', { text: String(v) }))));
}

function render(d) {
  // Snapshots come over HTTP and WebSocket in any order; keep the newest.
  if (doc && doc.session === d.session && d.version < doc.version) return;
  const fresh = !doc || doc.session !== d.session || doc.state !== d.state ||
    JSON.stringify(doc.question?.op) !== JSON.stringify(d.question?.op) ||
    doc.version !== d.version;
  doc = d;
  const status = $('status');
  status.dataset.state = d.state;
  status.dataset.questions = d.questions;
  status.dataset.session = d.session;
  status.dataset.driving = d.driving;
  status.dataset.version = `${d.session}/${d.version}`;
  status.textContent = `session ${d.session} · ${d.state}` +
    (d.state === 'paused' && d.driving === 'run' ? ' (running on)' : '') +
    ` · controlled by ${d.controller ?? 'nobody'} · questions ${d.questions}`;
  $('session-name').textContent = `${d.name} · log ${d.log_path}`;
  const cur = d.current_operation;
  $('summary').textContent = (cur ? `operation ${d.operation_index + 1}/${d.plan.length}: ` +
    `${cur.operator}, ${cur.gripped}, ${cur.target}` : 'plan done') +
    ` · answers ${d.answers.total}` + (d.reason ? ` · ${d.reason}` : '');
  fillTable($('state'), Object.entries(d.symbolic_state));
  fillTable($('batch'), d.batch ? Object.entries(d.batch).map(([k, v]) =>
    [k, typeof v === 'object' && v !== null ? JSON.stringify(v) : v]) : []);
  renderWhy(d);
  const mine = d.controller === operator();
  for (const b of ['step', 'run', 'pause', 'abort', 'release']) $(b).disabled = !mine;
  $('control').disabled = mine;
  $('undo').disabled = !mine || !['asking', 'confirming'].includes(d.state);
  $('question').hidden = d.state !== 'asking';
  $('outcome').hidden = d.state !== 'confirming';
  $('review').hidden = d.state !== 'reviewing';
  if (!fresh) return;
  if (d.state === 'asking') renderQuestion(d.question);
  if (d.state === 'confirming') renderOutcome(d.outcome);
  if (d.state === 'reviewing') renderProposal(d.proposal);
}

// The "why" of each action, in the order executed: the action rule that selected it with its
// bindings and the facts it matched, or the operator who taught it; then the outcome.
function renderWhy(d) {
  const items = [];
  const lastFiring = {};
  let current = null;
  for (const e of d.events) {
    if (e.kind === 'rule_fired') lastFiring[e.rule] = e;
    if (e.kind === 'action_selected') {
      const taught = e.rule === 'instruction', undo = e.rule === 'undo';
      const li = el('li', { class: taught ? 'taught' : undo ? 'undo' : 'auto' });
      li.append(el('b', { text: e.action.action }), ` ${JSON.stringify(e.action).slice(0, 120)} — `);
      if (taught) li.append(`taught by the operator`);
      else if (undo) li.append('undo (back to the previous tool pose)');
      else li.append('rule ', el('code', { text: e.rule }));
      const f = !taught && !undo ? lastFiring[e.rule] : null;
      if (f) {
        li.append(el('div', { class: 'dim', text: 'bindings: ' + f.bindings.map(([k, v]) => `${k}=${v}`).join(', ') }));
        li.append(el('div', { class: 'dim', text: 'because: ' + f.matched.map((m) => m.fact ?? `(${m.condition})`).join('; ') }));
      }
      items.push(li);
      current = li;
    }
    if (e.kind === 'action_executed' && current) {
      current.append(el('div', { class: 'outcome', text: `→ ${e.state}` }));
      current = null;
    }
  }
  $('why').replaceChildren(...items);
}

function optionLabel(o) { return o.text === o.resolved ? o.text : `${o.text} = ${o.resolved}`; }

function renderQuestion(q) {
  $('q-op').textContent = `operation ${q.operation + 1}: ${q.op.operator}, ${q.op.gripped}, ${q.op.target}`;
  $('q-why').replaceChildren(...q.why.map((w) => el('li', { text: w })));
  const sel = $('action');
  sel.replaceChildren(...q.offers.map((o) => el('option', { value: o.action, text: o.action })));
  sel.onchange = () => renderParams(q.offers.find((o) => o.action === sel.value));
  renderParams(q.offers[0]);
}

function renderParams(offer) {
  $('q-summary').textContent = offer.summary;
  const box = $('params');
  box.replaceChildren();
  for (const p of offer.params) {
    const row = el('div', { class: 'param', 'data-param': p.name });
    const sel = el('select', { name: p.name });
    if (!p.required) sel.append(el('option', { value: '', text: '(none)' }));
    p.options.forEach((o, i) => sel.append(el('option', { value: String(i), text: optionLabel(o) })));
    if (p.number_allowed) sel.append(el('option', { value: 'number', text: 'number…' }));
    row.append(el('label', { text: `${p.name}${p.required ? '' : ' (optional)'} ` }), sel);
    if (p.number_allowed) row.append(el('input', { class: 'number', type: 'number', step: 'any', size: 6 }));
    if (p.offset_allowed) {
      row.append(' offset m ');
      for (const axis of ['x', 'y', 'z']) {
        row.append(el('input', { class: `offset-${axis}`, type: 'number', step: '0.005', value: '0', size: 5, title: `${axis} in the object's frame` }));
      }
    }
    box.append(row);
  }
}

function chosenParams(offer) {
  const params = [];
  for (const p of offer.params) {
    const row = $('params').querySelector(`[data-param="${p.name}"]`);
    const v = row.querySelector('select').value;
    if (v === '') continue;
    let value;
    if (v === 'number') value = { number: Number(row.querySelector('input.number').value) };
    else value = structuredClone(p.options[Number(v)].value);
    if (value.position && p.offset_allowed) {
      value.position.offset_m = ['x', 'y', 'z'].map((a) => Number(row.querySelector(`.offset-${a}`).value) || 0);
    }
    params.push({ name: p.name, value });
  }
  return params;
}

function renderOutcome(o) {
  const params = o.chosen.params.map((p) => `${p.name} = ${p.text}`).join(', ');
  $('o-action').textContent = `${o.chosen.action}(${params}) → ${o.batch.state}` +
    (o.batch.detail ? ` (${o.batch.detail})` : '');
  $('o-class').replaceChildren(...(o.classification.length ? o.classification.map((f) =>
    el('li', { text: `${f.subject}.${f.attribute} = ${f.value}` })) : [el('li', { class: 'dim', text: 'no state change' })]));
  $('corrections').replaceChildren();
  corrections = 0;
}

function addCorrection() {
  corrections += 1;
  const row = el('div', { class: 'correction' },
    el('input', { class: 'c-subject', placeholder: 'subject', size: 10 }), '.',
    el('input', { class: 'c-attribute', placeholder: 'attribute', size: 10 }), ' = ',
    el('input', { class: 'c-value', placeholder: 'value', size: 14 }));
  $('corrections').append(row);
}

// Conflicts first: they block acceptance. Each finding shows both rules.
const FINDING_ORDER = ['conflict', 'possible_conflict', 'subsumes', 'mergeable', 'subsumed', 'redundant'];

function renderFindings(findings) {
  const box = $('findings');
  const rank = (f) => { const i = FINDING_ORDER.indexOf(f.kind); return i < 0 ? FINDING_ORDER.length : i; };
  const sorted = [...findings].sort((a, b) => rank(a) - rank(b));
  box.replaceChildren(...sorted.map((f) => {
    const d = el('div', { class: `finding ${f.kind}`, 'data-kind': f.kind });
    d.append(el('b', { text: `${f.kind.replace('_', ' ')}: ` }),
      `new ${f.new_rule} vs ${f.existing_learned ? 'learned' : 'hand-written or new'} ${f.existing_rule}`);
    d.append(el('div', { class: 'dim', text: 'new rule' }), el('pre', { class: 'new-rule', text: f.new_text }),
      el('div', { class: 'dim', text: `existing rule ${f.existing_rule}` }), el('pre', { class: 'existing-rule', text: f.existing_text }));
    return d;
  }));
  if (!findings.length) box.append(el('div', { class: 'dim', text: 'no conflicts, redundancies or merges found' }));
}

function renderProposal(p, keepLevels = false) {
  if (!keepLevels) {
    for (const [role, id] of [['gripped', 'level-g'], ['target', 'level-t']]) {
      $(id).replaceChildren(...p.class_options[role].map((c) => el('option', { value: c, text: c })));
      $(id).value = p.level[role];
    }
  }
  renderFindings(p.findings);
  $('rules-text').textContent = p.text;
  $('dot').textContent = p.graph.dot;
  renderGraph(p.graph);
}

// The substrategy: situations as boxes top to bottom, actions as labelled arrows.
function renderGraph(g) {
  const ns = 'http://www.w3.org/2000/svg';
  const rowH = 70, w = 620;
  const idx = Object.fromEntries(g.nodes.map((n, i) => [n.id, i]));
  const svg = document.createElementNS(ns, 'svg');
  svg.setAttribute('width', w);
  svg.setAttribute('height', g.nodes.length * rowH + 10);
  const add = (tag, attrs, text) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    svg.append(e);
    return e;
  };
  g.nodes.forEach((n, i) => {
    const y = i * rowH + 5;
    add('rect', { x: 5, y, width: 260, height: 40, rx: 4, 'data-node': n.id });
    const lines = n.label.split('\n');
    add('text', { x: 10, y: y + 13 }, `${n.id}: ${lines[0] ?? ''}`);
    if (lines.length > 1) add('text', { x: 10, y: y + 27 }, lines.slice(1).join('; ').slice(0, 40));
  });
  g.edges.forEach((e, k) => {
    const a = idx[e.from], b = idx[e.to];
    if (a === undefined || b === undefined) return;
    const x = 270 + (k % 3) * 6;
    add('line', { x1: 265, y1: a * rowH + 25, x2: x, y2: b * rowH + 25, 'data-edge': `${e.from}-${e.to}` });
    add('text', { x: x + 6, y: (a + b) / 2 * rowH + 28 }, e.label.split('\n')[0].slice(0, 55));
  });
  $('graph').replaceChildren(svg);
}

// Resumes an interrupted session (a log without an end) by its name; the operator takes control.
async function resume(name) {
  const d = await post('/api/teach', { resume: name, operator: operator() });
  if (!d) return;
  doc = null;
  render(d);
  connect(d.session);
}

// Watches (and, after "Take control", drives) an existing session; a session name (not a
// number) is an interrupted session to resume.
async function open(id) {
  if (!/^\d+$/.test(id)) return resume(id);
  const res = await fetch(`/api/teach/${encodeURIComponent(id)}`);
  const d = await res.json().catch(() => ({ error: `HTTP ${res.status}` }));
  if (!res.ok) { showError(d.error ?? `HTTP ${res.status}`); return; }
  showError('');
  doc = null;
  render(d);
  connect(d.session);
}

async function start() {
  const text = $('plan').value;
  const d = await post(`/api/teach?operator=${encodeURIComponent(operator())}`, text, 'text/plain');
  if (!d) return;
  doc = null;
  render(d);
  connect(d.session);
}

async function init() {
  $('create').onclick = start;
  $('open').onclick = () => open($('open-id').value.trim());
  // Whose buttons are enabled depends on who is at the keyboard.
  $('operator').oninput = () => { if (doc) render(doc); };
  for (const c of ['control', 'release', 'step', 'run', 'pause', 'abort', 'undo', 'reject']) {
    $(c).onclick = () => command(c);
  }
  $('execute').onclick = () => {
    const offer = doc.question.offers.find((o) => o.action === $('action').value);
    command('choose', { action: offer.action, params: chosenParams(offer) });
  };
  $('add-correction').onclick = addCorrection;
  $('confirm').onclick = () => {
    const list = [...$('corrections').querySelectorAll('.correction')].map((r) => ({
      subject: r.querySelector('.c-subject').value.trim(),
      attribute: r.querySelector('.c-attribute').value.trim(),
      value: r.querySelector('.c-value').value.trim(),
    })).filter((c) => c.subject && c.attribute && c.value);
    command('confirm', { corrections: list });
  };
  const levels = () => ({ gripped_class: $('level-g').value, target_class: $('level-t').value });
  const preview = async () => {
    const p = await command('preview', levels());
    if (p && p.rules) renderProposal(p, true);
  };
  $('level-g').onchange = preview;
  $('level-t').onchange = preview;
  $('accept').onclick = () => command('accept', { ...levels(), merge: $('merge').checked, replace_learned: $('replace').checked });

  try {
    const [world, viz] = await Promise.all([
      fetch('/api/world').then((r) => r.json()), fetch('/api/viz').then((r) => r.json()),
    ]);
    const pick = $('plan-pick');
    pick.append(el('option', { value: '', text: '(type a plan)' }));
    for (const p of world.plans ?? []) pick.append(el('option', { value: p.name, text: p.name }));
    pick.onchange = () => {
      const p = (world.plans ?? []).find((x) => x.name === pick.value);
      if (p) $('plan').value = p.operations.map((o) => o.join(', ')).join('\n');
    };
    // `?viewer=off` leaves the viewer out (a second screen, a slow machine).
    const viewer = new URLSearchParams(location.search).get('viewer') !== 'off';
    if (viz.viewer_url && viewer) {
      $('viewer').src = viz.viewer_url;
      $('viewer-note').textContent = `Rerun ${viz.rerun_version} · live ${viz.grpc_url}`;
    } else {
      $('viewer-note').textContent = viewer ? 'no live viewer' : 'viewer off';
    }
  } catch (e) {
    showError(`cannot load the world: ${e}`);
  }
  const query = new URLSearchParams(location.search);
  if (query.get('operator')) $('operator').value = query.get('operator');
  const watch = query.get('session') ?? query.get('resume');
  if (watch) { $('open-id').value = watch; await open(watch); }
  document.body.dataset.ready = 'yes';
}

init();
