// The rules and recordings pages in headless Debian Chromium, against a server in which a plan
// session and a teaching session of `put, probe_1, freezer` have run (tests/pages_browser.rs
// sets that up). Checks what a person would see: every rule with its file, line, counts and
// provenance; the substrategy graph drawn from the API's nodes and edges; every recording
// listed with world, plan and outcome; the teaching session's .rrd re-created from its log and
// opened in the embedded Rerun viewer, which draws the arm. Screenshots to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ node tests/browser/pages.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { decodePng } from './png.mjs';

const url = process.env.WISMO_URL;
// The page takes the access token from the URL's fragment, as a user opens the printed URL.
const withToken = (u) => (process.env.WISMO_TOKEN ? `${u}#token=${process.env.WISMO_TOKEN}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const step = (msg) => console.log(`pages: ${msg}`);
const api = async (path) => (await fetch(new URL(path, url))).json();

const browser = await launch({ width: 1800, height: 1100 });

try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));

  // ----- rules -----
  const rules = await api('/api/rules');
  await page.goto(withToken(new URL('/rules.html', url).href));
  await page.waitForSelector('body[data-ready]');
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#status'));
  assert.equal(await page.locator('#rules tbody tr').count(), rules.rules.length, 'one row per rule');
  const learned = rules.rules.filter((r) => r.origin === 'learned');
  assert.ok(learned.length > 0, 'the teaching session learned rules');
  for (const r of [learned[0], rules.rules.find((x) => x.name === 'pick_approach')]) {
    const tr = page.locator(`#rules tr[data-rule="${r.name}"]`);
    assert.equal(await tr.locator('td.mono').textContent(), `${r.file}:${r.line}`);
    assert.equal(await tr.locator('td.fired').textContent(), String(r.fired));
    assert.equal(await tr.locator('td.succeeded').textContent(), String(r.succeeded));
    await tr.locator('summary').click();
    assert.equal(await tr.locator('pre.source').textContent(), r.source);
  }
  assert.ok(Number(await page.locator('#rules tr[data-rule="pick_approach"] td.fired').textContent()) > 0,
    'the plan session fired pick_approach');
  const prov = await page.locator(`#rules tr[data-rule="${learned[0].name}"] td:last-child`).textContent();
  assert.match(prov, new RegExp(`${learned[0].provenance[0].demonstration} step ${learned[0].provenance[0].step}, ada`));
  step(`${rules.rules.length} rules listed, ${learned.length} learned with provenance`);

  // The filter narrows the table to the learned rules.
  await page.selectOption('#origin', 'learned');
  assert.equal(await page.locator('#rules tbody tr').count(), learned.length);
  await page.selectOption('#origin', '');

  // The substrategy graph of the first demonstration, drawn from the API's nodes and edges.
  await page.waitForSelector('body[data-graph="ready"], body[data-graph="error"]', { timeout: 120_000 });
  assert.equal(await page.getAttribute('body', 'data-graph'), 'ready', await page.textContent('#graph-error'));
  const graph = await api(rules.demonstrations[0].graph_url);
  assert.equal(await page.locator('#graph g.node').count(), graph.nodes.length, 'every situation drawn');
  assert.equal(await page.locator('#graph g.edge').count(), graph.edges.length, 'every action drawn');
  assert.equal(await page.locator('#graph-edges tr').count(), graph.edges.length);
  for (const e of graph.edges) {
    assert.equal(await page.locator(`#graph g.edge[data-from="${e.from}"][data-to="${e.to}"]`).count(), 1, `${e.from} → ${e.to}`);
  }
  assert.equal(await page.textContent('#dot'), graph.dot);
  const firstNode = await page.locator('#graph g.node').first().boundingBox();
  assert.ok(firstNode && firstNode.width > 100, 'the graph is laid out');
  await page.screenshot({ path: join(outDir, 'rules.png'), fullPage: true });
  step(`graph of ${graph.demonstration}: ${graph.nodes.length} situations, ${graph.edges.length} actions`);

  // ----- recordings -----
  const before = await api('/api/recordings');
  await page.goto(withToken(new URL('/recordings.html', url).href));
  await page.waitForSelector('body[data-ready]');
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#status'));
  assert.equal(await page.locator('#recordings tbody tr').count(), before.recordings.length);
  const run = before.recordings.find((r) => r.kind === 'server');
  const teach = before.recordings.find((r) => r.kind === 'session' && r.taught > 0);
  assert.ok(run && teach, 'a server run and a teaching session');
  const runRow = page.locator(`#recordings tr[data-name="${run.name}"]`);
  assert.match(await runRow.textContent(), /space-lab/);
  assert.match(await runRow.locator('td.plan').textContent(), /put, probe_2, freezer_b/);
  assert.match(await runRow.locator('td.outcome').textContent(), /^live/);
  const teachRow = page.locator(`#recordings tr[data-name="${teach.name}"]`);
  assert.match(await teachRow.locator('td.plan').textContent(), /put, probe_1, freezer/);
  assert.match(await teachRow.locator('td.outcome').textContent(), /^completed/);
  assert.equal(await teachRow.locator('a.log').getAttribute('href'), teach.log.url);
  assert.equal(await teachRow.locator('a.rrd').count(), 0, 'no .rrd yet for the teaching session');
  step(`${before.recordings.length} recordings listed`);

  // Re-create the teaching session's .rrd from its log, then open it in the viewer.
  await teachRow.locator('button.recreate').click();
  await page.waitForFunction((n) => document.querySelector(`#recordings tr[data-name="${n}"] a.rrd`), teach.name, { timeout: 180_000 });
  assert.equal(await page.textContent('#error'), '');
  await page.locator(`#recordings tr[data-name="${teach.name}"] button.open`).click();
  const src = await page.getAttribute('#viewer', 'src');
  assert.equal(src, `/viewer/index.html?url=${encodeURIComponent(new URL(`/api/recordings/${teach.name}.rrd`, url).href)}`);
  const frame = await (await page.waitForSelector('#viewer')).contentFrame();
  await frame.waitForURL(/\/viewer\/index\.html\?url=/, { timeout: 30_000 });
  await frame.locator('#the_canvas_id').waitFor({ state: 'visible', timeout: 120_000 });
  step('viewer canvas is up');

  // The viewer draws the arm from the recording: the robot's orange, a colour the viewer's
  // own UI uses only in its top bar (the software-rasterizer warning), which is not counted:
  // the viewer without data has none. The 3-D view shares the viewer with eight plots here,
  // so the arm is small.
  let orange = 0;
  const deadline = Date.now() + 90_000;
  while (Date.now() < deadline) {
    await page.waitForTimeout(2_000);
    // A software-rendered viewer on a loaded machine can hold a frame for seconds: a screenshot
    // that times out is tried again until the deadline.
    const png = await page.locator('#viewer').screenshot({ timeout: 120_000 }).catch((e) => {
      if (e.name === 'TimeoutError') return null;
      throw e;
    });
    if (!png) continue;
    const { width, height, channels, pixels } = decodePng(png);
    orange = 0;
    for (let i = width * 40; i < width * height; i++) {
      const [r, g, b] = [pixels[i * channels], pixels[i * channels + 1], pixels[i * channels + 2]];
      if (r > 150 && g > 60 && g < 170 && b < 80 && r - g > 50) orange++;
    }
    if (orange > 150) break;
  }
  await page.screenshot({ path: join(outDir, 'recordings.png'), timeout: 120_000 });
  assert.ok(orange > 150, `the viewer draws the arm from the re-created recording (${orange} arm-coloured pixels)`);
  step(`recording opened in the viewer; ${orange} arm-coloured pixels`);

  // From the teaching session to its substrategy graph on the rules page.
  await page.goto(withToken(new URL('/recordings.html', url).href));
  await page.waitForSelector('body[data-ready="true"]');
  await page.locator(`#recordings tr[data-name="${teach.name}"] a.graph`).first().click();
  await page.waitForSelector('body[data-graph="ready"], body[data-graph="error"]', { timeout: 120_000 });
  assert.equal(await page.getAttribute('body', 'data-graph'), 'ready', await page.textContent('#graph-error'));
  assert.match(await page.textContent('#graph-title'), new RegExp(`^${teach.name}/op1: put, probe_1, freezer`));
  step('the recordings page links the teaching session to its graph');
  assert.deepEqual(errors, [], 'no uncaught errors on the pages');
  console.log('pages: 1 passed, 0 failed');
} finally {
  await browser.close();
}
