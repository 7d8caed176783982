// A bad value in the instruction dialog, as a person meets it: a negative grip force is refused
// next to its field, in words with units and without internals (no `params[…]`, no code
// quotes), the dialog's general error line stays empty, and the next answer clears the mark.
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

  // The next answer clears it (here a valid force).
  await row.locator('input.number').fill('20');
  await page.click('#execute');
  await page.waitForFunction(() => !document.querySelector('.field-error'), null, { timeout: 15_000 });
  step('the next answer cleared the mark');
  assert.deepEqual(errors, [], 'no uncaught errors on the page');
  console.log('field errors: 1 passed, 0 failed');
} finally {
  await browser.close();
}
