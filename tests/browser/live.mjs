// The live view as an operator meets it after some use: three sessions run, then the workbench
// is reloaded, opened in a second tab (on the last session) and come back to from the rules
// page. Each time the embedded viewer must draw the cell as it is — the arm, the freezers, the
// table the rack stands on, the satellite — although the server (started with a small live history, `--live-history-mib`) has
// dropped the oldest rows of its stream by then. Every request the pages and the viewer make is
// recorded: none may leave the workbench's origin (no fonts, telemetry or examples manifest
// from outside, the live stream through the workbench itself), and the viewer logs nothing
// below warning level. Screenshots to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/live.mjs
// (the Rust test `wismo-tests/tests/live_browser.rs` starts the server and runs this).
import assert from 'node:assert/strict';
import { mkdirSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { decodePng } from './png.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url && token, 'set WISMO_URL and WISMO_TOKEN');
mkdirSync(outDir, { recursive: true });
const origin = new URL(url).origin;
const started = Date.now();
const step = (msg) => console.log(`live: ${((Date.now() - started) / 1000).toFixed(1)} s ${msg}`);

/** Counts the pixels of the cell's colours in a screenshot of the viewer, in any shade the
 * viewer's lighting gives them: the arm's orange (as workbench.mjs counts it), the freezers'
 * cyan, the work table's blue (the rack and the probes stand on it; the rack itself, 4 cm
 * high under the probes' labels, is too small in the default view to be counted) and the
 * satellite mock-up's yellow. */
function cellPixels(png) {
  const { width, height, channels, pixels } = decodePng(png);
  const n = { arm: 0, freezer: 0, table: 0, satellite: 0 };
  for (let i = 0; i < width * height; i++) {
    const [r, g, b] = [pixels[i * channels], pixels[i * channels + 1], pixels[i * channels + 2]];
    if (r > 150 && g > 60 && g < 170 && b < 80 && r - g > 50) n.arm++;
    else if (b > 110 && g > 100 && r < 0.6 * g && Math.abs(g - b) < 45) n.freezer++;
    else if (b > 150 && r < 0.6 * b && g > 0.35 * b && g < 0.75 * b) n.table++;
    else if (r > 140 && g > 0.72 * r && b < 0.45 * r) n.satellite++;
  }
  return n;
}

/** What the viewer must draw: each part of the cell with enough pixels to be seen. */
const NEEDED = { arm: 400, freezer: 150, table: 150, satellite: 150 };

/** Waits until the viewer on `page` draws the arm, the freezers and the rack; saves the last
 * screenshot as `name`.png and returns the counts. */
async function waitForCell(page, name) {
  const frame = page.frameLocator('#viewer');
  await frame.locator('#the_canvas_id').waitFor({ state: 'visible', timeout: 120_000 });
  let counts;
  let shot;
  const deadline = Date.now() + 90_000;
  while (Date.now() < deadline) {
    await page.waitForTimeout(1_500);
    // A clip of the page, not an element screenshot: the session view beside the viewer
    // keeps growing while events arrive, and an element screenshot waits for it to settle.
    const box = await page.locator('#viewer').boundingBox();
    shot = await page.screenshot({ clip: box });
    counts = cellPixels(shot);
    if (Object.entries(NEEDED).every(([part, least]) => counts[part] > least)) break;
  }
  writeFileSync(join(outDir, `live-${name}.png`), shot);
  step(`${name}: pixels ${JSON.stringify(counts)}`);
  for (const [part, least] of Object.entries(NEEDED)) {
    assert.ok(counts[part] > least, `${name}: the viewer draws the ${part} (${counts[part]} pixels of its colour)`);
  }
  return counts;
}

/** Loads `path` on `page` and waits for the workbench to be ready. */
async function openWorkbench(page, path = '/') {
  await page.goto(new URL(path, url).href, { waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready]', { timeout: 30_000 });
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#status'));
}

/** Runs `put, <probe>, <target>` over REST to its end on the handling rules. */
async function runSession(probe, target) {
  const res = await fetch(new URL('/api/plans', url), {
    method: 'POST',
    headers: { 'content-type': 'application/json', authorization: `Bearer ${token}` },
    body: JSON.stringify({ operations: [{ operator: 'put', gripped: probe, target }] }),
  });
  const created = await res.json();
  assert.equal(res.status, 201, JSON.stringify(created));
  const deadline = Date.now() + 180_000;
  for (;;) {
    const d = await (await fetch(new URL(`/api/sessions/${created.session}`, url))).json();
    if (!['running', 'paused'].includes(d.state)) {
      assert.equal(d.state, 'completed', `put ${probe} ${target}: ${JSON.stringify(d.question ?? d.error ?? d.state)}`);
      return d;
    }
    assert.ok(Date.now() < deadline, `put ${probe} ${target} still ${d.state}`);
    await new Promise((done) => setTimeout(done, 250));
  }
}

const browser = await launch({ width: 1400, height: 860 });
const requests = [];
const lowLogs = [];
try {
  const { context, page } = browser;
  // Every request of every page, frame and worker of the browser, the viewer's included.
  context.on('request', (r) => requests.push(r.url()));
  const watchConsole = (p) => p.on('console', (m) => {
    if (['debug', 'log', 'info'].includes(m.type()) && /\/viewer\//.test(m.location()?.url ?? '')) {
      lowLogs.push(`${m.type()}: ${m.text().slice(0, 120)}`);
    }
  });
  watchConsole(page);
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));

  await openWorkbench(page);
  await waitForCell(page, 'fresh');

  const last = [];
  for (const [probe, target] of [['probe_1', 'freezer'], ['probe_2', 'freezer_b'], ['probe_3', 'freezer']]) {
    last.push(await runSession(probe, target));
    step(`session ${last.at(-1).session} (put ${probe} ${target}) completed`);
  }

  await page.reload({ waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready="true"]', { timeout: 30_000 });
  await waitForCell(page, 'reloaded');

  // A second tab, on the last session: its recording, ended, still shows the cell.
  const second = await context.newPage();
  watchConsole(second);
  await openWorkbench(second, `/?session=${last.at(-1).session}`);
  await second.waitForFunction(
    (name) => document.getElementById('viewer')?.dataset.recording === name,
    last.at(-1).name, { timeout: 60_000 });
  await waitForCell(second, 'second-tab');
  await second.close();

  // Away to the rules page and back.
  await page.goto(new URL('/rules.html', url).href, { waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready]', { timeout: 30_000 });
  await page.goBack({ waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready="true"]', { timeout: 30_000 });
  await waitForCell(page, 'back-from-rules');

  // Nothing left the workbench: every request went to its origin (data: and blob: URLs are
  // the page's own memory).
  const outside = requests.filter((r) => !/^(data|blob):/.test(r) && new URL(r).origin !== origin);
  assert.deepEqual([...new Set(outside)], [], `requests outside ${origin}`);
  assert.ok(requests.some((r) => /MessageProxyService\/ReadMessages/.test(r)),
    'the live stream came through the workbench');
  step(`${requests.length} requests, all to ${origin}`);
  assert.deepEqual(lowLogs.slice(0, 5), [], `the viewer logged ${lowLogs.length} lines below warning level`);
  assert.deepEqual(errors, [], 'no uncaught errors on the page');
  console.log('live: 1 passed, 0 failed');
} finally {
  await browser.close();
}
