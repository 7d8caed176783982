// Loads the workbench page in headless Debian Chromium and checks what a person would see:
// the world panel lists every object of the world with its numbers in mm and degrees, and the
// embedded Rerun viewer has started (WebGL2 canvas) and draws the arm. Saves screenshots to $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_OUTPUT_DIR=tests/output node tests/browser/workbench.mjs
// (the Rust test `wismo-tests/tests/browser.rs` starts the server and runs this).
import assert from 'node:assert/strict';
import { mkdirSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { decodePng } from './png.mjs';

const url = process.env.WISMO_URL;
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url, 'set WISMO_URL to the workbench URL');
mkdirSync(outDir, { recursive: true });

const step = (msg) => console.log(`browser: ${msg}`);

const world = await (await fetch(new URL('/api/world', url))).json();
assert.ok(world.objects.length > 0, 'the world has objects');

const browser = await launch({ width: 1400, height: 860 });

try {
  const { page } = browser;
  const consoleErrors = [];
  page.on('pageerror', (err) => consoleErrors.push(String(err)));

  await page.goto(url, { waitUntil: 'domcontentloaded' });
  await page.waitForSelector('body[data-ready]', { timeout: 30_000 });
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true',
    `page failed: ${await page.textContent('#status')}`);
  step('page loaded');

  // The world panel: every object, with its class; every class in the tree.
  for (const o of world.objects) {
    const item = page.locator(`#objects [data-object="${o.name}"]`);
    assert.equal(await item.count(), 1, `object ${o.name} listed once`);
    assert.match(await item.textContent(), new RegExp(o.class));
  }
  for (const c of world.classes) {
    assert.equal(await page.locator(`#classes [data-class="${c.name}"]`).count(), 1, `class ${c.name} in the tree`);
  }
  assert.equal(await page.locator('#initial-state li').count(), world.initial_state.length);
  step(`world panel lists ${world.objects.length} objects and ${world.classes.length} classes`);
  // Numbers with units, rounded (mm, degrees): no raw metres with 17 digits, no 1e-17 noise,
  // and no path of the server's machine anywhere on the page.
  const shown = await page.textContent('main');
  assert.doesNotMatch(shown, /\d\.\d{5,}|\de-\d/, 'numbers are rounded');
  assert.doesNotMatch(shown, /\/(tmp|home|work|root|usr)\//, 'no server path on the page');
  assert.match(await page.textContent('#objects'), /\(-?\d+\.\d, -?\d+\.\d, -?\d+\.\d\) mm/, 'positions in mm');
  assert.match(await page.textContent('#robot'), /-?\d+\.\d°/, 'joint angles in degrees');
  // The arm's kinematics as the server derived them (the r3: upper arm 0.50 m, no offsets) and
  // the branches served, the one in use marked.
  assert.match(await page.textContent('#robot [data-kinematics="derived"]'), /upper arm \(J2 → J3\)500\.0 mm/);
  assert.equal(await page.locator('#robot [data-branch]').count(), world.robot.branches.length);
  assert.match(await page.textContent(`#robot [data-branch="${world.robot.branch_in_use}"]`), /in use/);

  // The embedded viewer: our server's copy, pointed at our gRPC server.
  const src = await page.getAttribute('#viewer', 'src');
  assert.match(src, /^\/viewer\/index\.html\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A\d+%2Fproxy/);
  const frame = page.frame({ url: /\/viewer\/index\.html/ });
  assert.ok(frame, 'viewer iframe loaded');
  assert.ok(await frame.evaluate(() => !!document.createElement('canvas').getContext('webgl2')),
    'WebGL2 available in the viewer frame');
  const canvas = frame.locator('#the_canvas_id');
  await canvas.waitFor({ state: 'visible', timeout: 120_000 });
  const box = await canvas.boundingBox();
  assert.ok(box && box.width > 300 && box.height > 300, `viewer canvas is large (${JSON.stringify(box)})`);
  step('viewer canvas is up');

  // Wait until the arm is drawn: the robot's orange is a colour the viewer's own UI never uses.
  let orange = 0;
  let shot;
  const deadline = Date.now() + 90_000;
  while (Date.now() < deadline) {
    await page.waitForTimeout(2_000);
    shot = await page.locator('#viewer').screenshot();
    const { width, height, channels, pixels } = decodePng(shot);
    orange = 0;
    for (let i = 0; i < width * height; i++) {
      const [r, g, b] = [pixels[i * channels], pixels[i * channels + 1], pixels[i * channels + 2]];
      if (r > 150 && g > 60 && g < 170 && b < 80 && r - g > 50) orange++;
    }
    if (orange > 400) break;
  }
  writeFileSync(join(outDir, 'viewer.png'), shot);
  await page.screenshot({ path: join(outDir, 'workbench.png') });
  step(`screenshots in ${outDir}; ${orange} arm-coloured pixels in the viewer`);
  assert.ok(orange > 400, `the viewer draws the arm (${orange} arm-coloured pixels)`);
  assert.deepEqual(consoleErrors, [], 'no uncaught errors on the page');
  console.log('browser: 1 passed, 0 failed');
} finally {
  await browser.close();
}
