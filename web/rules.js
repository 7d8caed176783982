// The rules page: every rule of the server's rule library (hand-written files and the learned
// folder) with its kind, file and line, source, provenance, firing counts and, for a learned
// rule, the hand-written rules it overrides (GET /api/rules); the substrategy graph of a
// demonstration (GET /api/rules/graph), laid out as SVG. The library is managed here: disable /
// enable any rule (a hand-written one for the server's library, not deleted), edit or delete a
// learned rule, delete a whole demonstration, undo the last accept (writes carry the tab's
// token; every session uses the changed library at its next action). Debugging a running
// session (rules-debug.js) and authoring rules and operators (rules-author.js) sit beside.
import { $, el, getJson } from './dom.js';
import { drawGraph } from './graph.js';
import { graphShown, initDebug } from './rules-debug.js';
import { editRule, initAuthoring } from './rules-author.js';

let rules = [];

function provenanceText(p) {
  return `${p.demonstration} step ${p.step}, ${p.operator}, ${p.at}`;
}

// Where a rule is written, as the library names it (never where the server keeps the folder).
function fileName(r) {
  if (!/^([a-zA-Z]:)?[\\/]/.test(r.file)) return r.file;
  const base = r.file.split(/[\\/]/).pop();
  return r.origin === 'learned' ? `rules/learned/${base}` : base;
}

// A write: the answer's summary is shown, then the list is read again.
async function change(method, path, what) {
  $('error').textContent = '';
  try {
    const out = await getJson(path, { method });
    const names = out.changed ?? [];
    $('changed').textContent = `${what}: ${names.length ? names.join(', ') : 'nothing changed'}` +
      (out.learned != null ? ` · ${out.learned} learned rules left` : '');
    document.body.dataset.changes = String(Number(document.body.dataset.changes ?? 0) + 1);
  } catch (e) {
    $('error').textContent = `${what}: ${e.message}`;
  }
  await load();
}

const ask = (text) => window.confirm(text);

function manageCell(r) {
  const enabled = r.enabled !== false;
  const name = encodeURIComponent(r.name);
  const toggle = el('button', {
    class: 'toggle',
    onclick: () => change('POST', `/api/rules/${name}/${enabled ? 'disable' : 'enable'}`, `${enabled ? 'disable' : 'enable'} ${r.name}`),
  }, enabled ? 'Disable' : 'Enable');
  if (r.origin !== 'learned') {
    // A hand-written rule is switched off for the server's library, never deleted.
    return el('td', { class: `use ${enabled ? 'enabled' : 'disabled'}` },
      el('span', { class: 'use-state' }, enabled ? 'in use ' : 'disabled '), toggle);
  }
  return el('td', { class: `use ${enabled ? 'enabled' : 'disabled'}` },
    el('span', { class: 'use-state' }, enabled ? 'in use ' : 'disabled '),
    toggle,
    el('button', { class: 'edit', onclick: () => editRule(r) }, 'Edit'),
    el('button', {
      class: 'delete',
      onclick: () => ask(`Delete the learned rule ${r.name}?`) && change('DELETE', `/api/rules/${name}`, `delete ${r.name}`),
    }, 'Delete'));
}

function renderRules() {
  const q = $('filter').value.trim().toLowerCase();
  const origin = $('origin').value;
  const shown = rules.filter((r) => (!origin || r.origin === origin)
    && (!q || [r.name, r.kind, r.file, ...r.provenance.map((p) => p.demonstration)].some((s) => s.toLowerCase().includes(q))));
  const rows = shown.map((r) => {
    const prov = r.provenance.length === 0 ? el('span', { class: 'dim' }, r.origin)
      : el('span', {}, ...r.provenance.map((p, i) => el('span', {},
        i ? '; ' : '',
        el('a', { href: '#', 'data-demonstration': p.demonstration, onclick: (ev) => { ev.preventDefault(); showGraph(p.demonstration, p.graph_url); } }, provenanceText(p)),
        p.log ? el('span', {}, ' ', el('a', { href: p.log, download: '' }, 'log')) : '')));
    const overrides = r.overrides?.length
      ? el('div', { class: 'overrides small dim' }, `overrides ${r.overrides.join(', ')}`) : '';
    return el('tr', { 'data-rule': r.name, 'data-origin': r.origin, 'data-enabled': String(r.enabled !== false) },
      el('td', {}, el('details', {}, el('summary', { class: r.origin === 'learned' ? 'origin-learned' : '' }, r.name),
        el('pre', { class: 'source' }, r.source)), overrides),
      el('td', { class: 'kind' }, r.kind),
      el('td', { class: 'mono' }, `${fileName(r)}:${r.line}`),
      el('td', { class: 'num fired' }, String(r.fired)),
      el('td', { class: 'num succeeded' }, String(r.succeeded)),
      manageCell(r),
      el('td', { class: 'small' }, prov));
  });
  $('rules').tBodies[0].replaceChildren(...rows);
  const learned = rules.filter((r) => r.origin === 'learned');
  const off = learned.filter((r) => r.enabled === false).length;
  $('summary').textContent = `${shown.length} of ${rules.length} rules (${learned.length} learned${off ? `, ${off} disabled` : ''})`;
}

async function showGraph(id, url) {
  $('graph-error').textContent = '';
  $('graph-title').textContent = `${id}: replaying its log…`;
  document.body.dataset.graph = 'loading';
  for (const li of $('demonstrations').children) li.classList.toggle('selected', li.dataset.demonstration === id);
  try {
    const g = await getJson(url);
    $('graph-title').textContent = `${g.demonstration}: ${g.operation}, taught by ${g.operator} (${g.taught_steps} of ${g.steps} steps taught)`;
    $('graph').replaceChildren(drawGraph(g));
    $('graph-edges').tBodies[0].replaceChildren(...g.edges.map((e) => el('tr', {},
      el('td', { class: 'mono' }, `${e.from} → ${e.to}`), el('td', { class: 'mono' }, e.label))));
    $('dot').textContent = g.dot;
    document.body.dataset.graph = 'ready';
    graphShown(g.demonstration);
  } catch (e) {
    $('graph-title').textContent = id;
    $('graph').replaceChildren();
    $('graph-edges').tBodies[0].replaceChildren();
    $('dot').textContent = '';
    $('graph-error').textContent = e.message;
    document.body.dataset.graph = 'error';
  }
}

// Reads the library and shows it; after a change the same graph stays open if it still exists.
async function load() {
  const d = await getJson('/api/rules');
  rules = d.rules;
  $('diagnostics').textContent = (d.diagnostics ?? []).join('\n');
  renderRules();
  $('demonstrations').replaceChildren(...d.demonstrations.map((m) => el('li', { 'data-demonstration': m.id },
    el('a', { href: '#', onclick: (ev) => { ev.preventDefault(); showGraph(m.id, m.graph_url); } }, m.id),
    ` ${m.operation}, ${m.operator}, ${m.at}: ${m.rules.length} rules `,
    m.log ? el('a', { href: m.log, download: '' }, 'log') : el('span', { class: 'dim' }, '(log not in the recordings folder)'),
    ' ',
    el('button', {
      class: 'delete-demonstration',
      onclick: () => ask(`Delete the ${m.rules.length} rules of demonstration ${m.id}?`)
        && change('DELETE', `/api/rules/demonstrations/${encodeURIComponent(m.id)}`, `delete demonstration ${m.id}`),
    }, 'Delete'))));
  if (d.demonstrations.length === 0) {
    $('demonstrations').append(el('li', { class: 'dim' }, 'no learned rules yet'));
    $('graph-title').textContent = '';
    $('graph').replaceChildren();
    $('graph-edges').tBodies[0].replaceChildren();
    $('dot').textContent = '';
  }
  const learned = rules.filter((r) => r.origin === 'learned').length;
  $('undo-accept').disabled = learned === 0;
  $('status').textContent = `${d.rules.length} rules from ${d.files.length} files; counts since this server started`;
  document.body.dataset.learned = String(learned);
  return d;
}

async function init() {
  try {
    $('filter').addEventListener('input', renderRules);
    $('origin').addEventListener('change', renderRules);
    $('undo-accept').addEventListener('click', () => ask('Take back the rules of the last accepted proposal?')
      && change('POST', '/api/rules/undo-accept', 'undo the last accept'));
    $('reload').addEventListener('click', async () => {
      $('error').textContent = '';
      const res = await fetch('/api/rules/reload', { method: 'POST' });
      const out = await res.json().catch(() => ({}));
      if (res.ok) {
        $('changed').textContent = `reloaded: ${out.changed?.length ? out.changed.join(', ') : 'no file changed'} (library version ${out.version})`;
      } else {
        // The old library stays; each problem as file:line:col.
        $('error').textContent = `${out.error ?? `HTTP ${res.status}`}`;
        $('diagnostics').textContent = (out.diagnostics ?? []).join('\n');
      }
      document.body.dataset.reloaded = String(res.status);
      if (res.ok) await load();
    });
    const d = await load();
    initDebug(rules);
    await initAuthoring(async (what) => {
      $('changed').textContent = what;
      await load();
    });
    document.body.dataset.ready = 'true';
    // A demonstration named in the address (from the recordings page), else the first one.
    const asked = new URLSearchParams(window.location.search).get('demonstration');
    if (asked) await showGraph(asked, `/api/rules/graph?demonstration=${encodeURIComponent(asked)}`);
    else if (d.demonstrations.length > 0) await showGraph(d.demonstrations[0].id, d.demonstrations[0].graph_url);
  } catch (e) {
    $('status').textContent = e.message;
    $('status').classList.add('error');
    document.body.dataset.ready = 'false';
  }
}

init();
