// The API page (web/api.html) in headless Debian Chromium: it renders the server's OpenAPI
// document (tests/openapi.rs starts the server). Checks what a client writer would look for:
// every operation of the document with its method and path, the `choose` body's parameter
// values (position, number, attribute) and its example, the Error schema, the token marks, and
// the filter. Screenshots to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ node tests/browser/api.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';

const url = process.env.WISMO_URL;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const step = (msg) => console.log(`api: ${msg}`);
const METHODS = ['get', 'put', 'post', 'delete', 'patch', 'head', 'options', 'trace'];

const doc = await (await fetch(new URL('/api/openapi.json', url))).json();
const operations = Object.entries(doc.paths).flatMap(([path, item]) =>
  METHODS.filter((m) => item[m]).map((method) => ({ path, method, op: item[method] })));
assert.ok(operations.length > 20, `the document has ${operations.length} operations`);

const browser = await launch({ width: 1600, height: 1000 });
try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(new URL('/api.html', url).href);
  await page.waitForSelector('body[data-ready]');
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#error'));
  const schemaCount = Object.keys(doc.components.schemas).length;
  assert.equal(await page.textContent('#status'), `${operations.length} operations, ${schemaCount} schemas`);

  // Every operation is drawn, with its method, path, token mark and every response status.
  for (const { path, method, op } of operations) {
    const art = page.locator(`article.op[data-method="${method}"][data-path="${path}"]`);
    assert.equal(await art.count(), 1, `${method} ${path}`);
    assert.equal((await art.locator('h3 .method').textContent()).toLowerCase(), method);
    const optional = op.security.some((r) => Object.keys(r).length === 0);
    assert.equal(await art.locator('.lock').textContent(), optional ? 'token on non-loopback binds' : 'token required', `${method} ${path}`);
    const statuses = await art.locator('table.responses > tr, table.responses > tbody > tr').evaluateAll(
      (rows) => rows.map((r) => r.dataset.status));
    assert.deepEqual(statuses, Object.keys(op.responses), `${method} ${path} responses`);
    assert.equal(await page.locator(`#toc a[href="#${await art.getAttribute('id')}"]`).count(), 1);
  }
  step(`${operations.length} operations rendered with their responses`);

  // The command body a client writer needs: `params` of {name, value: position | number |
  // attribute}, with the shipped world's example.
  const command = page.locator('article.op[data-method="post"][data-path="/api/sessions/{id}/{command}"]');
  const commandText = await command.textContent();
  for (const word of ['choose', 'CommandRequest', 'space-lab', 'SessionCommand']) {
    assert.ok(commandText.includes(word), `the command operation shows ${word}`);
  }
  const requestText = await page.locator('#schema-CommandRequest').textContent();
  for (const word of ['one of', 'CommandBody', 'FaultBody']) {
    assert.ok(requestText.includes(word), `CommandRequest shows ${word}: ${requestText}`);
  }
  const chooseExample = command.locator('details.example', { hasText: '“choose”' });
  await chooseExample.locator('summary').click();
  const shown = JSON.parse(await chooseExample.locator('pre').textContent());
  const documented = doc.paths['/api/sessions/{id}/{command}'].post.requestBody.content['application/json'].examples.choose.value;
  assert.deepEqual(shown, documented, 'the choose example as the document has it');
  assert.equal(shown.params[0].value.position.of, 'gripped');

  const param = page.locator('#schema-ParamValueDto');
  const paramText = await param.textContent();
  for (const word of ['position', 'number', 'attribute', 'offset_m', 'factor', 'RoleDto']) {
    assert.ok(paramText.includes(word), `ParamValueDto shows ${word}: ${paramText}`);
  }
  const errorText = await page.locator('#schema-Error').textContent();
  for (const word of ['error', 'field', 'controller', 'conflicts']) {
    assert.ok(errorText.includes(word), `the Error schema shows ${word}`);
  }
  // A reference is a link to the schema it names.
  const link = command.locator('a[href="#schema-CommandRequest"]').first();
  assert.equal(await link.count(), 1, 'the body links its schema');
  step('the choose body, its parameter values and the Error schema are shown');

  await command.scrollIntoViewIfNeeded();
  await page.screenshot({ path: join(outDir, 'api-page.png') });

  // The filter leaves the matching operations.
  await page.fill('#filter', '/api/world/obstacles');
  const visible = await page.locator('article.op:not(.hidden)').evaluateAll((a) => a.map((x) => x.dataset.path));
  const expected = operations.filter((o) => o.path.includes('/api/world/obstacles')).length;
  assert.ok(expected >= 2 && visible.length === expected && visible.every((p) => p.includes('/api/world/obstacles')),
    `filtered: ${visible}`);
  await page.screenshot({ path: join(outDir, 'api-page-filtered.png') });
  step(`the filter leaves ${visible.length} operations`);

  assert.deepEqual(errors, [], 'no script errors');
} finally {
  await browser.close();
}
