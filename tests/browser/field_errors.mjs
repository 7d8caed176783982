// Bad values in the instruction dialog, as a person meets them: a negative grip force, an
// offset far out, a correction of an object the world lacks and a fault's displacement and
// box out of bounds are each refused next to their field, in words with units and without
// internals (no `params[…]`, no code quotes, no `CCell`), the dialog's general error line stays
// empty, and the next answer clears the mark.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/field_errors.mjs
// (the Rust test `wismo-tests/tests/field_errors.rs` starts the server and runs this).
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url && token, 'set WISMO_URL and WISMO_TOKEN');
mkdirSync(outDir, { recursive: true });
const step = (msg) => console.log(`field errors: ${msg}`);
const api = async (method, path, body) => {
  const res = await fetch(new URL(path, url), {
    method,
    headers: { 'content-type': 'application/json', authorization: `Bearer ${token}` },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  return [res.status, await res.json()];
};

// A teaching session of ada's, run until it asks.
const [status, created] = await api('POST', '/api/teach',
  { operations: [{ operator: 'put', gripped: 'probe_1', target: 'freezer' }], operator: 'ada' });
assert.equal(status, 201, JSON.stringify(created));
const id = created.session;
await api('POST', `/api/sessions/${id}/run`, { operator: 'ada' });
for (let i = 0; ; i++) {
  const [, d] = await api('GET', `/api/sessions/${id}`);
  if (d.state === 'needs_instruction') break;
  assert.ok(i < 600 && ['running', 'paused'].includes(d.state), `session ${id}: ${d.state}`);
  await new Promise((done) => setTimeout(done, 100));
}

const browser = await launch({ width: 1600, height: 1000 });
try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(new URL(`/?session=${id}&operator=ada&viewer=off${new URL(url).hash}`, url).href);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 30_000 });
  await page.waitForSelector('#action option', { state: 'attached', timeout: 30_000 });

  // The offer whose parameters take a grip force.
  const actions = await page.$$eval('#action option', (os) => os.map((o) => o.value));
  let found = false;
  for (const action of actions) {
    await page.selectOption('#action', action);
    if (await page.locator('#params [data-param="force_n"]').count()) { found = true; break; }
  }
  assert.ok(found, `an offer with a grip force among ${actions}`);
  const row = page.locator('#params [data-param="force_n"]');
  await row.locator('select').selectOption('number');
  await row.locator('input.number').fill('-50');
  await page.click('#execute');
  const mark = row.locator('.field-error');
  await mark.waitFor({ timeout: 15_000 });
  const text = await mark.textContent();
  step(`next to the grip force: ${text}`);
  assert.match(text, /^Grip force must be more than 0 N and at most \d+(\.\d+)? N .*you entered −50 N\.$/);
  assert.doesNotMatch(text, /params\[|`|CCell|value\.number/);
  assert.equal((await page.textContent('#error')).trim(), '', 'the general error line stays empty');
  await page.screenshot({ path: join(outDir, 'field-error.png') });

  // The next answer clears it (here a valid force; at home the dialog then asks whether to
  // grip where nothing can be gripped: not now).
  await row.locator('input.number').fill('20');
  await page.click('#execute');
  await page.waitForFunction(() => !document.querySelector('.field-error'), null, { timeout: 15_000 });
  step('the next answer cleared the mark');
  await page.waitForSelector('#q-warnings', { state: 'visible' });
  await page.click('#execute-cancel');

  /** The refusal shown next to `locator` after `act`, checked for plain words. */
  async function refusedAt(locator, act, expect) {
    await act();
    const mark = locator.locator('.field-error');
    await mark.waitFor({ timeout: 15_000 });
    const said = await mark.textContent();
    step(`next to the field: ${said}`);
    assert.match(said, expect);
    assert.doesNotMatch(said, /params\[|corrections\[|`|CCell|Some\(|::|value\.number|offset_m/);
    assert.equal((await page.textContent('#error')).trim(), '', 'the general error line stays empty');
  }

  // An offset 5 m up, typed in mm.
  await page.selectOption('#action', 'gross_motion');
  const target = page.locator('#params [data-param="target"]');
  await target.locator('.offset-z').fill('5000');
  await refusedAt(target, () => page.click('#execute'), /^The offset must be at most 500 mm long; you entered one 5000 mm long\.$/);
  await target.locator('.offset-z').fill('0');

  // A correction naming an object the world lacks (the outcome shown: going on unticked).
  await page.uncheck('#go-on');
  await page.click('#execute');
  await page.waitForFunction(() => document.getElementById('status').dataset.state === 'confirming', null, { timeout: 120_000 });
  await page.click('#add-correction');
  const correction = page.locator('#corrections .correction').first();
  await correction.locator('.c-subject').fill('probe_9');
  await correction.locator('.c-attribute').fill('location');
  await correction.locator('.c-value').fill('freezer');
  await refusedAt(correction, () => page.click('#confirm'), /^Correction 1: .*probe_9/);
  await correction.locator('.c-subject').fill('');

  // Faults: a displacement of 5 m, then a 5 m box.
  await page.selectOption('#fault-kind', 'displaced');
  await page.selectOption('#fault-object', 'probe_2');
  await page.fill('#fault-dx', '5000');
  await refusedAt(page.locator('#fault-offset'), () => page.click('#fault-arm'),
    /^The displacement must be at most 500 mm long; you entered \(5000, 0, 0\) mm, 5000 mm long\.$/);
  await page.fill('#fault-dx', '0');
  await page.selectOption('#fault-kind', 'obstacle');
  await page.fill('#fault-edge', '5000');
  await refusedAt(page.locator('#fault-size'), () => page.click('#fault-arm'),
    /^The box's edges must be more than 0 mm and at most 2000 mm; you entered \(5000, 5000, 5000\) mm\.$/);
  // The next answer clears it.
  await page.click('#confirm');
  await page.waitForFunction(() => !document.querySelector('.field-error'), null, { timeout: 15_000 });
  await page.screenshot({ path: join(outDir, 'field-error-fault.png') });
  assert.deepEqual(errors, [], 'no uncaught errors on the page');
  console.log('field errors: 5 passed, 0 failed');
} finally {
  await browser.close();
}
