// Debugging a running session on the rules page, as CLIPS (agenda, set-break, watch) and
// Groot2 (a live tree, breakpoints) let their users: pick a session; see its agenda in the
// order its cycle will fire it (with tier, salience, specificity, recency); set breakpoints on
// a rule, an action type or a deviation, which pause the session before the firing or the
// action; step, run or continue past a breakpoint (keeping or clearing it); filter its firing
// log; and see, live, where it stands in the substrategy graph shown beside (the situation
// node, and the actions the substrategy takes from there).
import { $, el, getJson } from './dom.js';

const ACTIONS = ['gross_motion', 'fine_motion', 'open_gripper', 'close_gripper', 'grip', 'screw',
  'locate', 'sense_force', 'sense_presence'];
const DEVIATIONS = ['missing', 'contact', 'slip'];

let session = null; // the session number followed
let doc = null; // its latest document
let socket = null;
let ruleNames = [];
let graphId = null; // the demonstration whose graph is shown
let pending = Promise.resolve();

const put = (path, body) => getJson(path, {
  method: 'PUT', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
});
const post = (path, body = {}) => getJson(path, {
  method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
});

function stateText(d) {
  const hit = d.breakpoint;
  const where = d.current_operation
    ? ` in operation ${d.operation_index + 1} (${d.current_operation.operator}, ${d.current_operation.gripped}, ${d.current_operation.target})`
    : '';
  const bp = hit ? ` at the breakpoint on ${hit.breakpoint.kind} ${hit.breakpoint.name}: ${hit.text}` : '';
  return `session ${d.session} (${d.name}): ${d.state.replace('_', ' ')}${where}${bp}`;
}

function renderBreakpoints() {
  const list = doc?.breakpoints ?? [];
  const hit = doc?.breakpoint?.breakpoint;
  $('breakpoints').replaceChildren(...list.map((b) => el('li', {
    'data-kind': b.kind, 'data-name': b.name,
    class: hit && hit.kind === b.kind && hit.name === b.name ? 'hit' : '',
  }, `${b.kind} `, el('span', { class: 'mono' }, b.name), ' ',
  el('button', { class: 'remove', onclick: () => setBreakpoints(list.filter((x) => x !== b)) }, 'Remove'))));
  if (list.length === 0) $('breakpoints').append(el('li', { class: 'dim' }, 'no breakpoints'));
  $('debug-continue-clear').disabled = !hit;
  $('debug-continue').disabled = !hit;
}

function renderAgenda(a) {
  $('agenda-summary').textContent = `operation ${a.operation + 1}, ${a.phase} phase: ${a.activations.length} activations waiting; order: ${a.strategy}`;
  $('agenda').tBodies[0].replaceChildren(...a.activations.map((x) => el('tr', {
    'data-rule': x.rule, 'data-phase': x.phase, class: x.held_back ? 'held-back dim' : '',
  },
  el('td', { class: 'num' }, String(x.position + 1)),
  el('td', { class: 'mono' }, x.rule),
  el('td', {}, x.rule_kind),
  el('td', {}, x.held_back ? `${x.phase} (held back)` : x.phase),
  el('td', {}, x.tier),
  el('td', { class: 'num' }, String(x.salience)),
  el('td', { class: 'num', title: 'class depth / conditions' }, `${x.class_depth}/${x.conditions}`),
  el('td', { class: 'num' }, String(x.recency)),
  el('td', { class: 'mono small' }, x.facts.join('\n')))));
}

async function renderWatch() {
  const q = new URLSearchParams();
  for (const [key, id] of [['rule', 'watch-rule'], ['kind', 'watch-kind'], ['object', 'watch-object']]) {
    const v = $(id).value.trim();
    if (v) q.set(key, v);
  }
  q.set('limit', '100');
  try {
    const f = await getJson(`/api/sessions/${session}/firings?${q}`);
    $('watch-error').textContent = '';
    $('watch-summary').textContent = `${f.firings.length} shown of ${f.total} firings`;
    $('watch').tBodies[0].replaceChildren(...f.firings.map((x) => el('tr', { 'data-rule': x.rule },
      el('td', { class: 'num' }, String(x.index + 1)),
      el('td', { class: 'num' }, String(x.operation + 1)),
      el('td', { class: 'mono' }, x.rule),
      el('td', {}, x.rule_kind),
      el('td', { class: 'mono small' }, x.bindings.map(([k, v]) => `${k}=${v}`).join(' ')),
      el('td', { class: 'mono small' }, x.effects.join('; ')))));
  } catch (e) {
    $('watch-error').textContent = e.message;
  }
}

// The live highlight: the node of the graph shown that the session's state is in. The old
// highlight goes in the same task as the new one comes, so it is never missing in between.
function highlight(node, next) {
  const graph = $('graph');
  for (const n of graph.querySelectorAll('.live, .next')) n.classList.remove('live', 'next');
  if (node) graph.querySelector(`g.node[data-node="${node}"]`)?.classList.add('live');
  for (const e of next) graph.querySelector(`g.edge[data-from="${e.from}"][data-to="${e.to}"]`)?.classList.add('next');
  document.body.dataset.liveNode = node ?? (session == null ? '' : 'none');
}

async function renderSituation() {
  if (session == null || !graphId) {
    highlight(null, []);
    return;
  }
  const asked = graphId;
  try {
    const s = await getJson(`/api/sessions/${session}/situation?demonstration=${encodeURIComponent(asked)}`);
    if (asked !== graphId) return;
    highlight(s.node, s.next);
    $('live-note').textContent = s.node
      ? `session ${session} stands in ${s.node}${s.next.length ? `; next: ${s.next.map((e) => e.label).join(' | ')}` : ''}`
      : `session ${session} is in none of this substrategy's situations`;
  } catch (e) {
    $('live-note').textContent = e.message;
  }
}

// Everything that depends on the session's document, read again after it changed.
function refresh() {
  pending = pending.then(async () => {
    if (session == null) return;
    try {
      doc = await getJson(`/api/sessions/${session}`);
      $('debug-state').textContent = stateText(doc);
      document.body.dataset.debugState = doc.state;
      document.body.dataset.breakpointHit = doc.breakpoint ? `${doc.breakpoint.breakpoint.kind}:${doc.breakpoint.breakpoint.name}` : '';
      renderBreakpoints();
      renderAgenda(await getJson(`/api/sessions/${session}/agenda`));
      await renderWatch();
      await renderSituation();
      document.body.dataset.debugVersion = String(doc.version);
    } catch (e) {
      $('debug-error').textContent = e.message;
    }
  });
  return pending;
}

async function setBreakpoints(list) {
  $('bp-error').textContent = '';
  try {
    await put(`/api/sessions/${session}/breakpoints`, { breakpoints: list.map(({ kind, name }) => ({ kind, name })) });
  } catch (e) {
    $('bp-error').textContent = e.message;
  }
  await refresh();
}

async function command(name) {
  $('debug-error').textContent = '';
  try {
    await post(`/api/sessions/${session}/${name}`);
  } catch (e) {
    $('debug-error').textContent = `${name}: ${e.message}`;
  }
  await refresh();
}

function follow(id) {
  socket?.close();
  session = id;
  doc = null;
  if (id == null) return;
  const proto = location.protocol === 'https:' ? 'wss' : 'ws';
  socket = new WebSocket(`${proto}://${location.host}/api/sessions/${id}/events`);
  // Every snapshot means the session changed: read its agenda, breakpoints and log again.
  socket.onmessage = (m) => {
    if (m.data.includes('"kind":"snapshot"')) refresh();
  };
  refresh();
}

async function listSessions() {
  const l = await getJson('/api/sessions');
  const select = $('debug-session');
  const keep = select.value;
  select.replaceChildren(el('option', { value: '' }, l.sessions.length ? 'choose a session' : 'no sessions'),
    ...l.sessions.map((s) => el('option', { value: String(s.session) },
      `${s.session}: ${s.name} (${s.state.replace('_', ' ')})`)));
  if ([...select.options].some((o) => o.value === keep)) select.value = keep;
}

function nameChoices() {
  const kind = $('bp-kind').value;
  const names = kind === 'rule' ? ruleNames : kind === 'action' ? ACTIONS : DEVIATIONS;
  $('bp-names').replaceChildren(...names.map((n) => el('option', { value: n })));
}

/** Sets the debugging panel up; `rules` are the library's rules (for the breakpoint names). */
export function initDebug(rules) {
  ruleNames = rules.map((r) => r.name).sort();
  nameChoices();
  $('bp-kind').addEventListener('change', nameChoices);
  $('debug-session').addEventListener('change', () => follow($('debug-session').value === '' ? null : Number($('debug-session').value)));
  $('debug-refresh').addEventListener('click', listSessions);
  $('debug-step').addEventListener('click', () => command('step'));
  $('debug-run').addEventListener('click', () => command('run'));
  $('debug-pause').addEventListener('click', () => command('pause'));
  $('debug-continue').addEventListener('click', () => command('step'));
  $('debug-continue-clear').addEventListener('click', async () => {
    const hit = doc?.breakpoint?.breakpoint;
    if (hit) await setBreakpoints((doc.breakpoints ?? []).filter((b) => b.kind !== hit.kind || b.name !== hit.name));
    await command('step');
  });
  $('bp-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const b = { kind: $('bp-kind').value, name: $('bp-name').value.trim() };
    if (session == null) { $('bp-error').textContent = 'choose a session first'; return; }
    setBreakpoints([...(doc?.breakpoints ?? []), b]).then(() => { if (!$('bp-error').textContent) $('bp-name').value = ''; });
  });
  for (const id of ['watch-rule', 'watch-kind', 'watch-object']) $(id).addEventListener('change', () => session != null && renderWatch());
  listSessions();
  setInterval(listSessions, 3000);
  const asked = new URLSearchParams(location.search).get('session');
  if (asked) {
    listSessions().then(() => { $('debug-session').value = asked; follow(Number(asked)); });
  }
}

/** The graph shown changed: the highlight follows. */
export function graphShown(id) {
  graphId = id;
  if (session != null) pending = pending.then(renderSituation);
}
