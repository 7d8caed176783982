// A task verb the repository does not ship, declared on the rules page and taught on the
// workbench, in headless Debian Chromium (run by tests/knowledge_browser.rs on a server with an
// empty learned folder and a user's world, `inspection-lab`: space-lab whose camera mast has a
// `pre_view` position in front of the camera (a pre-position: gross motions go between pre-positions)).
//
// 1. On the rules page a person declares `present` (hold the gripped part in front of the
//    target camera, its goal `?g.presented_to == ?t`, `robot.at == pre_view(?t)`, the part held);
//    a malformed declaration first is refused with its line and column.
// 2. On the workbench, `present, probe_1, camera_mast` in inspection-lab on the classification
//    rules alone: every question answered with what a person would do, read off the state
//    shown (pick the probe, carry it to the camera), and at the camera the person records
//    `probe_1.presented_to = camera_mast` as a correction of the outcome; the proposal
//    accepted.
// 3. `present, probe_2, camera_mast` then runs with no question.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/verb.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { operatorAt, pickUp, startPaused, stateOf } from './operator.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`verb: ${m}`);
const shot = (page, name) => page.screenshot({ path: join(outDir, `verb-${name}.png`), fullPage: true });
const WORLD = 'inspection-lab';
const TEACHING = ['rules/handling/classify.rules', 'rules/learned'];

const DECLARATION = `operator present
  summary "hold the gripped part in front of the target camera, for a picture"
  roles gripped ?g isa part, target ?t isa mast
  goal state ?g.presented_to == ?t
       state robot.at == pre_view(?t)
       state gripper.holding == ?g
`;

/** What a person presenting `g` to the camera on `t` does in the state `st`. */
function present(st, g) {
  const picking = pickUp(st, g);
  if (picking) return picking;
  if (st['gripper.holding'] === g) return ['gross_motion', { target: 'pre_view(?t)' }];
  throw new Error(`a person would not know what to do in ${JSON.stringify(st)}`);
}

const browser = await launch({ width: 1500, height: 1000 });
const { context } = browser;
const errors = [];
try {
  // ----- 1. The declaration, on the rules page -----
  const rules = await context.newPage();
  rules.on('pageerror', (e) => errors.push(String(e)));
  await rules.goto(`${new URL('/rules.html', url).href}#token=${token}`);
  await rules.waitForSelector('body[data-ready="true"]');
  await rules.click('#operators-panel summary');
  const shipped = Number(await rules.getAttribute('body', 'data-operators'));
  await rules.fill('#operator-text', DECLARATION.replace('== pre_view(?t)', '> pre_view(?t)'));
  await rules.click('#operator-declare');
  await rules.waitForFunction(() => document.getElementById('operator-verdict').dataset.status === '400');
  assert.match(await rules.textContent('#operator-verdict'), /text:5:\d+: error: expected `==`/);
  await rules.fill('#operator-text', DECLARATION);
  await rules.click('#operator-declare');
  await rules.waitForFunction(() => document.getElementById('operator-verdict').dataset.status === '201');
  await rules.waitForSelector('#operators tr[data-operator="present"]');
  assert.equal(Number(await rules.getAttribute('body', 'data-operators')), shipped + 1);
  assert.match(await rules.textContent('#operators tr[data-operator="present"]'), /\?g\.presented_to == \?t/);
  await shot(rules, 'declared');
  await rules.close();
  log(`present declared on the rules page (${shipped} operators before)`);

  // ----- 2. Taught on the workbench -----
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(`${new URL(`/teach.html?world=${WORLD}&viewer=off`, url).href}#token=${token}`);
  await page.waitForSelector('body[data-ready="true"]');
  await page.fill('#operator', 'ada');
  const { press, teachUntilReview } = operatorAt(url, { log, shot });
  if (await page.$eval('#world-pick', (s) => s.value) !== WORLD) await page.selectOption('#world-pick', WORLD);
  await startPaused(page, 'present, probe_1, camera_mast', TEACHING);
  assert.equal(await press(page, '#run', 'paused'), 'needs_instruction');
  const asked = await teachUntilReview(page, 'probe_1', 'camera_mast', (a) => a,
    (action, st) => (action === 'gross_motion' && st['gripper.holding'] === 'probe_1'
      ? [['probe_1', 'presented_to', 'camera_mast']] : []),
    (st, g) => present(st, g));
  assert.equal(asked, 6, 'pick (five actions) and the carry to the camera');
  assert.match(await page.textContent('#rules-text'), /operation present \?g \?t/);
  await shot(page, 'review');
  assert.equal(await press(page, '#accept', 'reviewing'), 'completed');
  log(`present taught in ${asked} questions and accepted`);

  // ----- 3. Another instance: no question -----
  await page.fill('#plan-text', 'present, probe_2, camera_mast');
  await press(page, '#create', 'completed');
  assert.equal(await press(page, '#run', 'paused'), 'completed', await page.textContent('#error'));
  assert.equal(await page.$eval('#status', (e) => e.dataset.questions), '0');
  const id = await page.$eval('#status', (e) => e.dataset.session);
  const doc = await (await fetch(new URL(`/api/sessions/${id}`, url))).json();
  assert.equal(doc.world, WORLD);
  assert.equal(doc.symbolic_state['probe_2.presented_to'], 'camera_mast');
  assert.equal(doc.symbolic_state['robot.at'], 'pre_view(camera_mast)');
  await shot(page, 'autonomous');
  log(`present, probe_2, camera_mast ran with no question (${doc.actions} actions)`);
  const unexpected = errors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED|ERR_CONNECTION_REFUSED/.test(x));
  assert.deepEqual(unexpected, [], 'no page errors');
} finally {
  await browser.close();
}
