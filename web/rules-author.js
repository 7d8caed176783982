// Authoring knowledge on the rules page: a learned rule's text edited with live diagnostics
// and the review's checks before it is saved (PUT /api/rules/{name}, `check_only` while
// typing: a text that does not parse shows its file:line:col, a conflict shows both rules),
// and task operators declared in the rule language (GET and POST /api/operators): a new verb
// is checked like a rule file and can be planned and taught at once.
import { $, el } from './dom.js';

/** A JSON request whose refusal keeps its body (the page shows `diagnostics` and `conflicts`). */
async function send(method, path, body) {
  const res = await fetch(path, {
    method, headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
  });
  const out = await res.json().catch(() => ({ error: `not JSON (HTTP ${res.status})` }));
  return { ok: res.ok, status: res.status, body: out };
}

function findingsView(list, title) {
  if (!list?.length) return '';
  return el('div', { class: 'findings' }, el('p', {}, title),
    ...list.map((f) => el('div', { class: `finding ${f.kind}`, 'data-kind': f.kind },
      el('p', {}, `${f.kind}: ${f.new_rule} and ${f.existing_learned ? 'learned' : 'hand-written'} rule ${f.existing_rule}`),
      el('div', { class: 'pair' },
        el('pre', { class: 'source new' }, f.new_text),
        el('pre', { class: 'source existing' }, f.existing_text)))));
}

let editing = null; // the rule open in the editor
let timer = null;
let onSaved = () => {};

// The answer to a check or a save, shown under the editor.
function showVerdict(r, saved) {
  const box = $('edit-verdict');
  box.dataset.status = String(r.status);
  if (r.ok) {
    box.className = 'ok';
    box.replaceChildren(el('p', {}, saved ? `Saved ${r.body.rule}; every session uses it from its next action.`
      : 'The text loads and conflicts with no other rule.'),
    findingsView(r.body.findings, 'The review found:'));
    return;
  }
  box.className = 'error';
  box.replaceChildren(el('p', {}, r.body.error ?? `HTTP ${r.status}`),
    r.body.diagnostics?.length ? el('pre', { class: 'diagnostics' }, r.body.diagnostics.join('\n')) : '',
    findingsView(r.body.conflicts, 'It conflicts with:'));
}

async function check() {
  if (!editing) return;
  const r = await send('PUT', `/api/rules/${encodeURIComponent(editing)}`, { text: $('edit-text').value, check_only: true });
  showVerdict(r, false);
  document.body.dataset.editChecked = String(r.status);
}

/** Opens the editor on a learned rule's text. */
export function editRule(rule) {
  editing = rule.name;
  $('edit-title').textContent = `Edit ${rule.name} (${rule.file}:${rule.line})`;
  $('edit-text').value = rule.source;
  $('edit-verdict').replaceChildren();
  $('rule-editor').hidden = false;
  $('edit-text').focus();
  check();
}

/** Sets the editor and the operators panel up; `saved` runs after a change was saved. */
export function initAuthoring(saved) {
  onSaved = saved;
  $('edit-text').addEventListener('input', () => {
    clearTimeout(timer);
    timer = setTimeout(check, 300);
  });
  $('edit-save').addEventListener('click', async () => {
    const r = await send('PUT', `/api/rules/${encodeURIComponent(editing)}`, { text: $('edit-text').value });
    showVerdict(r, true);
    document.body.dataset.editSaved = String(r.status);
    if (r.ok) await onSaved(`edited ${editing}`);
  });
  $('edit-close').addEventListener('click', () => { $('rule-editor').hidden = true; editing = null; });
  $('operator-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const r = await send('POST', '/api/operators', { text: $('operator-text').value });
    const box = $('operator-verdict');
    box.dataset.status = String(r.status);
    if (r.ok) {
      box.className = 'ok';
      box.textContent = `Declared ${r.body.name}: plans may use it now (${r.body.origin}).`;
      await loadOperators();
      await onSaved(`declared ${r.body.name}`);
    } else {
      box.className = 'error';
      box.replaceChildren(el('p', {}, r.body.error ?? `HTTP ${r.status}`),
        r.body.diagnostics?.length ? el('pre', { class: 'diagnostics' }, r.body.diagnostics.join('\n')) : '');
    }
  });
  return loadOperators();
}

/** Lists the declared operators. */
export async function loadOperators() {
  const res = await fetch('/api/operators');
  const list = await res.json();
  $('operators').tBodies[0].replaceChildren(...list.map((o) => el('tr', { 'data-operator': o.name },
    el('td', { class: 'mono' }, o.name),
    el('td', {}, o.summary),
    el('td', { class: 'mono small' }, o.roles.map((r) => `${r.role} ${r.variable} isa ${r.class}`).join(', ')),
    el('td', { class: 'mono small' }, o.goal.join(', ')),
    el('td', { class: 'mono small' }, o.checks.join(', ')),
    el('td', { class: 'small' }, `${o.source}, ${o.origin}`))));
  document.body.dataset.operators = String(list.length);
}
