// The recordings page: every session of the recordings folder (GET /api/recordings) with its
// date, world, plan and outcome, its recordings and instruction log to download, a summary of
// what its recording holds (operations, actions, gross motions, questions, faults, replans,
// simulated duration, size), the recording opened in the embedded Rerun viewer (served at
// /viewer/, which loads an .rrd given as ?url=) at its start or at any operation (the page
// moves the viewer's time cursor there through the viewer's handle), with the review layout every recording
// carries, and a session's .rrd re-created from its log (POST /api/recordings/{log}/rrd).
import { $, el, getJson } from './dom.js';
import { viewerHandle } from './viewer.js';

function size(bytes) {
  if (bytes < 1024) return `${bytes} B`;
  if (bytes < 1024 * 1024) return `${(bytes / 1024).toFixed(1)} KiB`;
  return `${(bytes / 1024 / 1024).toFixed(1)} MiB`;
}

/** The embedded viewer's address for recording file `f` (a FileDto), at `atS` seconds of
 * `sim_time` if given, as a `#when=` fragment (a Rerun link's way of saying it; the 0.36.3 viewer
 * ignores it for an `.rrd` from `?url=`, so `seek` sets the cursor). */
export function viewerSrc(f, atS) {
  const rrd = new URL(f.url, window.location.href).href;
  if (atS === undefined) return `/viewer/index.html?url=${encodeURIComponent(rrd)}`;
  // The time goes with the data URL (the viewer opens URLs with fragments) and on the page's
  // address (the viewer keeps its state there); the server never sees a fragment.
  const when = `when=sim_time@${Number(atS).toFixed(6)}s`;
  return `/viewer/index.html?url=${encodeURIComponent(`${rrd}#${when}`)}#${when}`;
}

/** The viewer's time unit on a duration timeline such as `sim_time`: its `WebHandle` takes
 * and gives times in nanoseconds (checked in tests/browser/recordings.mjs against the
 * timeline's range and the summary's duration). */
const NS_PER_S = 1e9;

/** Moves the viewer in `frame` to `atS` seconds of `sim_time`, paused, once its recording has
 * loaded. The viewer (0.36.3) does not apply the `#when=` fragment to an `.rrd` opened with
 * `?url=`, so the page sets the cursor through the viewer's handle (see `viewerHandle`). Sets `frame.dataset.cursor` to `set` (or `failed`,
 * with the reason in `#error`) for whoever watches. */
async function seek(frame, atS) {
  const timeline = 'sim_time';
  const want = Math.round(atS * NS_PER_S);
  const deadline = Date.now() + 120_000;
  let settled = 0;
  let seen = 'no viewer handle';
  while (Date.now() < deadline && frame.isConnected) {
    await new Promise((done) => setTimeout(done, 250));
    const handle = viewerHandle(frame);
    const id = handle?.get_active_recording_id();
    if (!id) {
      seen = handle ? 'no active recording' : 'no viewer handle';
      continue;
    }
    // Until the recording's data have arrived the timeline may not exist yet (then
    // set_active_timeline does nothing) or may not reach `want`: set it again until it holds.
    if (handle.get_active_timeline(id) !== timeline) handle.set_active_timeline(id, timeline);
    if (handle.get_playing(id) !== false) handle.set_playing(id, false);
    const now = handle.get_time_for_timeline(id, timeline);
    seen = `recording ${id}, timeline ${handle.get_active_timeline(id)}, playing ${handle.get_playing(id)}, `
      + `time ${now}, range ${JSON.stringify(handle.get_timeline_time_range(id, timeline))}`;
    if (now === undefined || Math.abs(now - want) > 0.5) {
      settled = 0;
      handle.set_time_for_timeline(id, timeline, want);
      continue;
    }
    // Held for a second while paused: the load did not move it again.
    if (++settled >= 4) {
      frame.dataset.cursor = 'set';
      return;
    }
  }
  if (!frame.isConnected) return;
  frame.dataset.cursor = 'failed';
  $('error').textContent = `the viewer did not go to ${atS.toFixed(2)} s of ${timeline} (${seen})`;
}

/** Opens recording file `f` of row `r` in the viewer, at operation `mark` if given. */
function open(r, f, mark) {
  // A fresh frame each time: a new recording, and no cursor left over from the last one.
  const frame = el('iframe', { id: 'viewer', title: 'Rerun viewer' });
  frame.src = viewerSrc(f, mark?.start_s);
  $('viewer').replaceWith(frame);
  $('error').textContent = '';
  if (mark) seek(frame, mark.start_s);
  const at = mark ? ` at operation ${mark.index + 1} (${mark.operation}, ${mark.start_s.toFixed(2)} s)` : '';
  $('viewer-title').textContent = `${f.file} (${size(f.bytes)})${at}`;
  document.body.dataset.viewing = mark ? `${r.name}/op${mark.index + 1}` : r.name;
  for (const tr of $('recordings').tBodies[0].rows) tr.classList.toggle('selected', tr.dataset.name === r.name);
}

/** What a session's recording holds, in one line. */
function summaryText(f) {
  const s = f.summary;
  if (!s) return `${f.file}, ${size(f.bytes)}`;
  const parts = [
    plural(s.operations.length, 'operation'), plural(s.actions, 'action'), plural(s.gross_motions, 'gross motion'),
    `${s.questions} questions`, `${s.faults} faults`, `${s.replans} replans`,
    `${s.duration_s.toFixed(1)} s simulated`, size(f.bytes),
  ];
  if (!s.complete) parts.push(s.state === 'running' ? 'recording' : s.state);
  return parts.join(', ');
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
  for (const f of r.recordings ?? []) {
    if (f.made === 'live') files.append(' ', el('a', { href: f.url, download: f.file, class: 'live' }, `${f.file.slice(r.name.length + 1)} ${size(f.bytes)}`));
  }
  const actions = el('span', {});
  const view = r.view ?? (r.rrd ? { ...r.rrd, made: 'recreated', summary: null } : null);
  if (view) actions.append(el('button', { class: 'open', onclick: () => open(r, view) }, 'open'));
  if (r.recreate_url) {
    const b = el('button', { class: 'recreate', title: 'replay the instruction log on a fresh simulated cell and record it' },
      r.recreating ? 're-creating…' : 're-create .rrd');
    b.disabled = r.recreating;
    b.addEventListener('click', () => recreate(r, b));
    actions.append(b);
  }
  const outcome = r.outcome.split(/[ ,]/).includes('completed') ? 'completed' : r.outcome;
  const detail = [];
  if (r.kind === 'session' || r.kind === 'teach') {
    detail.push(r.taught ? `${plural(r.taught, 'answer')} taught by ${r.operators.join(', ') || 'an operator'}` : 'nothing taught',
      `${plural(r.accepted.length, 'rule')} accepted`);
  }
  if (r.kind === 'server' && r.sessions.length) detail.push(r.sessions.map((s) => `${s.kind} ${s.state}`).join('; '));
  if (r.note) detail.push(r.note);
  // Review: what the recording holds, and a way in at each operation.
  const review = el('div', { class: 'review small' });
  if (view) {
    review.append(el('div', { class: 'summary' }, summaryText(view)));
    const ops = el('ol', { class: 'operations' });
    for (const m of view.summary?.operations ?? []) {
      ops.append(el('li', {}, el('button', {
        class: 'op', 'data-op': String(m.index + 1), title: `open the viewer at ${m.start_s.toFixed(2)} s`,
        onclick: () => open(r, view, m),
      }, `${m.operation}`), el('span', { class: 'dim' }, ` ${m.start_s.toFixed(1)} s`)));
    }
    if (ops.children.length) review.append(ops);
  }
  const graphs = el('div', { class: 'small' }, ...r.demonstrations.map((d) =>
    el('a', { href: `rules.html?demonstration=${encodeURIComponent(d)}`, class: 'graph' }, `graph ${d.split('/').pop()} `)));
  return el('tr', { 'data-name': r.name, 'data-kind': r.kind, 'data-outcome': r.outcome },
    el('td', { class: 'mono' }, (r.started ?? r.modified ?? '').replace('T', ' ').replace('Z', '')),
    el('td', { class: 'mono small' }, r.name, el('div', { class: 'dim' }, r.kind === 'server' ? 'server run' : 'session')),
    el('td', {}, r.world ?? '?'),
    el('td', { class: 'mono small plan' }, r.plan.length ? r.plan.join('\n') : '—'),
    el('td', { class: `outcome outcome-${outcome}` }, r.outcome, el('div', { class: 'dim small' }, detail.join('; ')), graphs, review),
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

/** `n` things, in the singular for one. */
function plural(n, thing) {
  return `${n} ${thing}${n === 1 ? '' : 's'}`;
}
