// The rules page: every rule of the server's rule base (hand-written files and the learned
// folder) with its kind, file and line, source, provenance and firing counts (GET /api/rules),
// and the substrategy graph of a demonstration (GET /api/rules/graph), laid out here as SVG.
import { $, el, getJson } from './dom.js';

let rules = [];

function provenanceText(p) {
  return `${p.demonstration} step ${p.step}, ${p.operator}, ${p.at}`;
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
    return el('tr', { 'data-rule': r.name, 'data-origin': r.origin },
      el('td', {}, el('details', {}, el('summary', { class: r.origin === 'learned' ? 'origin-learned' : '' }, r.name),
        el('pre', { class: 'source' }, r.source))),
      el('td', { class: 'kind' }, r.kind),
      el('td', { class: 'mono' }, `${r.file}:${r.line}`),
      el('td', { class: 'num fired' }, String(r.fired)),
      el('td', { class: 'num succeeded' }, String(r.succeeded)),
      el('td', { class: 'small' }, prov));
  });
  $('rules').tBodies[0].replaceChildren(...rows);
  const learned = rules.filter((r) => r.origin === 'learned').length;
  $('summary').textContent = `${shown.length} of ${rules.length} rules (${learned} learned)`;
}

// ----- substrategy graph ------------------------------------------------------------------

const SVG = 'http://www.w3.org/2000/svg';
function svg(tag, attrs = {}, text) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// Nodes stand in one column in order of first visit; an edge to the next node is a straight
// arrow with its label beside it, any other edge an arc on the right, one lane per edge.
function drawGraph(g) {
  const boxW = 250, lineH = 13, pad = 6, gap = 46, left = 10;
  const heights = g.nodes.map((n) => Math.max(1, n.label.split('\n').length) * lineH + 2 * pad);
  const tops = [];
  let y = 10;
  for (const h of heights) { tops.push(y); y += h + gap; }
  const index = Object.fromEntries(g.nodes.map((n, i) => [n.id, i]));
  const arcs = g.edges.filter((e) => index[e.to] !== index[e.from] + 1);
  const width = left + boxW + 260 + arcs.length * 18;
  const root = svg('svg', { width, height: y, viewBox: `0 0 ${width} ${y}`, role: 'img', 'aria-label': `substrategy ${g.demonstration}` });
  const defs = svg('defs');
  const marker = svg('marker', { id: 'arrow', viewBox: '0 0 10 10', refX: 10, refY: 5, markerWidth: 7, markerHeight: 7, orient: 'auto-start-reverse' });
  marker.append(svg('path', { d: 'M 0 0 L 10 5 L 0 10 z' }));
  defs.append(marker);
  root.append(defs);
  g.nodes.forEach((n, i) => {
    const group = svg('g', { class: 'node', 'data-node': n.id });
    const goal = n.label.startsWith('goal');
    group.append(svg('rect', { x: left, y: tops[i], width: boxW, height: heights[i], rx: 4, class: goal ? 'goal' : '' }));
    n.label.split('\n').forEach((line, k) => group.append(svg('text', { x: left + pad, y: tops[i] + pad + (k + 1) * lineH - 3 }, line)));
    root.append(group);
  });
  let lane = 0;
  for (const e of g.edges) {
    const a = index[e.from], b = index[e.to];
    const group = svg('g', { class: 'edge', 'data-from': e.from, 'data-to': e.to });
    const label = e.label.length > 48 ? `${e.label.slice(0, 46)}…` : e.label;
    if (b === a + 1) {
      const x = left + boxW / 2, y1 = tops[a] + heights[a], y2 = tops[b];
      group.append(svg('line', { x1: x, y1, x2: x, y2, 'marker-end': 'url(#arrow)' }));
      const t = svg('text', { x: x + 8, y: (y1 + y2) / 2 + 4, class: 'edge' }, label);
      t.append(svg('title', {}, e.label));
      group.append(t);
    } else {
      lane += 1;
      const x0 = left + boxW, xr = x0 + 250 + lane * 18;
      const y1 = tops[a] + heights[a] / 2, y2 = tops[b] + heights[b] / 2 + 4;
      group.append(svg('path', { d: `M ${x0} ${y1} C ${xr} ${y1}, ${xr} ${y2}, ${x0} ${y2}`, 'marker-end': 'url(#arrow)' }));
      const t = svg('text', { x: x0 + 10, y: (y1 + y2) / 2, class: 'edge' }, label);
      t.append(svg('title', {}, e.label));
      group.append(t);
    }
    root.append(group);
  }
  return root;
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
  } catch (e) {
    $('graph-title').textContent = id;
    $('graph').replaceChildren();
    $('graph-edges').tBodies[0].replaceChildren();
    $('dot').textContent = '';
    $('graph-error').textContent = e.message;
    document.body.dataset.graph = 'error';
  }
}

async function init() {
  try {
    const d = await getJson('/api/rules');
    rules = d.rules;
    $('diagnostics').textContent = d.diagnostics.join('\n');
    renderRules();
    $('filter').addEventListener('input', renderRules);
    $('origin').addEventListener('change', renderRules);
    $('demonstrations').replaceChildren(...d.demonstrations.map((m) => el('li', { 'data-demonstration': m.id },
      el('a', { href: '#', onclick: (ev) => { ev.preventDefault(); showGraph(m.id, m.graph_url); } }, m.id),
      ` ${m.operation}, ${m.operator}, ${m.at}: ${m.rules.length} rules`,
      m.log ? el('span', {}, ' ', el('a', { href: m.log, download: '' }, 'log')) : el('span', { class: 'dim' }, ' (log not in the recordings folder)'))));
    if (d.demonstrations.length === 0) {
      $('demonstrations').append(el('li', { class: 'dim' }, `no learned rules in ${d.learned_folder}`));
    }
    $('status').textContent = `${d.rules.length} rules from ${d.files.length} files; counts since this server started`;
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
