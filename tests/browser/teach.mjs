// Teach-in through the teach-in page in headless Debian Chromium, from a rule base without
// action rules (run by tests/teach_browser.rs):
//
// 1. ada teaches `put, probe_1, freezer`: every question is answered in the instruction dialog
//    with the offer the hand-written rules (`rules/handling/pick.rules`, `place.rules`) would
//    choose, read off the symbolic state shown on the page. bob watches in a second tab and is
//    refused control.
// 2. Meanwhile bob, in a session of his own started before ada's rules exist, teaches
//    `put, probe_3, freezer_b` but grips with a fixed 12 N. When ada accepts her proposal, bob's
//    review shows the conflict with both rules; his accept is refused and he rejects.
// 3. `put, probe_2, freezer_b` then runs to completion without a question (one Step, then
//    Run), each action shown with the learned rule that selected it; a last session is stepped
//    once and aborted.
//
// Before all that, with WISMO_PHASE=interrupt, carl answers one question of `put, probe_1,
// freezer` and leaves the session asking; the caller then kills the server and starts another
// on the same folders, and the main run first resumes carl's session from its log on the page
// (WISMO_RESUME=<session name>), checks it is where it was acknowledged, and aborts it.
//
// Screenshots go to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ node tests/browser/teach.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';

const url = process.env.WISMO_URL;
// The page takes the access token from the URL's fragment, as a user opens the printed URL.
const withToken = (u) => (process.env.WISMO_TOKEN ? `${u}#token=${process.env.WISMO_TOKEN}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`teach: ${m}`);
const shot = (page, name) => page.screenshot({ path: join(outDir, `teach-${name}.png`), fullPage: true });

// What the hand-written rules would do in this state (pick.rules, place.rules).
function oracle(st, g, t) {
  const at = st['robot.at'], hold = st['gripper.holding'], gs = st['gripper.state'];
  if (hold === 'none') {
    if (at === `place(${t})`) return ['fine_motion', { target: 'pre(?t)' }];
    if (at !== `pre(${g})` && at !== `grip(${g})`) return ['gross_motion', { target: 'pre(?g)' }];
    if (at === `pre(${g})` && gs === 'closed') return ['open_gripper', {}];
    if (at === `pre(${g})`) return ['fine_motion', { target: 'grip(?g)', force_limit_n: '10.0' }];
    if (at === `grip(${g})` && gs === 'open') return ['grip', { force_n: '?g.grip_force_n' }];
  } else if (hold === g) {
    if (at === `grip(${g})`) return ['fine_motion', { target: 'pre(?g)' }];
    if (at === `pre(${t})`) return ['fine_motion', { target: 'place(?t)', offset: [0, 0, -0.03], force_limit_n: '15.0' }];
    if (at === `place(${t})`) return ['open_gripper', {}];
    return ['gross_motion', { target: 'pre(?t)' }];
  }
  throw new Error(`no hand-written answer for ${JSON.stringify(st)}`);
}

const browser = await launch({ width: 1500, height: 1000 });
const { context } = browser;

const errors = [];
async function openPage(operator, query = '') {
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(`${operator}: ${e}`));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(`${operator}: ${m.text()}`); });
  await page.goto(withToken(new URL(`/teach.html${query}`, url).href));
  await page.waitForSelector('body[data-ready="yes"]');
  await page.fill('#operator', operator);
  return page;
}

const stateOf = (page) => page.$eval('#status', (e) => e.dataset.state);
const sessionOf = (page) => page.$eval('#status', (e) => e.dataset.session);

// Waits until the session waits for someone: not running, and not paused while running on.
async function settled(page) {
  try {
    await page.waitForFunction(() => {
      const d = document.getElementById('status').dataset;
      return d.state && d.state !== 'none' && d.state !== 'running' &&
        !(d.state === 'paused' && d.driving === 'run');
    }, null, { timeout: 120000 });
  } catch (e) {
    const why = await page.evaluate(() => [document.getElementById('status').textContent, document.getElementById('error').textContent]);
    const id = await sessionOf(page);
    const server = await (await fetch(new URL(`/api/teach/${id}`, url))).json().catch(() => ({}));
    throw new Error(`session ${id} did not settle: page says ${why.join(' | ')}; server says ${server.state} (${server.driving}) v${server.version}`);
  }
  return stateOf(page);
}

// Clicks `button` and waits for a newer snapshot of the session (or a new session), then for
// it to settle. `from` is the state the click starts from.
async function press(page, button, from) {
  const before = await page.$eval('#status', (e) => e.dataset.version);
  assert.equal(await stateOf(page), from);
  await page.click(button);
  await page.waitForFunction((b) => document.getElementById('status').dataset.version !== b, before);
  return settled(page);
}

async function startSession(page, plan) {
  await page.fill('#plan', plan);
  const prev = await page.$eval('#status', (e) => e.textContent);
  await page.click('#create');
  await page.waitForFunction((p) => document.getElementById('status').textContent !== p, prev);
  assert.equal(await stateOf(page), 'paused', 'a new session waits for Run or Step');
  return press(page, '#run', 'paused');
}

// Answers one question in the dialog; `tweak` may change the hand-written answer, `correct`
// may return corrections ([subject, attribute, value]) of the outcome's classification.
async function answer(page, g, t, n, tweak = (a) => a, correct = () => []) {
  const st = await page.$$eval('#state tr', (rows) => Object.fromEntries(rows.map((r) => [r.dataset.key, r.children[1].textContent])));
  const [action, params] = tweak(oracle(st, g, t));
  log(`${g} question ${n}: robot.at=${st['robot.at']} holding=${st['gripper.holding']} → ${action} ${JSON.stringify(params)}`);
  await page.selectOption('#action', action);
  for (const [name, want] of Object.entries(params)) {
    if (name === 'offset') continue;
    const row = `#params [data-param="${name}"]`;
    if (typeof want === 'number') {
      await page.selectOption(`${row} select`, 'number');
      await page.fill(`${row} input.number`, String(want));
      continue;
    }
    const value = await page.$eval(`${row} select`, (sel, w) =>
      [...sel.options].find((o) => o.textContent === w || o.textContent.startsWith(`${w} =`))?.value, want);
    assert.ok(value !== undefined, `option ${want} for ${name}`);
    await page.selectOption(`${row} select`, value);
    if (name === 'target' && params.offset) {
      for (const [i, a] of ['x', 'y', 'z'].entries()) await page.fill(`${row} .offset-${a}`, String(params.offset[i]));
    }
  }
  await page.click('#execute');
  await page.waitForFunction(() => document.getElementById('status').dataset.state === 'confirming');
  const outcome = await page.$eval('#o-action', (e) => e.textContent);
  assert.match(outcome, new RegExp(`^${action}\\(`), outcome);
  // The sensor batch panel shows what the action level reported.
  const batch = await page.$$eval('#batch tr', (rows) => Object.fromEntries(rows.map((r) => [r.dataset.key, r.children[1].textContent])));
  assert.equal(batch.action, action, JSON.stringify(batch));
  assert.ok(['completed', 'stopped_on_contact'].includes(batch.state), JSON.stringify(batch));
  if (n === 1) await shot(page, `outcome-${g}`);
  const corrections = correct(action, st);
  for (const [i, [subject, attribute, value]] of corrections.entries()) {
    await page.click('#add-correction');
    const row = `#corrections .correction:nth-child(${i + 1})`;
    await page.fill(`${row} .c-subject`, subject);
    await page.fill(`${row} .c-attribute`, attribute);
    await page.fill(`${row} .c-value`, value);
  }
  if (corrections.length) await shot(page, `correction-${g}`);
  return press(page, '#confirm', 'confirming');
}

// Answers questions until the proposal review; returns the number of questions.
async function teachUntilReview(page, g, t, tweak, correct) {
  let asked = 0;
  let s = await stateOf(page);
  while (s === 'asking') {
    asked++;
    if (asked === 1) await shot(page, `question-${g}`);
    assert.ok(asked <= 20, 'too many questions');
    s = await answer(page, g, t, asked, tweak, correct);
  }
  assert.equal(s, 'reviewing', await page.$eval('#error', (e) => e.textContent));
  return asked;
}

try {
main: {
  if (process.env.WISMO_PHASE === 'interrupt') {
    const carl = await openPage('carl', '?viewer=off');
    assert.equal(await startSession(carl, 'put, probe_1, freezer'), 'asking');
    assert.equal(await answer(carl, 'probe_1', 'freezer', 2), 'asking');
    log(`carl's session ${await carl.$eval('#session-name', (e) => e.textContent)} left asking`);
    break main;
  }
  if (process.env.WISMO_RESUME) {
    // Resumed on the page: the taught step replayed, the same question as before the stop.
    const carl = await openPage('carl', `?resume=${process.env.WISMO_RESUME}&operator=carl&viewer=off`);
    assert.equal(await stateOf(carl), 'paused', await carl.$eval('#error', (e) => e.textContent));
    assert.match(await carl.$eval('#status', (e) => e.textContent), /controlled by carl/);
    assert.match(await carl.$eval('#summary', (e) => e.textContent), /answers 2/);
    assert.equal(await press(carl, '#run', 'paused'), 'asking');
    const at = await carl.$eval('#state tr[data-key="robot.at"] td:last-child', (e) => e.textContent);
    assert.equal(at, 'pre(probe_1)');
    await shot(carl, 'resumed');
    assert.equal(await press(carl, '#abort', 'asking'), 'aborted');
    await carl.close();
    log('carl resumed his interrupted session on the page and aborted it');
  }

  // 1. ada starts teaching; bob watches and is refused control.
  const ada = await openPage('ada');
  assert.equal(await startSession(ada, 'put, probe_1, freezer'), 'asking');
  const idA = await sessionOf(ada);
  // bob's tabs leave the Rerun viewer out: two software-rendered viewers would starve the
  // machine.
  const watcher = await openPage('bob', `?session=${idA}&viewer=off`);
  assert.equal(await stateOf(watcher), 'asking');
  assert.ok(await watcher.$eval('#run', (b) => b.disabled), 'a watcher cannot run');
  await watcher.click('#control');
  await watcher.waitForFunction(() => /controlled by ada/.test(document.getElementById('error').textContent));
  await shot(watcher, 'watcher-refused');
  const refused = await fetch(new URL(`/api/teach/${idA}/run`, url), {
    method: 'POST',
    headers: { 'content-type': 'application/json', authorization: `Bearer ${process.env.WISMO_TOKEN}` },
    body: JSON.stringify({ operator: 'bob' }),
  });
  assert.equal(refused.status, 409);
  assert.match((await refused.json()).error, /controlled by ada/);

  const askedA = await teachUntilReview(ada, 'probe_1', 'freezer');
  assert.equal(askedA, 9, 'the hand-written put takes nine actions');
  assert.match(await ada.$eval('#rules-text', (e) => e.textContent), /\?g isa probe/);
  assert.ok(await ada.$('#graph svg rect'), 'the substrategy graph is drawn');
  // A preview at another class level, then back to the instances' classes.
  const levels = await ada.$$eval('#level-g option', (o) => o.map((x) => x.value));
  assert.ok(levels.includes('object'), levels.join());
  await ada.selectOption('#level-g', 'object');
  await ada.waitForFunction(() => /\?g isa object/.test(document.getElementById('rules-text').textContent));
  await shot(ada, 'review-object-level');
  await ada.selectOption('#level-g', 'probe');
  await ada.waitForFunction(() => /\?g isa probe/.test(document.getElementById('rules-text').textContent));
  assert.ok((await ada.$$('#why li.taught')).length === 9, 'each taught action is listed');
  // The watcher saw it all over the WebSocket.
  await watcher.waitForFunction(() => document.getElementById('status').dataset.state === 'reviewing');
  await shot(ada, 'review');

  // 2. bob's own session, started before ada's rules exist, grips with a fixed 12 N; he also
  // corrects the release's classification: the freezer then holds one probe.
  await watcher.close();
  const bob = await openPage('bob', '?viewer=off');
  assert.equal(await startSession(bob, 'put, probe_3, freezer_b'), 'asking');
  const askedB = await teachUntilReview(bob, 'probe_3', 'freezer_b',
    ([a, p]) => (a === 'grip' ? [a, { force_n: 12 }] : [a, p]),
    (a, st) => (a === 'open_gripper' && st['gripper.holding'] === 'probe_3' ? [['freezer_b', 'contents', '1']] : []));
  assert.equal(askedB, 9);
  assert.equal(await bob.$eval('#state tr[data-key="freezer_b.contents"] td:last-child', (e) => e.textContent), '1');
  assert.match(await bob.$eval('#rules-text', (e) => e.textContent), /set \?t\.contents = 1/, 'the correction became a rule');

  // ada accepts: her rules are saved and handed to bob's session.
  assert.equal(await press(ada, '#accept', 'reviewing'), 'completed');
  log(`ada taught put with ${askedA} questions; proposal accepted`);

  // bob's review now shows the conflict, with both rules.
  await bob.waitForSelector('#findings .finding.conflict');
  const conflict = await bob.$eval('#findings .finding.conflict', (f) => ({
    head: f.querySelector('b').textContent,
    mine: f.querySelector('pre.new-rule').textContent,
    theirs: f.querySelector('pre.existing-rule').textContent,
  }));
  assert.match(conflict.mine, /param force_n = 12\.0/, conflict.mine);
  assert.match(conflict.theirs, /param force_n = \?g\.grip_force_n/, conflict.theirs);
  await shot(bob, 'conflict');
  await bob.click('#accept');
  await bob.waitForFunction(() => /conflict/.test(document.getElementById('error').textContent));
  assert.equal(await stateOf(bob), 'reviewing', 'a conflicting proposal is not accepted');
  assert.ok(await bob.$('#findings .finding.conflict pre.existing-rule'), 'the refusal shows both rules');
  assert.equal(await press(bob, '#reject', 'reviewing'), 'completed');
  log('the contradictory demonstration was caught and rejected');

  // 3. Another instance of the same classes: no question. One Step first: one action, paused.
  await ada.fill('#plan', 'put, probe_2, freezer_b');
  await press(ada, '#create', 'completed');
  assert.equal(await press(ada, '#step', 'paused'), 'paused');
  assert.equal((await ada.$$('#why li.auto')).length, 1, 'Step executes one action');
  assert.equal(await press(ada, '#run', 'paused'), 'completed');
  assert.equal(await ada.$eval('#status', (e) => e.dataset.questions), '0');
  const why = await ada.$$eval('#why li', (l) => l.map((x) => [x.className, x.textContent]));
  assert.ok(why.length >= 9, why.join('\n'));
  for (const [cls, text] of why) {
    assert.equal(cls, 'auto', text);
    assert.match(text, /— rule put_probe_freezer_unit_\d+.*bindings: .*because: .*→ /s, text);
  }
  await shot(ada, 'autonomous');
  log(`put, probe_2, freezer_b ran with no question (${why.length} actions)`);

  // Step once, then abort.
  await ada.fill('#plan', 'put, probe_3, freezer');
  await press(ada, '#create', 'completed');
  assert.equal(await press(ada, '#step', 'paused'), 'paused');
  assert.equal(await press(ada, '#abort', 'paused'), 'aborted');
  assert.match(await ada.$eval('#summary', (e) => e.textContent), /aborted/);
  // The browser logs the two refusals (bob's Take control, bob's Accept) as failed loads.
  const unexpected = errors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED|ERR_CONNECTION_REFUSED/.test(x));
  assert.deepEqual(unexpected, Array(2).fill('bob: Failed to load resource: the server responded with a status of 409 (Conflict)'), 'no other page errors');
}
} finally {
  await browser.close();
}
