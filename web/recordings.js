// The recordings page: every session of the recordings folder (GET /api/recordings) with its
// date, world, plan and outcome, its .rrd and instruction log to download, the .rrd opened in
// the embedded Rerun viewer (served at /viewer/, which loads an .rrd given as ?url=), and a
// teaching session's .rrd re-created from its log (POST /api/recordings/{log}/rrd).
import { $, el, getJson } from './dom.js';

function size(bytes) {
  if (bytes < 1024) return `${bytes} B`;
  if (bytes < 1024 * 1024) return `${(bytes / 1024).toFixed(1)} KiB`;
  return `${(bytes / 1024 / 1024).toFixed(1)} MiB`;
}

function open(r) {
  const rrd = new URL(r.rrd.url, window.location.href).href;
  $('viewer').src = `/viewer/index.html?url=${encodeURIComponent(rrd)}`;
  $('viewer-title').textContent = `${r.rrd.file} (${size(r.rrd.bytes)})`;
  for (const tr of $('recordings').tBodies[0].rows) tr.classList.toggle('selected', tr.dataset.name === r.name);
}

async function recreate(r, button) {
  button.disabled = true;
  $('error').textContent = '';
  $('status').textContent = `re-creating ${r.name}.rrd from its log…`;
  try {
    const body = await getJson(r.recreate_url, { method: 'POST' });
    if (body.state === 'recreating') {
      // Long sessions replay in the background: follow the listing until it is done.
      $('status').textContent = `re-creating ${r.name}.rrd in the background…`;
      let d = await load();
      while (d.recordings.some((x) => x.name === r.name && x.recreating)) {
        await new Promise((done) => setTimeout(done, 2000));
        d = await load();
      }
      const now = d.recordings.find((x) => x.name === r.name);
      if (now && !now.rrd) throw new Error(now.note ?? 'the recording was not made');
      $('status').textContent = `${r.name}.rrd re-created`;
      return;
    }
    $('status').textContent = `${body.rrd.file}: ${body.actions} actions replayed, ${body.state}`;
    await load();
  } catch (e) {
    $('error').textContent = `${r.name}: ${e.message}`;
    button.disabled = false;
  }
}

function row(r) {
  const files = el('span', {});
  if (r.rrd) files.append(el('a', { href: r.rrd.url, download: r.rrd.file, class: 'rrd' }, `.rrd ${size(r.rrd.bytes)}`), ' ');
  if (r.log) files.append(el('a', { href: r.log.url, download: r.log.file, class: 'log' }, `.log ${size(r.log.bytes)}`));
  const actions = el('span', {});
  if (r.rrd) actions.append(el('button', { class: 'open', onclick: () => open(r) }, 'open'));
  if (r.recreate_url) {
    const b = el('button', { class: 'recreate', title: 'replay the instruction log on a fresh simulated cell and record it' },
      r.recreating ? 're-creating…' : 're-create .rrd');
    b.disabled = r.recreating;
    b.addEventListener('click', () => recreate(r, b));
    actions.append(b);
  }
  const outcome = r.outcome.split(/[ ,]/).includes('completed') ? 'completed' : r.outcome;
  const detail = [];
  if (r.kind === 'session' || r.kind === 'teach') detail.push(`${r.taught} taught by ${r.operators.join(', ') || 'nobody'}, ${r.accepted.length} rules accepted`);
  if (r.kind === 'server' && r.sessions.length) detail.push(r.sessions.map((s) => `${s.kind} ${s.state}`).join('; '));
  if (r.note) detail.push(r.note);
  const graphs = el('div', { class: 'small' }, ...r.demonstrations.map((d) =>
    el('a', { href: `rules.html?demonstration=${encodeURIComponent(d)}`, class: 'graph' }, `graph ${d.split('/').pop()} `)));
  return el('tr', { 'data-name': r.name, 'data-kind': r.kind, 'data-outcome': r.outcome },
    el('td', { class: 'mono' }, (r.started ?? r.modified ?? '').replace('T', ' ').replace('Z', '')),
    el('td', { class: 'mono small' }, r.name, el('div', { class: 'dim' }, r.kind === 'server' ? 'server run' : 'session')),
    el('td', {}, r.world ?? '?'),
    el('td', { class: 'mono small plan' }, r.plan.length ? r.plan.join('\n') : '—'),
    el('td', { class: `outcome outcome-${outcome}` }, r.outcome, el('div', { class: 'dim small' }, detail.join('; ')), graphs),
    el('td', { class: 'files small' }, files),
    el('td', {}, actions));
}

async function load() {
  const d = await getJson('/api/recordings');
  // The folder by its name only: where the server keeps it is not the page's business.
  $('folder').textContent = d.folder ? String(d.folder).split(/[\\/]/).filter(Boolean).pop() : 'the recordings folder';
  $('recordings').tBodies[0].replaceChildren(...d.recordings.map(row));
  $('status').textContent = `${d.recordings.length} sessions${d.live ? `; this server records ${d.live}` : ''}`;
  return d;
}

load().then(() => { document.body.dataset.ready = 'true'; }, (e) => {
  $('status').textContent = e.message;
  $('status').classList.add('error');
  document.body.dataset.ready = 'false';
});
