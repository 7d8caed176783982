// The session view of the workbench: one place for every session, whoever started it (the plan
// editor here, a REST client, `wismo serve` after a crash). A session runs autonomously on its
// rule set; when no rule knows the next action (or a deviation no rule handles) it asks, and the
// instruction dialog opens here, where the plan stopped: the offers with parameters relative to
// the operation's objects, the outcome to confirm or correct, the review of the proposed rules
// with the checks and the substrategy graph, accept at a class level or reject. Step, run,
// pause, abort, undo, take control and release drive it (POST /api/sessions/{id}/{command});
// faults are armed for its next matching action. Its events and snapshots come over one
// WebSocket (/api/sessions/{id}/events), so every tab watching it stays current.
import * as u from './units.js';
import { drawGraph } from './graph.js';

const $ = (id) => document.getElementById(id);

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}

let doc = null; // the session's newest document
let events = new Map(); // seq → event, of the session shown
let socket = null;
let world = null;

function showError(msg) { $('error').textContent = msg ? u.tidy(msg) : ''; }

/** POSTs (or DELETEs) JSON or text; shows a refusal (with the field it names) and returns null. */
async function send(path, body, { type = 'application/json', method = 'POST' } = {}) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['content-type'] = type;
    init.body = type === 'application/json' ? JSON.stringify(body) : body;
  }
  // The next answer clears what the last refusal marked.
  clearFieldErrors();
  const res = await fetch(path, init);
  const json = await res.json().catch(() => ({ error: `HTTP ${res.status}` }));
  if (!res.ok) {
    // A refusal of one field is shown next to that field, in the server's plain words.
    const at = json.field ? fieldElement(json.field, body) : null;
    if (at) {
      showError('');
      markField(at, json.message ?? u.tidy(json.error ?? `HTTP ${res.status}`));
    } else {
      const who = json.controller ? ` (controlled by ${json.controller})` : '';
      const msg = json.message ?? json.error ?? `HTTP ${res.status}`;
      showError(msg.includes('controlled by') ? msg : msg + who);
    }
    if (json.conflicts) renderFindings(json.conflicts);
    return null;
  }
  showError('');
  return json;
}

/** The page element a refused field's JSON path names in the request `body`: a parameter's
 * row of the dialog (`params[i]…` — the i-th parameter sent), a correction's row
 * (`corrections[i]…`), or the fault form's control (`object`, `offset_m[k]`, `size_m`). */
function fieldElement(path, body) {
  const param = /^params\[(\d+)\]/.exec(path);
  if (param) {
    const name = body?.params?.[Number(param[1])]?.name;
    return name ? $('params').querySelector(`[data-param="${CSS.escape(name)}"]`) : $('params');
  }
  const correction = /^corrections\[(\d+)\]/.exec(path);
  if (correction) return $('corrections').querySelectorAll('.correction')[Number(correction[1])] ?? $('corrections');
  if (body && 'kind' in body && !('action' in body)) {
    // The fault form's fields.
    const offset = /^offset_m\[(\d)\]/.exec(path);
    if (offset) return $(`fault-d${'xyz'[Number(offset[1])]}`)?.parentElement ?? null;
    if (path.startsWith('offset_m') || path.startsWith('position_m')) return $('fault-offset');
    if (path.startsWith('size_m')) return $('fault-size');
    if (path.startsWith('object')) return $('fault-object').parentElement;
    if (path.startsWith('kind')) return $('fault-kind').parentElement;
  }
  return null;
}

/** Shows `text` right after `element`, marked as the refusal of that field. */
function markField(element, text) {
  element.classList.add('refused');
  element.append(el('div', { class: 'field-error', role: 'alert', text }));
}

function clearFieldErrors() {
  for (const e of document.querySelectorAll('.field-error')) e.remove();
  for (const e of document.querySelectorAll('.refused')) e.classList.remove('refused');
}

const operator = () => $('operator').value.trim();

const isDocument = (d) => d && typeof d === 'object' && 'state' in d && 'session' in d && 'version' in d;

async function command(name, extra = {}) {
  if (!doc) return null;
  const body = { ...extra };
  if (operator()) body.operator = operator();
  const out = await send(`/api/sessions/${doc.session}/${name}`, body);
  if (isDocument(out)) render(out);
  else if (isDocument(out?.snapshot)) render(out.snapshot);
  return out;
}

// ----- the event stream ----------------------------------------------------------------------

function connect(id) {
  if (socket) socket.close();
  const proto = location.protocol === 'https:' ? 'wss' : 'ws';
  const ws = new WebSocket(`${proto}://${location.host}/api/sessions/${id}/events`);
  socket = ws;
  ws.onmessage = (m) => {
    if (socket !== ws) return;
    const d = JSON.parse(m.data);
    if (d.kind === 'snapshot') {
      if (d.session === doc?.session) render(d);
    } else if (typeof d.seq === 'number') {
      addEvent(d);
    }
  };
  // A dropped stream of a live session is picked up again (the server replays what was missed;
  // events already shown are not shown twice).
  ws.onclose = () => {
    if (socket !== ws || !doc || doc.session !== id || !LIVE.includes(doc.state)) return;
    setTimeout(() => { if (socket === ws) connect(id); }, 2000);
  };
}

// Events come once each, in order, from the stream (after the past ones it replays on
// connect); a document from GET carries the events so far too. Keyed by seq, so none twice.
function addEvent(e) {
  if (events.has(e.seq)) return;
  events.set(e.seq, e);
  trackProgress(e);
  const line = eventLine(e);
  if (!line) return;
  const lines = Array.isArray(line) ? line : [line];
  const list = $('events');
  // Keep them in order even when a GET's events and the stream's interleave.
  const after = [...list.children].find((x) => Number(x.dataset.seq) > e.seq);
  for (const x of lines) {
    x.dataset.seq = e.seq;
    list.insertBefore(x, after ?? null);
  }
  while (list.children.length > 400) list.firstChild.remove();
  list.scrollTop = list.scrollHeight;
}

// ----- the progress of the action under way --------------------------------------------------
// `progress` events come while a motion executes (at most ten per simulated second); the
// action's `action_executed` (or a `status`) ends it. Events may arrive out of order when a
// GET's events and the stream's interleave: only a report newer than the last end is shown.

let progressSeq = -1; // seq of the report shown
let endSeq = -1; // seq of the newest action end or status
let progressBranch = { action: -1, branch: '' }; // a report names the branch only when it changed

function resetProgress() {
  progressSeq = -1;
  endSeq = -1;
  progressBranch = { action: -1, branch: '' };
  showProgress(null);
}

function trackProgress(e) {
  if (e.kind === 'progress') {
    if (e.seq > endSeq && e.seq > progressSeq) {
      progressSeq = e.seq;
      showProgress(e);
    }
  } else if (e.kind === 'action_executed' || e.kind === 'status') {
    endSeq = Math.max(endSeq, e.seq);
    if (endSeq > progressSeq) showProgress(null);
  }
}

/** Shows (or, with null, hides) the running action's progress: a bar and the figures. */
function showProgress(p) {
  let box = $('action-progress');
  if (!box) {
    if (!p) return;
    box = el('div', { id: 'action-progress', class: 'small', role: 'progressbar', 'aria-valuemin': '0', 'aria-valuemax': '1' },
      el('progress', { max: '1', value: '0' }), el('span'));
    $('summary').after(box);
  }
  box.hidden = !p;
  if (!p) {
    box.dataset.fraction = '';
    return;
  }
  if (p.action_index !== progressBranch.action) progressBranch = { action: p.action_index, branch: '' };
  if (p.branch) progressBranch.branch = p.branch;
  box.querySelector('progress').value = p.fraction;
  box.setAttribute('aria-valuenow', String(p.fraction));
  Object.assign(box.dataset, { action: p.action_index, fraction: p.fraction, seq: p.seq ?? '' });
  box.querySelector('span').textContent = ` action ${p.action_index + 1}: ${p.action} to ${u.tidy(p.target)} · ` +
    `${u.num(p.fraction * 100, 0)} % · ${u.seconds(p.elapsed_s)} of ${u.seconds(p.total_s)} · ` +
    `tool at ${u.mmVec(p.tool_m)}` + (progressBranch.branch ? ` · branch ${progressBranch.branch}` : '') +
    (p.replans ? ` · ${p.replans} replan${p.replans > 1 ? 's' : ''}` : '');
}

const opText = (o) => (o ? `${o.operator}, ${o.gripped}, ${o.target}` : '');
// Who chose an action: `chosen_by` is {rule}, {operator} or {undo} (the operator who undid).
const chosenBy = (x) => x.chosen_by ?? (x.operator ? { operator: x.operator } : x.rule ? { rule: x.rule } : {});
function chooser(e) {
  const by = chosenBy(e);
  if (by.undo != null) return `undo by ${by.undo}`;
  if (by.operator != null) return `taught by ${by.operator}`;
  return by.rule ? `rule ${by.rule}` : '';
}

function faultText(f) {
  if (!f) return '';
  const parts = [f.kind, f.object];
  if (f.offset_m) parts.push(`by ${u.mmVec(f.offset_m)}`);
  if (f.size_m) parts.push(`${u.mmVec(f.size_m)} box`);
  if (f.centre_m ?? f.position_m) parts.push(`at ${u.mmVec(f.centre_m ?? f.position_m)}`);
  if (f.triggered_by) parts.push(`by ${f.triggered_by}`);
  if (f.triggered_at_s != null) parts.push(`at ${u.seconds(f.triggered_at_s)}`);
  return parts.filter(Boolean).join(' ');
}

/** The line(s) of the event list for one event (null: not listed, e.g. rule firings). */
function eventLine(e) {
  const li = (text, cls) => el('li', { class: cls ?? '', text: u.tidy(text), 'data-kind': e.kind });
  switch (e.kind) {
    case 'operation_started': return li(`operation ${e.index + 1}: ${opText(e.op ?? e.operation)}`, 'op');
    case 'action_selected': return li(`▶ ${u.action(e.action)} — ${chooser(e)}`, chosenBy(e).rule ? 'selected' : 'taught');
    case 'action_executed': {
      // Radar reports and replans are lines of their own, then the outcome.
      const b = e.batch ?? e;
      const lines = [];
      for (const scan of b.radar ?? []) {
        for (const r of scan.events ?? []) lines.push(li(`radar: ${r.track} ${r.kind} at ${u.seconds(scan.time_s)}`, 'radar'));
      }
      for (const r of b.replans ?? []) {
        if (r.stopped) lines.push(li(`⛔ ${r.stopped}`, 'stop'));
        else lines.push(li(`↪ ${r.blocked_by}: new path spliced in at ${u.seconds(r.time_s)}, never stopped (≥ ${u.num(r.min_joint_speed_after_rad_s, 2)} rad/s)`, 'replan'));
      }
      const why = b.reason ?? b.detail;
      lines.push(li(`${u.actionKind(b.action)} → ${b.state}${why ? ` (${why})` : ''}`, 'executed'));
      return lines;
    }
    case 'action_failed': return li(`✗ ${u.action(e.action)} ${e.state ?? 'failed'} (${e.cause}): ${e.reason}`, 'failed');
    case 'state_changed': return li(`${e.subject}.${e.attribute} = ${u.value(e.value)}`, 'dim');
    case 'goal_reached': return li(`operation ${e.index + 1} done: goal holds`, 'goal');
    case 'status': return li(`${e.state}${e.reason ? `: ${e.reason}` : ''}`, `status status-${e.state}`);
    case 'question': return li(`? operation ${e.operation + 1} (${opText(e.op)}) needs instruction`, 'question');
    case 'taught': return li(`${e.operator} taught ${u.action(e.action)}`, 'taught');
    case 'accepted': return li(`${e.operator} accepted ${e.rules?.length ?? 0} rules: ${(e.rules ?? []).join(', ')}`, 'accepted');
    case 'fault_armed': return li(`fault armed: ${faultText(e.fault)}`, 'fault');
    case 'fault_triggered': return li(`fault triggered: ${faultText(e.fault)}`, 'fault stop');
    case 'control': return li(`${e.operator} ${e.taken ? 'took control' : 'released control'}`, 'dim');
    default: return null;
  }
}

// ----- the document --------------------------------------------------------------------------

function fillTable(table, rows) {
  table.replaceChildren(...rows.map(([k, label, v]) =>
    el('tr', { 'data-key': k }, el('td', { text: label }), el('td', { text: v }))));
}

const WAITING = ['needs_instruction', 'confirming', 'reviewing'];
const LIVE = ['running', 'paused', ...WAITING];

/** Shows a session document (from a reply, a GET or the stream); older versions are ignored. */
export function render(d) {
  if (doc && doc.session === d.session && d.version < doc.version) return;
  const changed = !doc || doc.session !== d.session || doc.state !== d.state ||
    JSON.stringify(doc.question) !== JSON.stringify(d.question) ||
    JSON.stringify(doc.outcome) !== JSON.stringify(d.outcome) ||
    JSON.stringify(doc.proposal) !== JSON.stringify(d.proposal);
  if (!doc || doc.session !== d.session) {
    events = new Map();
    $('events').replaceChildren();
    resetProgress();
  }
  doc = d;
  for (const e of d.events ?? []) addEvent(e);
  const status = $('status');
  Object.assign(status.dataset, {
    state: d.state, questions: d.questions, session: d.session, driving: d.driving ?? '',
    controller: d.controller ?? '', version: `${d.session}/${d.version}`,
  });
  status.classList.remove('error');
  status.textContent = `session ${d.session} · ${d.state}` +
    (d.state === 'paused' && d.driving === 'run' ? ' (running on)' : '') +
    ` · controlled by ${d.controller ?? 'nobody'} · questions ${d.questions}`;
  $('session-name').textContent = `${d.name ?? ''} · rules ${(d.rules ?? ['whole library']).join(', ')}`;
  const cur = d.current_operation;
  $('summary').textContent = (cur ? `operation ${d.operation_index + 1}/${d.plan.length}: ${opText(cur)}` : 'plan done') +
    ` · ${d.actions ?? 0} actions` + (d.simulated_s != null ? ` · ${u.seconds(d.simulated_s)} simulated` : '') +
    ` · answers ${d.answers?.total ?? 0}${answerParts(d.answers)}` + (['completed', 'failed', 'aborted'].includes(d.state) ? ` · ${d.state}` : '') +
    (d.reason ? ` · ${u.tidy(d.reason)}` : '');
  $('reason').textContent = d.failure ? failureText(d.failure) : '';
  fillTable($('state'), Object.entries(d.symbolic_state ?? {}).map(([k, v]) => [k, k, u.value(v)]));
  fillTable($('batch'), u.batchRows(d.batch));
  renderWhy(d);
  renderFaults(d);
  renderButtons();
  $('question').hidden = d.state !== 'needs_instruction' || !d.question;
  $('outcome').hidden = d.state !== 'confirming' || !d.outcome;
  $('review').hidden = d.state !== 'reviewing' || !d.proposal;
  if (!changed) return;
  hideWarnings();
  if (d.state === 'needs_instruction' && d.question) {
    renderQuestion(d.question, d.reason);
    focusIfMine('execute');
  }
  if (d.state === 'confirming' && d.outcome) {
    renderOutcome(d.outcome);
    focusIfMine('confirm');
  }
  if (d.state === 'reviewing' && d.proposal) {
    renderProposal(d.proposal);
    // The review's summary and its decision in view, whatever was scrolled before.
    $('review').scrollIntoView({ block: 'start' });
  }
}

// The next answer's button takes the keyboard (Enter answers), for the controller only.
function focusIfMine(id) {
  if (doc?.controller != null && doc.controller === operator()) $(id).focus({ preventScroll: true });
}

function renderButtons() {
  const d = doc;
  if (!d) {
    for (const b of ['control', 'release', 'step', 'run', 'pause', 'abort', 'undo', 'fault-arm', 'execute', 'execute-anyway', 'follow', 'confirm', 'add-correction', 'accept', 'reject']) $(b).disabled = true;
    return;
  }
  const mine = d.controller != null && d.controller === operator();
  // A session nobody controls is driven by whoever asks (a REST client sends no operator).
  const may = mine || d.controller == null;
  const live = LIVE.includes(d.state);
  $('control').disabled = mine || !live;
  $('release').disabled = !mine;
  $('step').disabled = !may || !['paused'].includes(d.state);
  $('run').disabled = !may || d.state !== 'paused';
  $('pause').disabled = !may || d.state !== 'running';
  $('abort').disabled = !may || !live;
  $('undo').disabled = !may || !['paused', 'needs_instruction', 'confirming'].includes(d.state);
  $('fault-arm').disabled = !may || !live;
  // Teaching needs control: answers from anyone else would be refused.
  for (const b of ['execute', 'execute-anyway', 'follow', 'confirm', 'add-correction', 'accept', 'reject']) $(b).disabled = !mine;
  $('q-control').textContent = mine ? '' : d.controller
    ? `${d.controller} controls the arm: only they answer`
    : 'nobody controls the arm: Take control to answer';
  if (!live) hideAbortConfirm();
}

/** `n` things, in the singular for one. */
function plural(n, thing) {
  return `${n} ${thing}${n === 1 ? '' : 's'}`;
}

function failureText(f) {
  return u.tidy(`${f.action ? `${u.action(f.action)} failed` : 'failed'}${f.cause ? ` (${f.cause})` : ''}: ${f.reason}`);
}

// The run report: every action in order, with the rule (its bindings and the facts it matched,
// from its firing in the event stream) or the operator that chose it, then its outcome.
function renderWhy(d) {
  const all = [...events.values()].sort((a, b) => a.seq - b.seq);
  const lastFiring = {};
  const selections = [];
  for (const e of all) {
    if (e.kind === 'rule_fired') lastFiring[e.rule] = e;
    if (e.kind === 'action_selected') {
      const rule = chosenBy(e).rule;
      selections.push(rule ? lastFiring[rule] : null);
    }
  }
  const report = d.report ?? [];
  $('why').replaceChildren(...report.map((r, i) => {
    const by = chosenBy(r);
    const taught = by.operator != null;
    const undo = by.undo != null;
    const li = el('li', { class: taught ? 'taught' : undo ? 'undo' : 'auto', 'data-operation': r.operation });
    li.append(el('b', { text: u.actionKind(r.action) }), ` ${u.action(r.action).replace(/^\S+\s?/, '')} — `);
    if (taught) li.append(`taught by ${by.operator}`);
    else if (undo) li.append(`undo by ${by.undo} (back to the previous tool pose)`);
    else li.append('rule ', el('code', { text: by.rule ?? '?' }));
    const f = !taught && !undo ? (selections[i]?.rule === by.rule ? selections[i] : lastFiring[by.rule]) : null;
    if (f) {
      li.append(el('div', { class: 'dim', text: `bindings: ${bindingsText(f.bindings)}` }));
      li.append(el('div', { class: 'dim', text: `because: ${factsText(f.facts ?? f.matched)}` }));
    }
    li.append(el('div', { class: 'outcome', text: `→ ${r.state}` }));
    if (r.failure) li.append(el('div', { class: 'reason', text: failureText(r.failure) }));
    return li;
  }));
}

function bindingsText(b) {
  if (!b) return '';
  const pairs = Array.isArray(b) ? b : Object.entries(b);
  return pairs.map(([k, v]) => `${k}=${u.value(v)}`).join(', ');
}

function factsText(facts) {
  return (facts ?? []).map((m) => (typeof m === 'string' ? m : m.fact ?? (m.condition ? `(${m.condition})` : JSON.stringify(m))))
    .map(u.tidy).join('; ');
}

function renderFaults(d) {
  $('fault-list').replaceChildren(...(d.faults ?? []).map((f) =>
    el('li', { 'data-fault': f.id, 'data-state': f.state, text: `#${f.id} ${faultText(f)} · ${f.state}` })));
}

// ----- the instruction dialog ----------------------------------------------------------------

function optionLabel(o) {
  const text = u.tidy(o.text);
  const resolved = typeof o.resolved === 'string' ? u.tidy(o.resolved) : o.resolved == null ? text : u.value(o.resolved);
  return text === resolved ? text : `${text} = ${resolved}`;
}

// The kinds of answer apart, as the operator counts them: "(3 chosen, 1 followed, 1 reviewed)".
function answerParts(a) {
  if (!a?.total) return '';
  const parts = [[a.choices - (a.predicted ?? 0), 'chosen'], [a.predicted, 'followed'],
    [a.confirmations, 'confirmed'], [a.corrections, 'corrected'], [a.reviews, 'reviewed'], [a.undos, 'undone']]
    .filter(([n]) => n > 0).map(([n, what]) => `${n} ${what}`);
  return parts.length ? ` (${parts.join(', ')})` : '';
}

function renderQuestion(q, reason) {
  $('q-title').textContent = q.failure ? 'The action failed — choose how to go on'
    : q.deviations?.length || /deviation|classif/i.test(reason ?? '') ? 'A deviation no rule handles — choose the action'
      : 'No action rule applies — choose the action';
  $('q-op').textContent = `operation ${q.operation + 1}: ${opText(q.op)}`;
  // Why the plan stopped here: the failed action's cause, or the deviation the session found.
  const failure = q.failure ?? doc?.failure;
  $('q-failure').textContent = failure ? failureText(failure) : reason && !/no action rule/i.test(reason) ? u.tidy(reason) : '';
  // A deviation the classification found (a missing object: which, and where it was expected).
  const deviations = (q.deviations ?? []).map((x) => el('li', { class: 'deviation', 'data-object': x.object,
    text: u.tidy(x.text || `${x.object} ${x.kind}${x.expected_location ? `, expected at ${x.expected_location}` : ''}` +
      `${x.expected_position_m ? ` ${u.mmVec(x.expected_position_m)}` : ''}`) }));
  $('q-why').replaceChildren(...deviations, ...(q.why ?? []).map((w) => el('li', { text: u.tidy(w) })));
  // The action the most similar learned substrategy would take leads the dialog, its parameters
  // filled in; the offers that fit the operation follow, the rest under "more".
  const pred = q.prediction;
  $('q-prediction').hidden = !pred;
  if (pred) $('q-predicted').textContent = `${chosenText(pred.chosen)} — ${pred.substrategy}, rule ${pred.rule}`;
  // Without a prediction, the plausible next step of the operation leads (the server's
  // reading of the symbolic state).
  const sugg = pred ? null : q.suggestion;
  $('q-suggested').hidden = !sugg;
  if (sugg) $('q-suggestion').textContent = `${chosenText(sugg.chosen)} — ${u.tidy(sugg.reason)}`;
  const lead = pred?.chosen ?? sugg?.chosen ?? null;
  renderLastAnswer();
  const offers = [...q.offers].sort((a, b) =>
    (lead ? Number(b.action === lead.action) - Number(a.action === lead.action) : 0) ||
    Number(a.more ?? false) - Number(b.more ?? false));
  const sel = $('action');
  sel.replaceChildren(...offers.map((o) => el('option', { value: o.action, text: o.more ? `${o.action} (more)` : o.action })));
  sel.onchange = () => { hideWarnings(); renderParams(offers.find((o) => o.action === sel.value)); };
  if (offers.length) {
    renderParams(offers[0]);
    if (lead && offers[0].action === lead.action) fillParams(offers[0], lead.params ?? []);
  }
}

const chosenText = (c) => `${c.action}(${(c.params ?? []).map((p) => `${p.name} = ${u.tidy(p.text)}`).join(', ')})`;

// What the last taught action did, when going on confirmed it: the question that follows
// says so, and Undo takes it back.
function renderLastAnswer() {
  const report = doc?.report ?? [];
  const last = report[report.length - 1];
  const by = last ? chosenBy(last) : {};
  $('q-last').textContent = last && by.operator != null && doc?.outcome == null
    ? `last answer: ${u.action(last.action)} → ${last.state}${last.failure ? ` (${failureText(last.failure)})` : ''} · Undo takes it back`
    : '';
}

// Selects the options (or numbers) of a predicted choice's parameters.
function fillParams(offer, params) {
  for (const p of params) {
    const row = $('params').querySelector(`[data-param="${p.name}"]`);
    const spec = offer.params.find((x) => x.name === p.name);
    if (!row || !spec) continue;
    // A position matches its option whatever the offset; the offset goes into its fields.
    const same = (a, b) => (a?.position && b?.position
      ? a.position.kind === b.position.kind && a.position.of === b.position.of
      : JSON.stringify(a) === JSON.stringify(b));
    const i = spec.options.findIndex((o) => same(o.value, p.value));
    const select = row.querySelector('select');
    if (i >= 0) {
      select.value = String(i);
      const offset = p.value?.position?.offset_m;
      if (offset && spec.offset_allowed) {
        ['x', 'y', 'z'].forEach((a, k) => { row.querySelector(`.offset-${a}`).value = String(Math.round(offset[k] * 1000)); });
      }
    } else if (p.value?.number != null && spec.number_allowed) {
      select.value = 'number';
      row.querySelector('input.number').value = String(p.value.number);
    }
  }
}

function renderParams(offer) {
  $('q-summary').textContent = u.tidy(offer.summary ?? '');
  const box = $('params');
  box.replaceChildren();
  for (const p of offer.params) {
    const row = el('div', { class: 'param', 'data-param': p.name });
    const sel = el('select', { name: p.name });
    if (!p.required) sel.append(el('option', { value: '', text: '(none)' }));
    p.options.forEach((o, i) => sel.append(el('option', { value: String(i), text: optionLabel(o) })));
    if (p.number_allowed) sel.append(el('option', { value: 'number', text: 'number…' }));
    row.append(el('label', { text: `${p.name}${p.required ? '' : ' (optional)'} ` }), sel);
    if (p.number_allowed) {
      row.append(el('input', { class: 'number', type: 'number', step: 'any', size: 6 }));
      if (p.unit) row.append(` ${p.unit}`);
    }
    if (p.offset_allowed) {
      row.append(' offset mm ');
      for (const axis of ['x', 'y', 'z']) {
        row.append(el('input', { class: `offset-${axis}`, type: 'number', step: '1', value: '0', size: 5, title: `${axis} / mm in the object's frame` }));
      }
    }
    box.append(row);
  }
  box.oninput = hideWarnings;
  box.onchange = hideWarnings;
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
      value.position.offset_m = ['x', 'y', 'z'].map((a) => (Number(row.querySelector(`.offset-${a}`).value) || 0) / 1000);
    }
    params.push({ name: p.name, value });
  }
  return params;
}

function renderOutcome(o) {
  const params = (o.chosen?.params ?? []).map((p) => `${p.name} = ${u.tidy(p.text ?? JSON.stringify(p.value))}`).join(', ');
  const b = o.batch ?? {};
  const why = b.reason ?? b.detail;
  $('o-action').textContent = `${o.chosen?.action ?? u.actionKind(o.executed)}(${params}) → ${b.state}${why ? ` (${u.tidy(why)})` : ''}`;
  $('o-failure').textContent = o.failure ? failureText(o.failure) : '';
  $('o-class').replaceChildren(...(o.classification?.length ? o.classification.map((f) =>
    el('li', { text: `${f.subject}.${f.attribute} = ${u.value(f.value)}` })) : [el('li', { class: 'dim', text: 'no state change' })]));
  $('corrections').replaceChildren();
}

function addCorrection() {
  $('corrections').append(el('div', { class: 'correction' },
    el('input', { class: 'c-subject', placeholder: 'subject', size: 10 }), '.',
    el('input', { class: 'c-attribute', placeholder: 'attribute', size: 10 }), ' = ',
    el('input', { class: 'c-value', placeholder: 'value', size: 14 })));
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
      $(id).replaceChildren(...(p.class_options?.[role] ?? []).map((c) => el('option', { value: c, text: c })));
      $(id).value = p.level?.[role];
    }
  }
  renderFindings(p.findings ?? []);
  // Which hand-written rules the learned ones would win over (learned rules take precedence):
  // `overrides` is [rule, [hand-written rules]] per new rule that overrides any.
  const overrides = (p.overrides ?? []).filter(([, o]) => o?.length);
  $('overrides').replaceChildren(...overrides.map(([name, o]) => el('div', { 'data-rule': name },
    el('code', { text: name }), ` overrides ${o.join(', ')}`)));
  $('review-summary').replaceChildren(...reviewSummary(p, overrides).map((t) => el('li', { text: t })));
  $('rules-count').textContent = String((p.rules ?? []).length);
  $('rules-text').textContent = p.text ?? '';
  $('dot').textContent = p.graph?.dot ?? '';
  $('graph').replaceChildren(p.graph ? drawGraph({ demonstration: p.demonstration, ...p.graph }) : '');
}

/** The review in a few lines: how many rules of which kinds, for which classes, what they
 * override, what the checks found. */
function reviewSummary(p, overrides) {
  const rules = p.rules ?? [];
  const kinds = {};
  for (const r of rules) {
    const k = /\bkind\s+(\w+)/.exec(r.text)?.[1] ?? 'other';
    kinds[k] = (kinds[k] ?? 0) + 1;
  }
  const kindText = Object.entries(kinds).map(([k, n]) => `${n} ${k}`).join(', ');
  const op = p.operation ? `${p.operation.operator}, ${p.operation.gripped}, ${p.operation.target}` : '';
  const lines = [
    `${plural(rules.length, 'rule')} (${kindText}) from ${op || 'this demonstration'}, for ?g of class ${p.level?.gripped ?? '?'} and ?t of class ${p.level?.target ?? '?'}`,
  ];
  const over = [...new Set(overrides.flatMap(([, o]) => o))];
  lines.push(over.length
    ? `they take precedence over ${plural(over.length, 'hand-written rule')}: ${over.join(', ')}`
    : 'they override no hand-written rule');
  const findings = p.findings ?? [];
  const count = (k) => findings.filter((f) => f.kind === k).length;
  const conflicts = count('conflict') + count('possible_conflict');
  const rest = findings.length - conflicts;
  lines.push(conflicts
    ? `${plural(conflicts, 'conflict')} with the rule base: Accept is refused until resolved (below)`
    : `no conflicts${rest ? `; ${plural(rest, 'other finding')} (redundant, mergeable or subsuming) below` : ', redundancies or merges'}`);
  if (p.followed?.length) lines.push(`${plural(p.followed.length, 'followed rule')} lifted to these classes replace their originals`);
  if (p.unseen?.length) lines.push(`${plural(p.unseen.length, 'situation')} the demonstration never showed in which a new rule would fire`);
  return lines;
}

// ----- asking before pointless or unsafe answers ---------------------------------------------

let pendingChoice = null;

function hideWarnings() {
  pendingChoice = null;
  $('q-warnings').hidden = true;
}

/** The choice in the dialog, checked with the server first: what the model says against it is
 * asked about (Execute anyway, or change the answer); nothing against it executes at once. */
async function execute() {
  const offer = doc.question.offers.find((o) => o.action === $('action').value);
  const choice = { action: offer.action, params: chosenParams(offer) };
  const body = { ...choice };
  if (operator()) body.operator = operator();
  const checked = await send(`/api/sessions/${doc.session}/check`, body);
  if (!checked) return;
  if (checked.warnings?.length) {
    pendingChoice = choice;
    $('q-warning-list').replaceChildren(...checked.warnings.map((w) => el('li', { 'data-kind': w.kind, text: u.tidy(w.message) })));
    $('q-warnings').hidden = false;
    $('execute-cancel').focus({ preventScroll: true });
    return;
  }
  await choose(choice);
}

function choose(choice) {
  hideWarnings();
  return command('choose', { ...choice, go_on: $('go-on').checked });
}

function hideAbortConfirm() {
  $('abort-confirm').hidden = true;
}

// ----- opening sessions ----------------------------------------------------------------------

function shown(d) {
  if (!d) return;
  doc = null;
  $('accepted-note').hidden = true;
  hideAbortConfirm();
  render(d);
  connect(d.session);
  // The embedded viewer follows the session shown: its recording is named after it.
  document.dispatchEvent(new CustomEvent('wismo:session-shown', { detail: { name: d.name } }));
  // The address names the session: a reload, or a link to a colleague, opens it again.
  const q = new URLSearchParams(location.search);
  q.delete('resume');
  q.set('session', d.session);
  history.replaceState(null, '', `${location.pathname}?${q}${location.hash}`);
}

/** Opens session `id` (a number) to watch or drive; a name is an interrupted session to resume. */
export async function open(id) {
  if (!/^\d+$/.test(id)) return resume(id);
  const res = await fetch(`/api/sessions/${encodeURIComponent(id)}`);
  const d = await res.json().catch(() => ({ error: `HTTP ${res.status}` }));
  if (!res.ok) { showError(d.error ?? `HTTP ${res.status}`); return; }
  showError('');
  shown(d);
}

// Resumes an interrupted session (a log without an end) by its name; the operator takes control.
async function resume(name) {
  const out = await send('/api/plans', { resume: name, operator: operator() });
  if (!out) return;
  shown(isDocument(out.snapshot) ? out.snapshot : await (await fetch(`/api/sessions/${out.session}`)).json());
}

function ruleSet() {
  if (!$('rules-subset').checked) return null;
  return ruleSetNames();
}

async function start() {
  const q = new URLSearchParams();
  q.set('run', String(!$('start-paused').checked));
  if (operator()) q.set('operator', operator());
  if (world?.name) q.set('world', world.name);
  const rules = ruleSet();
  if (rules) {
    if (!rules.length) { showError('choose at least one rule file or folder, or the whole library'); return; }
    q.set('rules', rules.join(','));
  }
  const out = await send(`/api/plans?${q}`, $('plan-text').value, { type: 'text/plain' });
  if (!out) return;
  shown(isDocument(out.snapshot) ? out.snapshot : await (await fetch(`/api/sessions/${out.session}`)).json());
  refreshSessions();
}

// ----- the list of sessions ------------------------------------------------------------------

async function refreshSessions() {
  try {
    const res = await fetch('/api/sessions');
    if (!res.ok) return;
    const list = await res.json();
    $('session-list').replaceChildren(...(list.sessions ?? []).map((s) => el('li', { 'data-session': s.session, 'data-state': s.state },
      el('button', { class: 'open', text: 'Open', onclick: () => open(String(s.session)) }),
      ` #${s.session} ${opText(s.current_operation) || (s.plan ?? []).join('; ') || plural(s.operations, 'operation')} · ${s.state}` +
      (s.controller ? ` · ${s.controller}` : '') + (s.rules ? ` · ${s.rules.join(', ')}` : ''))));
    $('interrupted-list').replaceChildren(...(list.interrupted ?? []).map((s) => el('li', { 'data-resume': s.name },
      el('button', { class: 'resume', text: 'Resume', onclick: () => open(s.name) }),
      ` ${s.name} · ${(s.plan ?? []).join('; ')} · interrupted`)));
    if (!list.sessions?.length && !list.interrupted?.length) $('session-list').append(el('li', { class: 'dim', text: 'no sessions yet' }));
    document.body.dataset.sessions = String(list.sessions?.length ?? 0);
  } catch { /* the next poll tries again */ }
}

// ----- set-up --------------------------------------------------------------------------------

async function setupRuleChoices() {
  // The library's names: the hand-written folder, each of its files, the learned folder.
  let files = [];
  try {
    const res = await fetch('/api/rules');
    if (res.ok) files = (await res.json()).files ?? [];
  } catch { /* the whole library is still there to choose */ }
  const base = (f) => f.split(/[\\/]/).pop();
  const names = ['rules/handling', ...files.filter((f) => f.origin !== 'learned').map((f) => `rules/handling/${base(f.file)}`), 'rules/learned'];
  // The choice is kept in the browser, so coming back to the page keeps it.
  let kept = null;
  try { kept = JSON.parse(localStorage.getItem(RULE_CHOICE_KEY) ?? 'null'); } catch { kept = null; }
  const save = () => {
    try {
      localStorage.setItem(RULE_CHOICE_KEY, JSON.stringify({ subset: $('rules-subset').checked, rules: ruleSetNames() }));
    } catch { /* private mode: the choice lasts as long as the page */ }
  };
  $('rule-choices').replaceChildren(...[...new Set(names)].map((n) => el('label', { class: 'rule-choice' },
    el('input', { type: 'checkbox', value: n, onchange: () => { $('rules-subset').checked = true; save(); } }), ` ${n.replace(/^rules\/handling\//, '')}`)));
  if (kept?.subset && Array.isArray(kept.rules)) {
    for (const c of $('rule-choices').querySelectorAll('input')) c.checked = kept.rules.includes(c.value);
    $('rules-subset').checked = true;
  }
  for (const radio of document.querySelectorAll('input[name="rule-set"]')) radio.addEventListener('change', save);
  $('rules-subset').addEventListener('change', save);
}

const RULE_CHOICE_KEY = 'wismo.rule-set';
const GO_ON_KEY = 'wismo.go-on';

/** After Accept: where the rules went, and how to take them back. */
function showAccepted(report) {
  const note = $('accepted-note');
  const files = report.files ?? [];
  const undo = el('button', { id: 'undo-accept', text: 'Undo this accept' });
  undo.onclick = async () => {
    const q = operator() ? `?by=${encodeURIComponent(operator())}` : '';
    const out = await send(`/api/rules/undo-accept${q}`, {});
    if (out) note.replaceChildren(`The accept is undone: its ${plural(report.installed.length, 'rule')} are gone from the library, any rules it replaced are back.`);
  };
  note.replaceChildren(
    `${plural(report.installed.length, 'rule')} saved in `,
    ...files.flatMap((f, i) => [i ? ', ' : '', el('code', { text: f })]),
    '. Every session uses them from its next step. ',
    undo, ' or manage them on the ', el('a', { href: 'rules.html', text: 'rules page' }), '.');
  note.hidden = false;
}

/** The rule files and folders ticked. */
function ruleSetNames() {
  return [...$('rule-choices').querySelectorAll('input:checked')].map((c) => c.value);
}

function setupFaults() {
  const kind = $('fault-kind');
  // Movable objects first: they slip, go missing or are displaced; any object can anchor an obstacle.
  const objects = [...(world?.objects ?? [])].sort((a, b) => Number(!!a.fixed) - Number(!!b.fixed)).map((o) => o.name);
  $('fault-object').replaceChildren(...objects.map((n) => el('option', { value: n, text: n })));
  const show = () => {
    $('fault-offset').hidden = kind.value !== 'displaced' && kind.value !== 'obstacle';
    $('fault-size').hidden = kind.value !== 'obstacle';
  };
  kind.onchange = show;
  show();
  $('fault-arm').onclick = async () => {
    const body = { kind: kind.value, object: $('fault-object').value };
    const offset = ['dx', 'dy', 'dz'].map((a) => (Number($(`fault-${a}`).value) || 0) / 1000);
    if (kind.value === 'displaced') body.offset_m = offset;
    if (kind.value === 'obstacle') {
      // A box of its own name, centred at the chosen object plus the offset (world frame).
      const edge = (Number($('fault-edge').value) || 80) / 1000;
      const at = (world?.objects ?? []).find((o) => o.name === body.object)?.pose?.position_m ?? [0, 0, 0];
      body.object = `fault_box_${(doc?.faults?.length ?? 0) + 1}`;
      body.size_m = [edge, edge, edge];
      body.position_m = at.map((x, i) => x + offset[i]);
    }
    const out = await command('faults', body);
    if (out && !isDocument(out) && doc) open(String(doc.session));
  };
}

/** The world a new session runs in (`loaded`, a `GET /api/world` document): its plans to
 * choose from and its objects for faults. */
export function setSessionWorld(loaded) {
  world = loaded;
  const pick = $('plan-pick');
  pick.replaceChildren(el('option', { value: '', text: '(type a plan)' }),
    ...(world?.plans ?? []).map((p) => el('option', { value: p.name, text: `${p.name} (${p.operations.length})` })));
  setupFaults();
}

/** Wires the session view; `loaded` is the world of the server. */
export async function setupSession(loaded) {
  world = loaded;
  $('create').onclick = start;
  $('open').onclick = () => open($('open-id').value.trim());
  $('operator').oninput = () => renderButtons();
  for (const c of ['control', 'release', 'step', 'run', 'pause', 'undo', 'reject', 'follow']) {
    $(c).onclick = () => command(c);
  }
  // Abort asks first: it ends the session for good.
  $('abort').onclick = () => {
    $('abort-question').textContent = `Abort session ${doc?.session}? It ends for good where it stands${doc?.state === 'reviewing' ? ', and the proposed rules are not saved' : ''}.`;
    $('abort-confirm').hidden = false;
    $('abort-no').focus({ preventScroll: true });
  };
  $('abort-yes').onclick = async () => { hideAbortConfirm(); await command('abort'); };
  $('abort-no').onclick = hideAbortConfirm;
  $('execute').onclick = execute;
  $('execute-anyway').onclick = () => { if (pendingChoice) choose(pendingChoice); };
  $('execute-cancel').onclick = hideWarnings;
  // Going on when the outcome is as meant is kept in the browser, like the rule set.
  try {
    const kept = localStorage.getItem(GO_ON_KEY);
    if (kept !== null) $('go-on').checked = kept === 'true';
  } catch { /* private mode */ }
  $('go-on').onchange = () => { try { localStorage.setItem(GO_ON_KEY, String($('go-on').checked)); } catch { /* private mode */ } };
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
    const out = await command('preview', levels());
    const p = out?.proposal ?? (out?.text !== undefined ? out : null);
    if (p) renderProposal(p, true);
  };
  $('level-g').onchange = preview;
  $('level-t').onchange = preview;
  $('accept').onclick = async () => {
    const out = await command('accept', { ...levels(), merge: $('merge').checked, replace_learned: $('replace').checked });
    const report = (isDocument(out) ? out : out?.snapshot)?.last_accept;
    if (report) showAccepted(report);
  };

  $('plan-pick').onchange = () => {
    const p = (world?.plans ?? []).find((x) => x.name === $('plan-pick').value);
    if (p) $('plan-text').value = p.operations.map((o) => o.join(', ')).join('\n');
  };
  setSessionWorld(world);
  renderButtons();
  await setupRuleChoices();
  await refreshSessions();
  setInterval(refreshSessions, 2000);

  // Old links of the teach-in page work here: ?session=N watches, ?resume=NAME resumes.
  const query = new URLSearchParams(location.search);
  if (query.get('operator')) $('operator').value = query.get('operator');
  const watch = query.get('session') ?? query.get('resume');
  if (watch) { $('open-id').value = watch; await open(watch); }
}
