// Drops a box on the table from the workbench page while the arm crosses it, in headless Debian
// Chromium: runs `put probe_1 → freezer, put probe_2 → freezer_b` from the page's plan editor,
// waits until the arm has left the freezer for probe_2, clicks the table's top view where the
// nominal path will pass (centre height typed into the form), and checks that the page reports
// the radar's report and what the arm did: a new path spliced in without a stop and the plan
// completing, or a safe stop explained. Then drags the box elsewhere
// and removes it. Screenshots go to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ node tests/browser/obstacles.mjs (run by
// tests/obstacles_browser.rs, with the server in real time).
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';

const url = process.env.WISMO_URL;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL');
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`obstacles: ${m}`);
const api = async (method, path, body) => {
  const res = await fetch(new URL(path, url), {
    method,
    headers: { 'Content-Type': 'application/json', Authorization: `Bearer ${process.env.WISMO_TOKEN}` },
    body: body && JSON.stringify(body),
  });
  return { status: res.status, json: await res.json().catch(() => null) };
};

// Where the crossing will pass: the nominal path from above the freezer's first place (the
// first put leaves the arm there: the freezer's class declares three places 0.12 m apart along
// its x, the first at -0.12 m from `place`) to probe_2, half-way along.
const world = (await api('GET', '/api/world')).json;
const freezer = world.objects.find((o) => o.name === 'freezer');
const pre = freezer.positions.find((p) => p.name === 'pre').world.position_m;
const yaw = (freezer.pose.rpy_deg[2] * Math.PI) / 180;
const from = [pre[0] - 0.12 * Math.cos(yaw), pre[1] - 0.12 * Math.sin(yaw), pre[2]];
const nominal = (await api('POST', '/api/plan', { from: from.join(','), to: 'probe_2.pre' })).json;
const pts = nominal.waypoints_m;
const seg = pts.slice(1).map((p, i) => Math.hypot(...p.map((v, k) => v - pts[i][k])));
let left = 0.5 * seg.reduce((a, b) => a + b, 0);
let wrist = pts[pts.length - 1];
for (let i = 0; i < seg.length; i += 1) {
  if (seg[i] >= left) { wrist = pts[i].map((v, k) => v + (pts[i + 1][k] - v) * (left / seg[i])); break; }
  left -= seg[i];
}
const hit = [wrist[0], wrist[1], wrist[2] - 0.25]; // the tool point, 0.25 m below the wrist
const start = nominal.from.wrist_m;

const browser = await launch({ width: 1400, height: 1000 });

try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  // The embedded viewer is tested elsewhere (tests/browser/workbench.mjs); here its software
  // WebGL would starve the 2-core test machine and delay the click by seconds.
  await page.route('**/viewer/**', (route) => route.abort());
  await page.goto(url, { waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready="true"]', { timeout: 30_000 });
  assert.equal(await page.getAttribute('#table-view', 'data-surveys'), 'table');

  // Click position of a world point in the top view (square viewBox in world metres, y flipped).
  const clickAt = async (x, y) => {
    const p = await page.evaluate(([wx, wy]) => {
      const svg = document.getElementById('table-view');
      // The view is in the scrolling left panel: bring it on screen first.
      svg.scrollIntoView({ block: 'center' });
      const r = svg.getBoundingClientRect();
      const vb = svg.viewBox.baseVal;
      return [r.left + ((wx - vb.x) / vb.width) * r.width, r.top + ((-wy - vb.y) / vb.height) * r.height];
    }, [x, y]);
    return p;
  };

  // The form speaks mm.
  await page.fill('#box-edge', '100');
  await page.fill('#box-z', (hit[2] * 1000).toFixed(1));
  await page.fill('#plan-text', 'put, probe_1, freezer\nput, probe_2, freezer_b');
  await page.click('#create');
  // The crossing is the first action after the first operation's goal holds.
  await page.waitForFunction(() => /operation 1 done/.test(document.getElementById('events').textContent),
    null, { timeout: 120_000 });
  log('operation 1 done');
  for (;;) {
    const arm = (await api('GET', '/api/robot/state')).json;
    if (Math.hypot(...arm.wrist_centre_m.map((v, k) => v - start[k])) > 0.02) break;
    await new Promise((r) => setTimeout(r, 5));
  }
  const [px, py] = await clickAt(hit[0], hit[1]);
  await page.mouse.click(px, py);
  log(`clicked the top view at (${hit[0].toFixed(3)}, ${hit[1].toFixed(3)})`);
  await page.waitForSelector('#table-view rect.box[data-box="box_1"]', { timeout: 5_000 });
  const put = (await api('GET', '/api/world/obstacles')).json[0].position_m;
  assert.ok(Math.hypot(put[0] - hit[0], put[1] - hit[1]) < 0.01 && Math.abs(put[2] - hit[2]) < 1e-3,
    `the box is where the click was: ${put} vs ${hit}`);
  await page.screenshot({ path: join(outDir, 'obstacle-dropped.png') });

  await page.waitForFunction(() => ['completed', 'failed', 'aborted', 'needs_instruction']
    .includes(document.getElementById('status').dataset.state), null, { timeout: 180_000 });
  const state = await page.getAttribute('#status', 'data-state');
  const events = await page.textContent('#events');
  assert.match(events, /radar: box_1 appeared/);
  // The click's latency decides what the arm can still do: a splice without a stop (the plan
  // completes), or, when the arm is already too fast for any new path, a safe stop before
  // contact that the page explains. tests/obstacles.rs checks the splice over REST.
  const replans = await page.locator('#events li.replan').allTextContents();
  const stops = await page.locator('#events li.stop').allTextContents();
  if (replans.length > 0) {
    assert.equal(state, 'completed', events);
    assert.match(replans[0], /radar:box_1: new path spliced in .* never stopped/);
    assert.equal(stops.length, 0, events);
    log(`page shows: ${replans[0]}`);
  } else {
    assert.equal(state, 'needs_instruction', events);
    assert.ok(stops.length >= 1, `neither a splice nor a stop shown: ${events}`);
    assert.match(stops[0], /stopped safely .*radar:box_1/);
    assert.doesNotMatch(events, /stopped_on_contact \([^)]*box_1/, 'no contact with the box');
    log(`page shows a safe stop: ${stops[0]}`);
  }
  await page.screenshot({ path: join(outDir, 'obstacle-avoided.png') });

  // Drag the box 10 cm along x, then remove it with the button.
  const before = (await api('GET', '/api/world/obstacles')).json[0].position_m;
  const [bx, by] = await clickAt(before[0], before[1]);
  const [tx] = await clickAt(before[0] + 0.1, before[1]);
  await page.mouse.move(bx, by);
  await page.mouse.down();
  await page.mouse.move((bx + tx) / 2, by, { steps: 3 });
  await page.mouse.move(tx, by, { steps: 3 });
  await page.mouse.up();
  let moved;
  for (let i = 0; i < 50; i += 1) {
    moved = (await api('GET', '/api/world/obstacles')).json[0].position_m;
    if (Math.abs(moved[0] - before[0] - 0.1) < 0.01) break;
    await new Promise((r) => setTimeout(r, 100));
  }
  assert.ok(Math.abs(moved[0] - before[0] - 0.1) < 0.01, `dragged to ${moved}, from ${before}`);
  assert.ok(Math.abs(moved[2] - before[2]) < 1e-9, 'the height is kept');
  log('box dragged 10 cm');
  await page.click('#box-remove');
  await page.waitForFunction(() => document.getElementById('table-view').dataset.boxes === '0', null, { timeout: 5_000 });
  assert.equal((await api('GET', '/api/world/obstacles')).json.length, 0);
  log('box removed');
  assert.deepEqual(errors, [], 'no page errors');
} finally {
  await browser.close();
}
