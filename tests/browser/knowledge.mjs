// Knowledge authoring and debugging on the rules page, in headless Debian Chromium, against a
// server where `put, probe_1, freezer` was taught (tests/knowledge_browser.rs sets that up).
// A person, with the page only (sessions are started over REST, as a script driving the
// workbench would):
//   1. edits a learned rule to a text that conflicts with another: refused, both rules shown;
//      then to a valid text: saved;
//   2. disables a hand-written rule: the next session on the hand-written rules asks where it
//      applied; enables it again;
//   3. sets a breakpoint on a rule of a plan session: the page shows the pause, the agenda lists
//      the rule first, and the waiting activations then fire in the listed relative order;
//   4. follows a session of `put, probe_2, freezer` on the learned rules step by step in the
//      substrategy graph of the taught demonstration: the highlighted node is, at each step,
//      the situation the server places the session in, through every situation of the graph.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/knowledge.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const step = (msg) => console.log(`knowledge: ${msg}`);
const headers = { 'Content-Type': 'application/json', Authorization: `Bearer ${token}` };
const api = async (path, method = 'GET', body) => {
  const res = await fetch(new URL(path, url), { method, headers, body: body && JSON.stringify(body) });
  return { status: res.status, body: await res.json().catch(() => null) };
};
const get = async (path) => (await api(path)).body;

async function settled(id) {
  for (let i = 0; i < 1200; i++) {
    const d = await get(`/api/sessions/${id}`);
    if (d.state !== 'running' && !(d.state === 'paused' && d.driving === 'run')) return d;
    await new Promise((r) => setTimeout(r, 100));
  }
  throw new Error(`session ${id} did not settle`);
}

async function plan(text, rules, run = false) {
  const ops = text.map(([operator, gripped, target]) => ({ operator, gripped, target }));
  const r = await api('/api/plans', 'POST', { operations: ops, rules, run });
  assert.equal(r.status, 201, JSON.stringify(r.body));
  return r.body.session;
}

const browser = await launch({ width: 1800, height: 1100 });
try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  const open = async (query = '') => {
    await page.goto(`${new URL(`/rules.html${query}`, url).href}#token=${token}`);
    await page.waitForSelector('body[data-ready]');
    assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#status'));
  };
  await open();

  // ----- 1. Edit a learned rule -----
  const rules = (await get('/api/rules')).rules;
  const learned = rules.filter((r) => r.origin === 'learned' && r.kind === 'action');
  const actionOf = (r) => /then action (\w+)/.exec(r.source)?.[1];
  const a = learned.find((r) => learned.some((b) => actionOf(b) !== actionOf(r)));
  const b = learned.find((r) => actionOf(r) !== actionOf(a));
  assert.ok(a && b, 'two learned action rules with different actions');
  // A's name and action on B's conditions: both apply in B's situation, choosing differently.
  const conflicting = b.source.replace(`rule ${b.name} `, `rule ${a.name} `)
    .replace(`then action ${actionOf(b)}`, `then action ${actionOf(a)}`);
  const row = page.locator(`#rules tr[data-rule="${a.name}"]`);
  await row.locator('button.edit').click();
  await page.waitForSelector('#rule-editor:not([hidden])');
  assert.equal(await page.inputValue('#edit-text'), a.source);
  await page.waitForFunction(() => document.body.dataset.editChecked === '200');
  await page.fill('#edit-text', conflicting);
  await page.waitForFunction(() => document.getElementById('edit-verdict').dataset.status === '409', null, { timeout: 30000 });
  const shown = await page.$$eval('#edit-verdict .finding.conflict pre', (p) => p.map((x) => x.textContent));
  assert.ok(shown.length >= 2, 'both rules shown');
  assert.ok(shown[0].includes(`rule ${a.name}`) && shown[1].includes(`rule ${b.name}`), shown.join('\n---\n'));
  await page.click('#edit-save');
  await page.waitForFunction(() => document.body.dataset.editSaved === '409');
  assert.equal((await get('/api/rules')).rules.find((r) => r.name === a.name).source, a.source, 'refused: unchanged');
  // A text that does not parse: its file:line:col, live.
  await page.fill('#edit-text', a.source.replace('then action', 'then actoin'));
  await page.waitForFunction(() => document.getElementById('edit-verdict').dataset.status === '400', null, { timeout: 30000 });
  assert.match(await page.textContent('#edit-verdict'), /rules\/learned\/[\w.]+:\d+:\d+/);
  // A valid edit: one more salience, saved (and listed so).
  const salience = Number(/salience (\d+)/.exec(a.source)?.[1] ?? 0);
  const edited = /salience \d+/.test(a.source)
    ? a.source.replace(/salience \d+/, `salience ${salience + 1}`)
    : a.source.replace(/kind action/, 'kind action salience 1');
  await page.fill('#edit-text', edited);
  await page.waitForFunction(() => document.getElementById('edit-verdict').dataset.status === '200', null, { timeout: 30000 });
  await page.click('#edit-save');
  await page.waitForFunction(() => document.body.dataset.editSaved === '200');
  const saved = (await get('/api/rules')).rules.find((r) => r.name === a.name);
  assert.match(saved.source, new RegExp(`salience ${salience + 1}\\b`), saved.source);
  await page.screenshot({ path: join(outDir, 'knowledge-edit.png') });
  await page.click('#edit-close');
  step(`learned rule ${a.name}: a conflict with ${b.name} refused with both shown, a bad text at file:line:col, a valid edit saved`);

  // ----- 2. Disable a hand-written rule -----
  const hand = ['rules/handling'];
  const pickRow = page.locator('#rules tr[data-rule="pick_approach"]');
  await pickRow.locator('button.toggle').click();
  await page.waitForSelector('#rules tr[data-rule="pick_approach"][data-enabled="false"]');
  const asking = await settled(await plan([['put', 'probe_3', 'freezer']], hand, true));
  assert.equal(asking.state, 'needs_instruction', JSON.stringify(asking.question));
  assert.equal(asking.actions, 0, 'asked before the first action, where pick_approach applied');
  await page.locator('#rules tr[data-rule="pick_approach"] button.toggle').click();
  await page.waitForSelector('#rules tr[data-rule="pick_approach"][data-enabled="true"]');
  const runs = await settled(await plan([['put', 'probe_3', 'freezer']], hand, true));
  assert.equal(runs.state, 'completed', runs.reason);
  step('a hand-written rule disabled on the page: the next session asked at its first action; enabled, it runs');

  // ----- 3. A breakpoint on a rule -----
  const id = await plan([['put', 'probe_3', 'freezer']], hand);
  await open(`?session=${id}`);
  await page.waitForFunction((s) => document.getElementById('debug-session').value === String(s), id);
  await page.selectOption('#bp-kind', 'rule');
  await page.fill('#bp-name', 'pick_grip');
  await page.click('#bp-add');
  await page.waitForSelector('#breakpoints li[data-name="pick_grip"]');
  await page.click('#debug-run');
  await page.waitForFunction(() => document.body.dataset.breakpointHit === 'rule:pick_grip', null, { timeout: 120000 });
  assert.match(await page.textContent('#debug-state'), /paused.*breakpoint on rule pick_grip/);
  assert.equal(await page.getAttribute('#agenda tbody tr:first-child', 'data-rule'), 'pick_grip');
  const listed = await page.$$eval('#agenda tbody tr:not(.held-back)', (rows) => rows.map((r) => r.dataset.rule));
  const before = (await get(`/api/sessions/${id}/firings?limit=10000`)).total;
  await page.screenshot({ path: join(outDir, 'knowledge-breakpoint.png') });
  await page.click('#debug-continue-clear');
  await page.waitForFunction(() => document.body.dataset.breakpointHit === '' && document.body.dataset.debugState === 'paused');
  assert.equal(await page.locator('#breakpoints li[data-name]').count(), 0, 'cleared');
  const fired = (await get(`/api/sessions/${id}/firings?limit=10000`)).firings.slice(before).map((f) => f.rule);
  assert.equal(fired[0], 'pick_grip', fired.join(' '));
  let at = 0;
  for (const f of fired) {
    const p = listed.indexOf(f, at);
    if (p >= 0) at = p + 1;
    else assert.ok(!listed.slice(0, at).includes(f), `${f} fired out of the listed order ${listed} (fired ${fired})`);
  }
  step(`a breakpoint on pick_grip paused session ${id}; ${fired.length} firings followed in the agenda's order`);

  // ----- 4. The live highlight follows a stepped session -----
  const demos = (await get('/api/rules')).demonstrations;
  assert.ok(demos.length > 0);
  const demo = demos[0];
  const graph = await get(demo.graph_url);
  const live = await plan([['put', 'probe_2', 'freezer']], ['rules/handling/classify.rules', 'rules/learned']);
  await open(`?session=${live}&demonstration=${encodeURIComponent(demo.id)}`);
  await page.waitForSelector('body[data-graph="ready"]', { timeout: 120000 });
  const seen = [];
  for (let n = 0; n < 40; n++) {
    const version = await page.evaluate(() => document.body.dataset.debugVersion);
    const where = await get(`/api/sessions/${live}/situation?demonstration=${encodeURIComponent(demo.id)}`);
    await page.waitForFunction((node) => document.body.dataset.liveNode === (node ?? 'none'), where.node, { timeout: 30000 })
      .catch(async (e) => {
        const note = await page.textContent('#live-note');
        const shownNode = await page.evaluate(() => document.body.dataset.liveNode);
        throw new Error(`step ${n}: the server places the session in ${JSON.stringify(where)}; the page shows ${shownNode} (${note}): ${e.message}`);
      });
    const highlighted = await page.$$eval('#graph g.node.live', (g) => g.map((x) => x.dataset.node));
    assert.deepEqual(highlighted, where.node ? [where.node] : [],
      `step ${n}: ${await page.evaluate(() => document.getElementById('live-note').textContent + ' | ' + [...document.querySelectorAll('#graph g.node')].map((g) => `${g.dataset.node}:${g.getAttribute('class')}`).join(' '))}`);
    if (where.node && seen.at(-1) !== where.node) seen.push(where.node);
    const d = await get(`/api/sessions/${live}`);
    if (d.state !== 'paused') {
      assert.equal(d.state, 'completed', d.reason);
      break;
    }
    await page.click('#debug-step');
    await page.waitForFunction((v) => document.body.dataset.debugVersion !== v, version, { timeout: 120000 });
  }
  const all = graph.nodes.map((x) => x.id);
  assert.deepEqual([...new Set(seen)].sort(), [...all].sort(), `every situation highlighted: ${seen}`);
  await page.screenshot({ path: join(outDir, 'knowledge-live-graph.png') });
  step(`the graph of ${demo.id} highlighted ${seen.join(' → ')} while the session ran on the learned rules`);
  assert.deepEqual(errors, [], 'no page errors');
} finally {
  await browser.close();
}
