// One session runtime, end to end, in headless Debian Chromium (run by tests/session_browser.rs):
//
// 1. `put, probe_1, freezer` is submitted over REST with the classification rules and the
//    (empty) learned folder as its rule set: no action rule applies, the session stops needing
//    instruction. ada finds it in the workbench's list of sessions, opens it, takes control and
//    teaches it in the instruction dialog that opened where the plan stopped — each answer read
//    off the situation the page shows (operator.mjs), not off the rule files — and accepts. The
//    *same* session then completes.
// 2. `put, probe_2, freezer_b` over REST on the same rule set completes with no question, every
//    action chosen by a learned rule; opened on the page, its report says so.
// 3. The same plan on the default (whole) library completes on the learned rules too: every
//    action of its report was chosen by a learned rule, none by a hand-written one.
// 4. The rules page shows the learned rules with their firing counts; ada deletes the
//    demonstration there.
// 5. The next REST plan on the teaching rule set needs instruction again. ada arms a fault for
//    it from the page (an object displaced by an offset in mm) and aborts it.
//
// Screenshots: $WISMO_OUTPUT_DIR/session-*.png.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/session.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { operatorAt, sessionOf, settledOverRest, stateOf } from './operator.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
const withToken = (u) => (token ? `${u}#token=${token}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`session: ${m}`);
const shot = (page, name) => page.screenshot({ path: join(outDir, `session-${name}.png`), fullPage: true });
const { press, abort, settled, teachUntilReview } = operatorAt(url, { log, shot });

async function api(method, path, body) {
  const res = await fetch(new URL(path, url), {
    method,
    headers: { 'content-type': 'application/json', authorization: `Bearer ${token}` },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  return { status: res.status, json: await res.json().catch(() => null) };
}

// The rule set with no action rules: what a plan needs taught is asked.
const TEACHING = ['rules/handling/classify.rules', 'rules/learned'];

/** Submits `put, g, t` over REST (on `rules`, or the whole library) and waits until it settles. */
async function submit(g, t, rules) {
  const body = { operations: [{ operator: 'put', gripped: g, target: t }] };
  if (rules) body.rules = rules;
  const created = await api('POST', '/api/plans', body);
  assert.equal(created.status, 201, JSON.stringify(created.json));
  assert.equal(typeof created.json.session, 'number', JSON.stringify(created.json));
  assert.doesNotMatch(JSON.stringify(created.json), /log_path|\/tmp\//, 'no server path in the answer');
  const d = await settledOverRest(url, created.json.session);
  log(`REST put, ${g}, ${t} on ${rules ? rules.join(' + ') : 'the whole library'}: session ${d.session} ${d.state}`);
  return d;
}

const learnedRules = async () => (await api('GET', '/api/rules')).json.rules.filter((r) => r.origin === 'learned');

/** The rule names that chose the actions of a session's report (fails on a taught action). */
function choosers(d) {
  assert.ok(d.report.length >= 9, `a put takes nine actions or more: ${JSON.stringify(d.report)}`);
  return d.report.map((r) => {
    assert.ok(r.chosen_by?.rule, `chosen by a rule: ${JSON.stringify(r)}`);
    return r.chosen_by.rule;
  });
}

const browser = await launch({ width: 1500, height: 1000 });
const errors = [];

try {
  // ----- 1. a REST plan stops needing instruction; ada teaches it on the page ------------------
  const asked = await submit('probe_1', 'freezer', TEACHING);
  assert.equal(asked.state, 'needs_instruction', JSON.stringify(asked.reason));
  assert.equal(asked.controller, null, 'nobody controls a REST session');
  assert.ok(asked.question?.offers?.length > 0, 'the question has offers');
  const id = asked.session;

  // The viewer is tested by workbench.mjs; its software WebGL would starve the 2-core machine.
  const page = await browser.context.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('dialog', (d) => d.accept());
  await page.goto(withToken(new URL('/index.html?viewer=off', url).href));
  await page.waitForSelector('body[data-ready="true"]');
  await page.fill('#operator', 'ada');
  const row = `#session-list li[data-session="${id}"]`;
  await page.waitForSelector(row);
  assert.match(await page.textContent(row), /needs_instruction/);
  await page.click(`${row} button.open`);
  await page.waitForFunction((s) => document.getElementById('status').dataset.session === String(s), id);
  assert.equal(await stateOf(page), 'needs_instruction');
  assert.ok(await page.isVisible('#question'), 'the instruction dialog opens where the plan stopped');
  // Nobody controls it: the answer buttons wait for someone to take control, and say so.
  assert.ok(await page.isDisabled('#execute'), 'Execute needs control');
  assert.match(await page.textContent('#q-control'), /nobody controls the arm: Take control to answer/);
  assert.match(await page.textContent('#q-op'), /operation 1: put, probe_1, freezer/);
  await shot(page, 'opened');
  // Take control, then teach.
  await page.click('#control');
  await page.waitForFunction(() => document.getElementById('status').dataset.controller === 'ada');
  assert.ok(!await page.isDisabled('#execute'), 'the controller may answer');
  const questions = await teachUntilReview(page, 'probe_1', 'freezer');
  assert.equal(questions, 9, 'the hand-written put takes nine actions');
  assert.match(await page.textContent('#rules-text'), /\?g isa probe/);
  assert.ok(await page.$('#graph svg rect'), 'the substrategy graph is drawn');
  await shot(page, 'review');
  assert.equal(await press(page, '#accept', 'reviewing'), 'completed');
  assert.equal(await sessionOf(page), String(id), 'the same session completed');
  const taught = (await api('GET', `/api/sessions/${id}`)).json;
  assert.equal(taught.state, 'completed');
  assert.equal(taught.report.filter((r) => r.chosen_by?.operator === 'ada').length, 9, 'nine actions taught by ada');
  assert.ok((await page.$$('#why li.taught')).length === 9, 'the report lists each taught action');
  await shot(page, 'taught');
  const learned = await learnedRules();
  assert.ok(learned.length > 0, 'the accept wrote learned rules');
  const learnedNames = new Set(learned.map((r) => r.name));
  log(`session ${id} taught with ${questions} questions and completed; ${learned.length} learned rules`);

  // ----- 2. another instance on the same rule set: no question ---------------------------------
  const same = await submit('probe_2', 'freezer_b', TEACHING);
  assert.equal(same.state, 'completed', JSON.stringify(same.reason));
  assert.equal(same.questions, 0);
  for (const rule of choosers(same)) assert.ok(learnedNames.has(rule), `${rule} is learned`);
  // Opened on the page (by number): its report names the learned rule of each action.
  await page.fill('#open-id', String(same.session));
  await page.click('#open');
  await page.waitForFunction((s) => document.getElementById('status').dataset.session === String(s), same.session);
  assert.equal(await settled(page), 'completed');
  const why = await page.$$eval('#why li', (l) => l.map((x) => [x.className, x.textContent]));
  assert.equal(why.length, same.report.length);
  for (const [cls, text] of why) {
    assert.equal(cls, 'auto', text);
    const rule = /— rule (\S+?)(bindings|→)/.exec(text)?.[1];
    assert.ok(learnedNames.has(rule), `${text}: chosen by a learned rule`);
    assert.doesNotMatch(text, /e-\d\d|\d\.\d{5,}|quaternion/, `numbers rounded: ${text}`);
  }
  await shot(page, 'no-question');

  // ----- 3. the whole library: the learned rules win over the hand-written ones ---------------
  const whole = await submit('probe_2', 'freezer_b');
  assert.equal(whole.state, 'completed', JSON.stringify(whole.reason));
  assert.equal(whole.questions, 0);
  assert.ok(whole.rules == null || whole.rules.length > 0);
  const wholeChoosers = choosers(whole);
  for (const rule of wholeChoosers) assert.ok(learnedNames.has(rule), `${rule} (whole library) is learned, not hand-written`);
  const selected = whole.events.filter((e) => e.kind === 'action_selected');
  assert.equal(selected.length, whole.report.length);
  for (const e of selected) assert.ok(learnedNames.has(e.rule), `event: ${JSON.stringify(e)}`);
  log(`whole library: ${wholeChoosers.length} actions, all by learned rules`);

  // ----- 4. the rules page: learned rules with firing counts; delete the demonstration --------
  const rules = (await api('GET', '/api/rules')).json;
  await page.goto(withToken(new URL('/rules.html', url).href));
  await page.waitForSelector('body[data-ready="true"]');
  const shown = rules.rules.filter((r) => r.origin === 'learned');
  assert.equal(await page.locator('#rules tbody tr[data-origin="learned"]').count(), shown.length);
  let firedLearned = 0;
  for (const r of shown) {
    const tr = page.locator(`#rules tr[data-rule="${r.name}"]`);
    assert.equal(await tr.locator('td.fired').textContent(), String(r.fired), r.name);
    assert.match(await tr.locator('td.mono').textContent(), /^rules\/learned\/[^/]+\.rules:\d+$/, 'no server path');
    if (r.overrides?.length) assert.match(await tr.textContent(), new RegExp(`overrides ${r.overrides[0]}`));
    firedLearned += r.fired;
  }
  for (const rule of new Set(wholeChoosers)) {
    assert.ok(shown.find((r) => r.name === rule).fired >= 2, `${rule} fired in both autonomous sessions`);
  }
  assert.doesNotMatch(await page.textContent('body'), /\/tmp\/|\/home\/|\/work\//, 'no server path on the rules page');
  await shot(page, 'rules');
  log(`rules page: ${shown.length} learned rules, ${firedLearned} firings`);
  const demonstration = shown[0].provenance[0].demonstration;
  assert.match(demonstration, new RegExp(`^${taught.name}/op1$`), 'the demonstration is ada\'s session');
  await page.click(`#demonstrations li[data-demonstration="${demonstration}"] button.delete-demonstration`);
  await page.waitForSelector('body[data-learned="0"]');
  assert.match(await page.textContent('#changed'), /delete demonstration/);
  assert.equal((await learnedRules()).length, 0, 'the demonstration\'s rules are gone');
  await shot(page, 'deleted');
  log(`demonstration ${demonstration} deleted on the rules page`);

  // ----- 5. the teaching rule set needs instruction again ------------------------------------
  const again = await submit('probe_2', 'freezer_b', TEACHING);
  assert.equal(again.state, 'needs_instruction', JSON.stringify(again.reason));
  await page.goto(withToken(new URL(`/index.html?session=${again.session}&operator=ada&viewer=off`, url).href));
  await page.waitForSelector('body[data-ready="true"]');
  assert.equal(await stateOf(page), 'needs_instruction');
  await page.click('#control');
  await page.waitForFunction(() => document.getElementById('status').dataset.controller === 'ada');
  // A fault for the next matching action, from the page: probe_2 displaced by 12 mm along x.
  await page.selectOption('#fault-kind', 'displaced');
  await page.selectOption('#fault-object', 'probe_2');
  await page.fill('#fault-dx', '12');
  await page.click('#fault-arm');
  await page.waitForSelector('#fault-list li[data-state="armed"]');
  assert.match(await page.textContent('#fault-list'), /displaced probe_2 by \(12\.0, 0\.0, 0\.0\) mm/);
  const fault = (await api('GET', `/api/sessions/${again.session}`)).json.faults[0];
  assert.equal(fault.kind, 'displaced');
  assert.ok(Math.abs(fault.offset_m[0] - 0.012) < 1e-9, JSON.stringify(fault));
  await shot(page, 'fault-armed');
  assert.equal(await abort(page, 'needs_instruction'), 'aborted');
  log('the next plan on the teaching rule set asked again; a fault armed from the page; aborted');

  const unexpected = errors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED|ERR_CONNECTION_REFUSED/.test(x));
  assert.deepEqual(unexpected, [], 'no page errors');
  console.log('session: 1 passed, 0 failed');
} finally {
  await browser.close();
}
