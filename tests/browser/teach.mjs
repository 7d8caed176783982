// Teaches `put, probe_1, freezer` through the teach-in page in headless Debian Chromium, from a
// rule base without action rules: every question is answered in the instruction dialog with the
// offer the hand-written rules (`rules/handling/pick.rules`, `place.rules`) would choose, read
// off the symbolic state shown on the page; the proposal is accepted. Then `put, probe_2,
// freezer_b` must run to completion without a question. Screenshots go to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ node tests/browser/teach.mjs (run by tests/teach_browser.rs).
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const url = process.env.WISMO_URL;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
const chromiumPath = process.env.CHROMIUM ?? '/usr/bin/chromium';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`teach: ${m}`);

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

const profile = mkdtempSync(join(tmpdir(), 'wismo-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: chromiumPath,
  headless: true,
  viewport: { width: 1500, height: 1000 },
  args: [
    '--headless', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader',
    '--enable-unsafe-swiftshader', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--no-first-run',
  ],
});

let pageErrors = [];
const settled = async (page) => {
  try {
    await page.waitForFunction(() => {
      const s = document.getElementById('status').dataset.state;
      return s && s !== 'none' && s !== 'running';
    }, null, { timeout: 60000 });
  } catch (e) {
    const why = await page.evaluate(() => [document.getElementById('status').textContent, document.getElementById('error').textContent]);
    const server = await (await fetch(new URL('/api/teach/1', url))).json().catch(() => ({}));
    const mine = pageErrors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED/.test(x));
    throw new Error(`the session did not settle: page says ${why.join(' | ')}; server says ${server.state} v${server.version}; page errors ${mine.join('; ')}`);
  }
};
const stateOf = (page) => page.$eval('#status', (e) => e.dataset.state);

async function startSession(page, plan) {
  await page.fill('#plan', plan);
  const prev = await page.$eval('#status', (e) => e.textContent);
  await page.click('#create');
  await page.waitForFunction((p) => document.getElementById('status').textContent !== p, prev);
  await page.click('#run');
  await page.waitForFunction(() => document.getElementById('status').dataset.state !== 'paused');
  await settled(page);
}

try {
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = pageErrors;
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(new URL('/teach.html', url).href);
  await page.waitForSelector('body[data-ready="yes"]');

  // 1. Teach put, probe_1, freezer.
  await startSession(page, 'put, probe_1, freezer');
  const sessionId = await page.evaluate(() => document.getElementById('status').textContent.match(/session (\d+)/)[1]);
  // A second operator is refused while ada controls the arm, and can still read.
  const refused = await fetch(new URL(`/api/teach/${sessionId}/run`, url), {
    method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ operator: 'bob' }),
  });
  assert.equal(refused.status, 409);
  assert.match((await refused.json()).error, /controlled by ada/);
  assert.equal((await fetch(new URL(`/api/teach/${sessionId}`, url))).status, 200);

  let asked = 0, reviewed = 0;
  for (let guard = 0; guard < 40; guard++) {
    const s = await stateOf(page);
    if (s === 'completed') break;
    if (s === 'asking') {
      asked++;
      const st = await page.$$eval('#state tr', (rows) => Object.fromEntries(rows.map((r) => [r.dataset.key, r.children[1].textContent])));
      const [action, params] = oracle(st, 'probe_1', 'freezer');
      log(`question ${asked}: robot.at=${st['robot.at']} holding=${st['gripper.holding']} → ${action} ${JSON.stringify(params)}`);
      if (asked === 1) await page.screenshot({ path: join(outDir, 'teach-question.png') });
      await page.selectOption('#action', action);
      for (const [name, want] of Object.entries(params)) {
        if (name === 'offset') continue;
        const row = `#params [data-param="${name}"]`;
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
      if (asked === 1) await page.screenshot({ path: join(outDir, 'teach-outcome.png') });
      await page.click('#confirm');
      await page.waitForFunction(() => document.getElementById('status').dataset.state === 'running');
      await page.click('#run');
      await settled(page);
    } else if (s === 'reviewing') {
      reviewed++;
      const rules = await page.$eval('#rules-text', (e) => e.textContent);
      assert.match(rules, /\?g isa probe/);
      assert.ok(await page.$('#graph svg rect'), 'the substrategy graph is drawn');
      await page.screenshot({ path: join(outDir, 'teach-review.png'), fullPage: true });
      await page.click('#accept');
      await page.waitForFunction(() => document.getElementById('status').dataset.state !== 'reviewing');
      await settled(page);
      if ((await stateOf(page)) === 'running') { await page.click('#run'); await settled(page); }
    } else if (s === 'paused') {
      await page.click('#run');
      await settled(page);
    } else {
      throw new Error(`unexpected state ${s}: ${await page.$eval('#error', (e) => e.textContent)}`);
    }
  }
  assert.equal(await stateOf(page), 'completed');
  assert.equal(reviewed, 1, 'one proposal reviewed');
  assert.ok(asked >= 8, `asked ${asked} questions`);
  log(`taught with ${asked} questions; proposal accepted`);

  // 2. Another instance of the same classes: no question.
  await startSession(page, 'put, probe_2, freezer_b');
  assert.equal(await stateOf(page), 'completed');
  assert.equal(await page.$eval('#status', (e) => e.dataset.questions), '0');
  const why = await page.$$eval('#why li.auto', (l) => l.map((x) => x.textContent));
  assert.ok(why.length >= 8 && why.every((w) => /rule put_/.test(w) || / — rule /.test(w)), why.join('\n'));
  await page.screenshot({ path: join(outDir, 'teach-autonomous.png'), fullPage: true });
  log(`put, probe_2, freezer_b ran with no question (${why.length} actions)`);
  assert.deepEqual(errors, [], 'no page errors');
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
