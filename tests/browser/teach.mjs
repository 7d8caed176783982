// Teach-in on the workbench page in headless Debian Chromium, from a rule set without action
// rules (the classification rules and the learned folder, chosen in the plan editor; run by
// tests/teach_browser.rs). The tabs open the old teach-in address, `teach.html?…`, which takes
// its query to the workbench:
//
// 1. ada teaches `put, probe_1, freezer`: every question is answered in the instruction dialog
//    with the offer the hand-written rules (`rules/handling/pick.rules`, `place.rules`) would
//    choose, read off the symbolic state shown on the page. bob watches in a second tab and is
//    refused control.
// 2. Meanwhile bob, in a session of his own started before ada's rules exist, teaches
//    `put, probe_3, freezer_b` but grips with a fixed 12 N. After ada accepts her proposal, bob's
//    accept is refused and his review shows the conflict with both rules; he rejects.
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
import { operatorAt, oracle, sessionOf, shownState, startPaused, stateOf } from './operator.mjs';

const url = process.env.WISMO_URL;
// The page takes the access token from the URL's fragment, as a user opens the printed URL.
const withToken = (u) => (process.env.WISMO_TOKEN ? `${u}#token=${process.env.WISMO_TOKEN}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`teach: ${m}`);
const shot = (page, name) => page.screenshot({ path: join(outDir, `teach-${name}.png`), fullPage: true });

const browser = await launch({ width: 1600, height: 1000 });
const { context } = browser;

const errors = [];
async function openPage(operator, query = '') {
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(`${operator}: ${e}`));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(`${operator}: ${m.text()}`); });
  await page.goto(withToken(new URL(`/teach.html${query}`, url).href));
  await page.waitForSelector('body[data-ready="true"]');
  await page.fill('#operator', operator);
  return page;
}

const { press, answer, abort, teachUntilReview, interactions, count } = operatorAt(url, { log, shot });

// The rule set of a teaching session: no action rules yet.
const TEACHING = ['rules/handling/classify.rules', 'rules/learned'];

// Starts a teaching session as a person does who wants it to run at once: the plan typed, the
// two rule files ticked (ticking one chooses "only"), Start. Counted.
async function startCounted(page, plan) {
  await page.fill('#plan-text', plan);
  count(page);
  for (const name of TEACHING) {
    if (!await page.isChecked(`#rule-choices input[value="${name}"]`)) {
      await page.check(`#rule-choices input[value="${name}"]`);
      count(page);
    }
  }
  assert.ok(await page.isChecked('#rules-subset'), 'ticking a rule file chooses "only"');
  for (const name of await page.$$eval('#rule-choices input:checked', (l) => l.map((i) => i.value))) {
    assert.ok(TEACHING.includes(name), `${name} is not ticked`);
  }
  const prev = await page.$eval('#status', (e) => e.textContent);
  await page.click('#create');
  count(page);
  await page.waitForFunction((p) => document.getElementById('status').textContent !== p, prev);
  assert.match(await page.$eval('#session-name', (e) => e.textContent), /classify\.rules, rules\/learned/);
  await page.waitForFunction(() => !['running', 'none'].includes(document.getElementById('status').dataset.state), null, { timeout: 180000 });
  return stateOf(page);
}

async function startSession(page, plan) {
  // A new session started paused waits for Run or Step.
  await startPaused(page, plan, TEACHING);
  assert.match(await page.$eval('#session-name', (e) => e.textContent), /classify\.rules, rules\/learned/);
  return press(page, '#run', 'paused');
}

try {
main: {
  if (process.env.WISMO_PHASE === 'interrupt') {
    const carl = await openPage('carl', '?viewer=off');
    assert.equal(await startSession(carl, 'put, probe_1, freezer'), 'needs_instruction');
    assert.equal(await answer(carl, 'probe_1', 'freezer', 2), 'needs_instruction');
    log(`carl's session ${await carl.$eval('#session-name', (e) => e.textContent)} left asking`);
    break main;
  }
  if (process.env.WISMO_RESUME) {
    // Resumed on the page: the taught step replayed, the same question as before the stop.
    const carl = await openPage('carl', `?resume=${process.env.WISMO_RESUME}&operator=carl&viewer=off`);
    assert.equal(await stateOf(carl), 'paused', await carl.$eval('#error', (e) => e.textContent));
    assert.match(await carl.$eval('#status', (e) => e.textContent), /controlled by carl/);
    // One answer: the choice (its outcome was as meant, so going on confirmed it).
    assert.match(await carl.$eval('#summary', (e) => e.textContent), /answers 1/);
    assert.equal(await press(carl, '#run', 'paused'), 'needs_instruction');
    const at = await carl.$eval('#state tr[data-key="robot.at"] td:last-child', (e) => e.textContent);
    assert.equal(at, 'pre(probe_1)');
    await shot(carl, 'resumed');
    assert.equal(await abort(carl, 'needs_instruction'), 'aborted');
    await carl.close();
    log('carl resumed his interrupted session on the page and aborted it');
  }

  // 1. ada starts teaching; bob watches and is refused control.
  const ada = await openPage('ada');
  assert.equal(await startCounted(ada, 'put, probe_1, freezer'), 'needs_instruction');
  const setup = interactions(ada);
  const idA = await sessionOf(ada);
  // bob's tabs leave the Rerun viewer out: two software-rendered viewers would starve the
  // machine.
  const watcher = await openPage('bob', `?session=${idA}&viewer=off`);
  assert.equal(await stateOf(watcher), 'needs_instruction');
  assert.ok(await watcher.$eval('#run', (b) => b.disabled), 'a watcher cannot run');
  await watcher.click('#control');
  await watcher.waitForFunction(() => /controlled by ada/.test(document.getElementById('error').textContent));
  await shot(watcher, 'watcher-refused');
  const refused = await fetch(new URL(`/api/sessions/${idA}/run`, url), {
    method: 'POST',
    headers: { 'content-type': 'application/json', authorization: `Bearer ${process.env.WISMO_TOKEN}` },
    body: JSON.stringify({ operator: 'bob' }),
  });
  assert.equal(refused.status, 409);
  const refusal = await refused.json();
  assert.ok(refusal.controller === 'ada' || /controlled by ada/.test(refusal.error), JSON.stringify(refusal));

  const askedA = await teachUntilReview(ada, 'probe_1', 'freezer');
  assert.equal(askedA, 9, 'the hand-written put takes nine actions');
  const toReview = interactions(ada);
  // The review fits: its summary first, Accept and Reject in view without scrolling.
  const summary = await ada.$$eval('#review-summary li', (l) => l.map((x) => x.textContent));
  assert.ok(summary.length >= 3, summary.join('\n'));
  assert.match(summary[0], /^\d+ rules \(.*action.*\) from put, probe_1, freezer, for \?g of class probe and \?t of class /, summary[0]);
  assert.match(summary.join('\n'), /precedence over|override no/);
  assert.match(summary.join('\n'), /no conflicts/);
  for (const b of ['#accept', '#reject']) {
    const box = await ada.$eval(b, (e) => {
      const r = e.getBoundingClientRect();
      const p = document.getElementById('teach-panel').getBoundingClientRect();
      return { top: r.top, bottom: r.bottom, panelTop: p.top, panelBottom: p.bottom, h: innerHeight, w: innerWidth };
    });
    assert.ok(box.top >= box.panelTop && box.bottom <= Math.min(box.panelBottom, box.h), `${b} in view at ${box.w}×${box.h}: ${JSON.stringify(box)}`);
  }
  assert.equal(await ada.$eval('#rules-fold', (d) => d.open), false, 'the rule texts are folded');
  log(`review in view: ${summary.join(' | ')}`);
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
  assert.equal(await startSession(bob, 'put, probe_3, freezer_b'), 'needs_instruction');
  const askedB = await teachUntilReview(bob, 'probe_3', 'freezer_b',
    ([a, p]) => (a === 'grip' ? [a, { force_n: 12 }] : [a, p]),
    (a, st) => (a === 'open_gripper' && st['gripper.holding'] === 'probe_3' ? [['freezer_b', 'contents', '1']] : []));
  assert.equal(askedB, 9);
  assert.equal(await bob.$eval('#state tr[data-key="freezer_b.contents"] td:last-child', (e) => e.textContent), '1');
  assert.match(await bob.$eval('#rules-text', (e) => e.textContent), /set \?t\.contents = 1/, 'the correction became a rule');

  // ada accepts: her rules are saved and handed to bob's session.
  assert.equal(await press(ada, '#accept', 'reviewing'), 'completed');
  // From typing the plan to the saved rules (the class-level previews above are extras).
  const total = toReview + 1;
  log(`ada taught put with ${askedA} questions and ${total} interactions (${setup} to set up, ${toReview - setup} in the dialog, 1 Accept); proposal accepted`);
  assert.ok(total <= 20, `at most 20 interactions to teach put, not ${total}`);
  // After Accept: where the rules went and how to undo.
  await ada.waitForSelector('#accepted-note', { state: 'visible' });
  const note = await ada.textContent('#accepted-note');
  assert.match(note, /^\d+ rules saved in .*\.rules.*Undo this accept/s, note);
  await shot(ada, 'accepted');

  // bob accepts: his session takes the library as it is now, with ada's rules (a session
  // picks up the library at its next step), and the accept is refused; the review then shows
  // the conflict, with both rules.
  await bob.click('#accept');
  await bob.waitForFunction(() => /conflict/.test(document.getElementById('error').textContent));
  assert.equal(await stateOf(bob), 'reviewing', 'a conflicting proposal is not accepted');
  await bob.waitForSelector('#findings .finding.conflict');
  const conflict = await bob.$eval('#findings .finding.conflict', (f) => ({
    head: f.querySelector('b').textContent,
    mine: f.querySelector('pre.new-rule').textContent,
    theirs: f.querySelector('pre.existing-rule').textContent,
  }));
  assert.match(conflict.mine, /param force_n = 12\.0/, conflict.mine);
  assert.match(conflict.theirs, /param force_n = \?g\.grip_force_n/, conflict.theirs);
  assert.ok(await bob.$('#findings .finding.conflict pre.existing-rule'), 'the refusal shows both rules');
  await shot(bob, 'conflict');
  assert.equal(await press(bob, '#reject', 'reviewing'), 'completed');
  log('the contradictory demonstration was caught and rejected');

  // 3. Another instance of the same classes: no question. One Step first: one action, paused.
  await ada.check('#start-paused');
  await ada.fill('#plan-text', 'put, probe_2, freezer_b');
  await press(ada, '#create', 'completed');
  assert.equal(await press(ada, '#step', 'paused'), 'paused');
  assert.equal((await ada.$$('#why li.auto')).length, 1, 'Step executes one action');
  assert.equal(await press(ada, '#run', 'paused'), 'completed');
  assert.equal(await ada.$eval('#status', (e) => e.dataset.questions), '0');
  const why = await ada.$$eval('#why li', (l) => l.map((x) => [x.className, x.textContent]));
  assert.ok(why.length >= 9, why.join('\n'));
  for (const [cls, text] of why) {
    assert.equal(cls, 'auto', text);
    assert.match(text, /— rule (put_probe_freezer_unit|grasp_probe)_\d+.*bindings: .*because: .*→ /s, text);
  }
  await shot(ada, 'autonomous');
  log(`put, probe_2, freezer_b ran with no question (${why.length} actions)`);

  // 4. Another operation on the same classes: no rule of `insert` exists, so the session asks,
  // and the dialog leads with the action the learned put would take here, its parameters
  // filled in. What a person would do there (the arm at home, the hand empty: approach the
  // probe) is that prediction; Follow takes the put's substrategy on from this step.
  await ada.fill('#plan-text', 'insert, probe_3, satellite');
  await press(ada, '#create', 'completed');
  assert.equal(await press(ada, '#run', 'paused'), 'needs_instruction');
  assert.equal(await ada.$eval('#q-prediction', (e) => e.hidden), false, 'the dialog shows a prediction');
  const predicted = await ada.$eval('#q-predicted', (e) => e.textContent);
  const [want, wantParams] = oracle(await shownState(ada), 'probe_3', 'satellite');
  assert.match(predicted, new RegExp(`^${want}\\(.*— (put_probe_freezer_unit|grasp_probe), rule `), predicted);
  const offered = await ada.$$eval('#action option', (o) => o.map((x) => x.value));
  assert.equal(offered[0], want, `the predicted action is offered first: ${offered.join()}`);
  assert.equal(await ada.$eval('#action', (s) => s.value), want, 'and selected');
  for (const [name, value] of Object.entries(wantParams)) {
    const shown = await ada.$eval(`#params [data-param="${name}"] select`, (s) => s.selectedOptions[0]?.textContent ?? '');
    assert.ok(shown === value || shown.startsWith(`${value} =`), `${name} is filled in with ${value}: ${shown}`);
  }
  await shot(ada, 'prediction');
  // A grip here is pointless (the learned grasp has taken probe_3 already, or, with the hand
  // empty, nothing is between the jaws): the dialog asks first, and changing the answer
  // executes nothing.
  const version = await ada.$eval('#status', (e) => e.dataset.version);
  const holding = (await shownState(ada))['gripper.holding'];
  await ada.selectOption('#action', 'grip');
  await ada.click('#execute');
  await ada.waitForSelector('#q-warnings', { state: 'visible' });
  const warning = await ada.$eval('#q-warning-list li', (li) => [li.dataset.kind, li.textContent]);
  if (holding === 'none') assert.match(warning[1], /^nothing can be gripped at .* \d+ mm away/, warning[1]);
  else assert.deepEqual(warning, ['already_holding', `the gripper already holds ${holding}: open it before gripping again`]);
  await shot(ada, 'warning');
  await ada.click('#execute-cancel');
  assert.equal(await ada.isVisible('#q-warnings'), false);
  assert.equal(await ada.$eval('#status', (e) => e.dataset.version), version, 'nothing executed');
  const before = (await ada.$$('#why li.auto')).length;
  const followed = await press(ada, '#follow', 'needs_instruction');
  const autoAfter = (await ada.$$('#why li.auto')).length;
  assert.ok(autoAfter > before, `following ran the substrategy's rules (${before} → ${autoAfter} actions)`);
  assert.match(await ada.$eval('#summary', (e) => e.textContent), /answers \d+ \([^)]*1 followed/, 'the follow counts as one answer, shown as such');
  log(`insert, probe_3, satellite: prediction ${predicted} followed, ${autoAfter - before} actions by the put's rules, then ${followed}`);
  if (followed === 'reviewing') assert.equal(await press(ada, '#reject', 'reviewing'), 'completed');
  else assert.equal(await abort(ada, followed), 'aborted');

  // Step once, then abort.
  await ada.fill('#plan-text', 'put, probe_3, freezer');
  await press(ada, '#create', 'completed');
  assert.equal(await press(ada, '#step', 'paused'), 'paused');
  // Abort asks first; keeping the session changes nothing.
  await ada.click('#abort');
  await ada.waitForSelector('#abort-confirm', { state: 'visible' });
  await ada.click('#abort-no');
  assert.equal(await ada.isVisible('#abort-confirm'), false);
  assert.equal(await stateOf(ada), 'paused');
  assert.equal(await abort(ada, 'paused'), 'aborted');
  assert.match(await ada.$eval('#summary', (e) => e.textContent), /aborted/);
  // The browser logs the two refusals (bob's Take control, bob's Accept) as failed loads.
  const unexpected = errors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED|ERR_CONNECTION_REFUSED/.test(x));
  assert.deepEqual(unexpected, Array(2).fill('bob: Failed to load resource: the server responded with a status of 409 (Conflict)'), 'no other page errors');
}
} finally {
  await browser.close();
}
