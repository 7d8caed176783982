// The cell editor in headless Debian Chromium (run by tests/editor_browser.rs): ada builds a
// new cell with the page only, from an empty world for the shipped MANUTEC r3.
//
// 1. She creates the world `vial-cell`, takes control of its editing and models the classes
//    as a tree: `fixture`, `part` (movable) with a new `vial` (15 N grip force), `container`
//    with a new `tray` (two places). An inheritance cycle is refused next to the field.
// 2. She adds the objects: a table, a rack on it, two vials on the rack (the second dragged to
//    its place in the top view), the tray `tray_1`, and a post from a binary STL made here (a closed
//    cylinder of 1000 triangles) uploaded through the file input with its progress shown.
// 3. She jogs the arm (buttons, keys, a joint) above the first vial and down to it, reading
//    the pose the page shows, and takes the vial class's `pre` and `grip` as offsets from that
//    vial (the closed jaws are refused by the exact check at the vial's top; she opens them
//    and goes down round it); the same above the tray for the tray class's `pre` and `place`.
//    Then the tray's two
//    slots, at the height of its `place`: three slots for a capacity of two are refused next to
//    the slots field.
// 4. She composes `put vial_1 → tray_1`, `put vial_2 → tray_1` in the plan editor (a wrong
//    target is flagged on its line while she composes), saves it as `two-vials`, saves and
//    undoes a scratch plan, and releases control.
// 5. On the workbench she chooses the new world and teaches `put, vial_1, tray_1` with the
//    rules that have no action rules (every question answered as the hand-written rules would:
//    operator.mjs), accepts, and `put, vial_2, tray_1` then runs with no question.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_TOKEN=… node tests/browser/editor.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { decodePng } from './png.mjs';
import { closedCylinderStl } from './stl.mjs';
import { operatorAt, stateOf } from './operator.mjs';

const url = process.env.WISMO_URL;
const token = process.env.WISMO_TOKEN;
assert.ok(url, 'set WISMO_URL');
const withToken = (u) => (token ? `${u}#token=${token}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
mkdirSync(outDir, { recursive: true });
const log = (m) => console.log(`editor: ${m}`);
const shot = (page, name) => page.screenshot({ path: join(outDir, `editor-${name}.png`), fullPage: true });
const WORLD = 'vial-cell';
const started = Date.now();

/** Reads the server's state for an assertion (never to drive the page). */
async function readBack(path) {
  const res = await fetch(new URL(path, url), { headers: { authorization: `Bearer ${token}` } });
  assert.ok(res.ok, `${path}: ${res.status}`);
  return res.json();
}

const browser = await launch({ width: 1500, height: 1100 });
const errors = [];
const page = browser.page;
page.on('pageerror', (e) => errors.push(String(e)));
page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });

/** Runs `fn` (clicks on the page) and waits until the page has handled its request. */
async function act(fn) {
  const before = Number(await page.$eval('body', (b) => b.dataset.seq ?? 0));
  await fn();
  await page.waitForFunction((b) => Number(document.body.dataset.seq ?? 0) > b, before, { timeout: 60000 });
}

/** The words next to a field (`data-for`). */
const errorAt = (key) => page.$eval(`.field-error[data-for="${key}"]`, (e) => e.textContent);

async function assertNoErrorAt(key) {
  assert.equal(await errorAt(key), '', `no refusal at ${key}`);
}

async function newClass({ name, parent, movable, grip, capacity }) {
  await page.click('#new-class');
  await page.fill('#class-name', name);
  await page.selectOption('#class-parent', parent ?? '');
  await page.selectOption('#class-movable', movable === undefined ? '' : String(movable));
  await page.fill('#class-grip', grip === undefined ? '' : String(grip));
  await page.fill('#class-capacity', capacity === undefined ? '' : String(capacity));
  await act(() => page.click('#class-save'));
  await assertNoErrorAt('class-form');
  await assertNoErrorAt('class-name');
  assert.ok(await page.$(`#tree li[data-class="${name}"]`), `${name} is in the tree`);
}

async function newObject({ name, cls, box, cylinder, on, at, fixed, mesh }) {
  await page.click('#new-object');
  await page.fill('#obj-name', name);
  await page.selectOption('#obj-class', cls);
  if (box) {
    await page.selectOption('#obj-shape', 'box');
    for (const [i, k] of ['sx', 'sy', 'sz'].entries()) await page.fill(`#obj-${k}`, String(box[i]));
  }
  if (cylinder) {
    await page.selectOption('#obj-shape', 'cylinder');
    await page.fill('#obj-radius', String(cylinder[0]));
    await page.fill('#obj-height', String(cylinder[1]));
  }
  if (mesh) {
    await page.selectOption('#obj-shape', 'mesh');
    await act(() => page.setInputFiles('#obj-mesh-file', mesh));
    assert.equal(await page.$eval('#obj-mesh-progress', (p) => p.value), 1, 'the upload progress reached its end');
    const status = await page.$eval('#obj-mesh-status', (e) => e.textContent);
    assert.match(status, new RegExp(`parts/${mesh.name.replace('.', '\\.')}: 1000 triangles`), status);
    await page.fill('#obj-mesh-scale', '0.001');
  }
  await page.selectOption('#obj-on', on ?? '');
  if (on) {
    // Choosing what it stands on puts it on its top: the height shown is that top, in mm.
    const z = Number(await page.inputValue('#obj-z'));
    assert.equal(z, at[2], `${name} on ${on}: the height offered is ${on}'s top`);
  }
  for (const [i, k] of ['x', 'y', 'z'].entries()) await page.fill(`#obj-${k}`, String(at[i]));
  await page.fill('#obj-yaw', '0');
  if (fixed) await page.check('#obj-fixed');
  else await page.uncheck('#obj-fixed');
  await act(() => page.click('#obj-save'));
  await assertNoErrorAt('object-form');
  assert.ok(await page.$(`#tree li[data-class="${cls}"] li[data-object="${name}"]`), `${name} is under ${cls} in the tree`);
  assert.ok(await page.$(`#top-view g[data-object="${name}"]`), `${name} is drawn in the top view`);
}

/** Where the page shows an object, world mm (the tree's "at (x, y, z) mm"). */
async function shownAt(name) {
  const text = await page.$eval(`#tree li[data-object="${name}"] > .pos`, (e) => e.textContent);
  const m = /at \((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\) mm/.exec(text);
  assert.ok(m, `${name}: ${text}`);
  return m.slice(1).map(Number);
}

/** The tool pose the jog panel shows, mm and degrees. */
const pose = () => page.$eval('#pose', (e) => ({ x: Number(e.dataset.x), y: Number(e.dataset.y), z: Number(e.dataset.z), yaw: Number(e.dataset.yaw) }));

/** One tool jog of `d` mm along `axis`: the step typed, then the button or a key. */
async function jogBy(axis, d, { key } = {}) {
  await page.fill('#step-mm', String(Math.round(Math.abs(d) * 10) / 10));
  const before = await pose();
  if (key) {
    await page.click('#pose');
    await act(() => page.keyboard.press(key));
  } else {
    await act(() => page.click(`.tool-jog button[data-tool="${axis}"][data-dir="${d > 0 ? 1 : -1}"]`));
  }
  const refused = await page.$eval('#jog-error', (e) => e.textContent);
  assert.equal(refused, '', `jog ${axis} ${d} mm from ${JSON.stringify(before)}: ${refused}`);
  const after = await pose();
  assert.ok(Math.abs(after[axis] - before[axis] - d) < 0.5, `jog ${axis} by ${d} mm moved ${after[axis] - before[axis]} mm`);
}

/** Jogs the tool until the pose shown is `target` (world mm): up first, down last, as a
 * person does to keep clear of what is on the table, in steps of at most 100 mm. */
async function jogTo(target, { keys = false } = {}) {
  const order = target.z > (await pose()).z ? ['z', 'x', 'y'] : ['x', 'y', 'z'];
  for (const axis of order) {
    for (let i = 0; i < 40; i++) {
      const d = target[axis] - (await pose())[axis];
      if (Math.abs(d) < 0.3) break;
      const step = Math.sign(d) * Math.min(Math.abs(d), 100);
      const key = keys && axis === 'z' ? (step > 0 ? 'PageUp' : 'PageDown') : undefined;
      await jogBy(axis, step, { key });
    }
  }
  const p = await pose();
  for (const axis of ['x', 'y', 'z']) assert.ok(Math.abs(p[axis] - target[axis]) < 0.5, `at ${axis}: ${JSON.stringify(p)} for ${JSON.stringify(target)}`);
}

/** Takes the tool pose as `position` of class `cls`, offset from `relativeTo`'s frame. */
async function takeAs(position, cls, relativeTo) {
  await page.fill('#take-position', position);
  await page.selectOption('#take-owner', `class:${cls}`);
  await page.selectOption('#take-frame', 'object');
  await page.selectOption('#take-relative', relativeTo);
  await act(() => page.click('#take'));
  assert.equal(await errorAt('take'), '', `take ${position} of ${cls}`);
  const text = await page.$eval(`#tree li[data-class="${cls}"] > .pos`, (e) => e.textContent);
  const m = new RegExp(`${position} Δ \\((-?[\\d.]+), (-?[\\d.]+), (-?[\\d.]+)\\) mm`).exec(text);
  assert.ok(m, `${cls} shows ${position}: ${text}`);
  return m.slice(1).map(Number);
}

/** The client point of world point (x, y) in metres in the top view. */
const topViewPoint = (x, y) => page.$eval('#top-view', (svg, [wx, wy]) => {
  const m = svg.getScreenCTM();
  return [m.a * wx + m.c * -wy + m.e, m.b * wx + m.d * -wy + m.f];
}, [x, y]);

const near = (a, b, tol, what) => assert.ok(Math.abs(a - b) <= tol, `${what}: ${a} is not within ${tol} of ${b}`);

try {
  // Without the viewer while building: a software-rendered viewer would starve the machine
  // (it is checked once the cell is built).
  await page.goto(withToken(new URL('/editor.html?viewer=off', url).href));
  await page.waitForSelector('body[data-ready="true"]');
  assert.equal(await page.$eval('#viewer-note', (e) => e.textContent), 'viewer off');

  // 1. A new world: an empty cell for the MANUTEC r3; control of its editing.
  await page.fill('#operator', 'ada');
  await page.click('#new-world summary');
  await page.fill('#new-name', WORLD);
  await page.selectOption('#new-kind', 'robot');
  await page.selectOption('#new-robot', 'manutec_r3');
  await act(() => page.click('#create-world'));
  assert.equal(await page.$eval('#status', (e) => e.dataset.world), WORLD);
  assert.equal(await page.$$eval('#tree li[data-object]', (l) => l.length), 0, 'an empty cell has no objects');
  assert.ok(await page.$('#initial-state li[data-fact="robot.at"]'), 'the arm starts at home');
  await act(() => page.click('#take-control'));
  assert.equal(await page.$eval('#editor-status', (e) => e.dataset.editor), 'ada');

  await newClass({ name: 'fixture', parent: 'object', movable: false });
  await newClass({ name: 'part', parent: 'object', movable: true });
  await newClass({ name: 'vial', parent: 'part', grip: 15 });
  await newClass({ name: 'container', parent: 'object', movable: false });
  await newClass({ name: 'tray', parent: 'container', capacity: 2 });
  assert.ok(await page.$('#tree li[data-class="part"] li[data-class="vial"]'), 'vial is drawn under part');
  assert.ok(await page.$('#tree li[data-class="container"] li[data-class="tray"]'), 'tray is drawn under container');
  // A cycle: part under vial, which is under part. Refused, in words, next to the form.
  await page.click('#tree li[data-class="part"] > .item');
  await page.selectOption('#class-parent', 'vial');
  await act(() => page.click('#class-save'));
  const cycle = await errorAt('class-parent');
  assert.match(cycle, /inherits from itself/, `the cycle is refused in words next to the parent: ${cycle}`);
  assert.equal((await readBack(`/api/worlds/${WORLD}`)).document.classes.find((c) => c.name === 'part').parent, 'object', 'nothing stored');
  await page.selectOption('#class-parent', 'object');
  await act(() => page.click('#class-save'));
  await assertNoErrorAt('class-parent');
  log('classes modelled: fixture, part › vial (15 N), container › tray (capacity 2)');

  // 2. The objects.
  await newObject({ name: 'table', cls: 'fixture', box: [600, 1200, 720], at: [850, 0, 0], fixed: true });
  await newObject({ name: 'rack', cls: 'fixture', box: [100, 340, 40], on: 'table', at: [-50, 350, 720], fixed: true });
  await newObject({ name: 'vial_1', cls: 'vial', cylinder: [20, 100], on: 'rack', at: [0, -110, 40] });
  await newObject({ name: 'vial_2', cls: 'vial', cylinder: [20, 100], on: 'rack', at: [0, 110, 40] });
  await newObject({ name: 'tray_1', cls: 'tray', box: [200, 300, 60], on: 'table', at: [-100, -300, 720], fixed: true });
  const stl = closedCylinderStl(30, 150, 250);
  assert.equal(stl.readUInt32LE(80), 1000, 'the STL has 1000 triangles');
  await newObject({ name: 'post', cls: 'fixture', mesh: { name: 'post.stl', mimeType: 'model/stl', buffer: stl }, on: 'table', at: [150, 0, 720], fixed: true });
  assert.equal((await readBack(`/api/worlds/${WORLD}`)).document.objects.find((o) => o.name === 'post').geometry.mesh.file, 'parts/post.stl');
  // The vials start out on the rack in the symbolic state.
  assert.match(await page.$eval('#initial-state li[data-fact="vial_1.location"]', (e) => e.textContent), /= rack/);

  // vial_2 is dragged in the top view from the rack's end to its middle (110 mm to -y).
  const [vx, vy] = (await shownAt('vial_2')).map((v) => v / 1000);
  const from = await topViewPoint(vx, vy);
  const to = await topViewPoint(vx, vy - 0.11);
  await page.mouse.move(from[0], from[1]);
  await page.mouse.down();
  await page.mouse.move((from[0] + to[0]) / 2, (from[1] + to[1]) / 2, { steps: 4 });
  await page.mouse.move(to[0], to[1], { steps: 4 });
  await act(() => page.mouse.up());
  await assertNoErrorAt('object-form');
  const moved = await shownAt('vial_2');
  near(moved[0], vx * 1000, 6, 'vial_2 x after the drag');
  near(moved[1], vy * 1000 - 110, 6, 'vial_2 y after the drag');
  const vial2 = (await readBack(`/api/worlds/${WORLD}`)).document.objects.find((o) => o.name === 'vial_2');
  near(vial2.placement.offset_m[1] * 1000, 0, 6, 'vial_2 stored on the rack near its middle');
  assert.equal(vial2.placement.offset_m[2], 0.04, 'the drag keeps its height');
  await shot(page, 'objects');
  log(`objects placed; vial_2 dragged to ${moved.join(', ')} mm`);

  // 3. Jog and capture. The arm first: one joint out and back.
  await page.waitForSelector('#joints tr[data-joint="0"]');
  const j0 = () => page.$eval('#joints tr[data-joint="0"] td:nth-child(2)', (e) => parseFloat(e.textContent));
  const j0Before = await j0();
  await page.fill('#step-deg', '5');
  await act(() => page.click('#joints tr[data-joint="0"] button[data-dir="1"]'));
  near(await j0(), j0Before + 5, 0.05, 'joint 1 after +5°');
  await act(() => page.click('#joints tr[data-joint="0"] button[data-dir="-1"]'));
  near(await j0(), j0Before, 0.05, 'joint 1 back');
  await page.selectOption('#jog-frame', 'world');
  const [ax, ay, az] = await shownAt('vial_1');
  await jogTo({ x: ax, y: ay, z: az + 250 }, { keys: true });
  const pre = await takeAs('pre', 'vial', 'vial_1');
  [0, 0, 250].forEach((v, i) => near(pre[i], v, 0.5, `vial pre ${'xyz'[i]}`));
  // Down towards the grip with the jaws closed: the exact check stops them at the vial's top;
  // the step that would go into the vial is refused with the reason, the arm where it was.
  await jogTo({ x: ax, y: ay, z: az + 140 });
  await page.fill('#step-mm', '40');
  await act(() => page.click('.tool-jog button[data-tool="z"][data-dir="-1"]'));
  const stop = await page.$eval('#jog-error', (e) => [e.textContent, e.dataset.cause]);
  assert.equal(stop[1], 'contact', `the jaws into the vial are refused: ${stop[0]}`);
  assert.match(stop[0], /vial_1/, stop[0]);
  near((await pose()).z, az + 140, 0.5, 'a refused jog leaves the arm where it was');
  // The jaws opened, down round the vial to 60 mm up it: the grip.
  await act(() => page.click('#jaws-open'));
  const jaws = Number(await page.$eval('#pose', (e) => e.dataset.jaws));
  assert.ok(jaws > 40, `the jaws open wider than the vial: ${jaws} mm`);
  await jogTo({ x: ax, y: ay, z: az + 60 });
  const grip = await takeAs('grip', 'vial', 'vial_1');
  [0, 0, 60].forEach((v, i) => near(grip[i], v, 0.5, `vial grip ${'xyz'[i]}`));
  await jogTo({ x: ax, y: ay, z: az + 250 });
  await shot(page, 'captured-vial');
  const [cx, cy, cz] = await shownAt('tray_1');
  await jogTo({ x: cx, y: cy, z: cz + 320 });
  const cpre = await takeAs('pre', 'tray', 'tray_1');
  [0, 0, 320].forEach((v, i) => near(cpre[i], v, 0.5, `tray pre ${'xyz'[i]}`));
  // The place: the held vial 5 mm above the tray's floor (60 mm), gripped 60 mm up.
  await jogTo({ x: cx, y: cy, z: cz + 125 });
  const place = await takeAs('place', 'tray', 'tray_1');
  [0, 0, 125].forEach((v, i) => near(place[i], v, 0.5, `tray place ${'xyz'[i]}`));
  await jogTo({ x: cx, y: cy, z: cz + 320 });
  await act(() => page.click('#jaws-close'));
  assert.equal(Number(await page.$eval('#pose', (e) => e.dataset.jaws)), 0, 'the jaws closed');
  await act(() => page.click('#jog-home'));
  const positions = (await readBack(`/api/world?world=${WORLD}`)).objects.find((o) => o.name === 'vial_2').positions.map((p) => p.name);
  assert.deepEqual(positions.sort(), ['grip', 'pre'], 'vial_2 inherits the class positions');
  log(`positions taken by jogging: vial pre ${pre}, grip ${grip}; tray pre ${cpre}, place ${place}`);

  // The tray's places: three slots for a capacity of two are refused; two are stored.
  await page.click('#tree li[data-class="tray"] > .item');
  await page.selectOption('#class-layout', 'slots');
  await page.fill('#class-slots', `0, -70, ${place[2]}\n0, 0, ${place[2]}\n0, 70, ${place[2]}`);
  await act(() => page.click('#class-save'));
  const slots = await errorAt('class-slots');
  assert.match(slots, /3 slots.*capacity 2/, `the slot count is refused next to the slots: ${slots}`);
  await page.fill('#class-slots', `0, -70, ${place[2]}\n0, 70, ${place[2]}`);
  await act(() => page.click('#class-save'));
  await assertNoErrorAt('class-slots');
  assert.match(await page.$eval('#tree li[data-class="tray"]', (e) => e.textContent), /2 slots/);

  // 4. The plan, composed from the operators and the objects, checked line by line.
  const checked = (text) => page.waitForFunction((t) => document.getElementById('plan-verdict').dataset.checked === t, text);
  await page.click('#plan-add');
  await page.selectOption('#plan-lines li[data-line="1"] .p-operator', 'put');
  await page.selectOption('#plan-lines li[data-line="1"] .p-gripped', 'vial_1');
  await page.selectOption('#plan-lines li[data-line="1"] .p-target', 'rack');
  await checked('put, vial_1, rack');
  const wrong = await page.$eval('#plan-lines li[data-line="1"] .verdict', (e) => e.textContent);
  assert.match(wrong, /container/, `a put into the rack is flagged on its line: ${wrong}`);
  await page.selectOption('#plan-lines li[data-line="1"] .p-target', 'tray_1');
  await checked('put, vial_1, tray_1');
  await page.click('#plan-add');
  await page.selectOption('#plan-lines li[data-line="2"] .p-gripped', 'vial_2');
  await page.selectOption('#plan-lines li[data-line="2"] .p-target', 'tray_1');
  await checked('put, vial_1, tray_1\nput, vial_2, tray_1');
  assert.deepEqual(await page.$$eval('#plan-lines .verdict', (l) => l.map((x) => x.textContent)), ['✓', '✓']);
  assert.equal(await page.$eval('#plan-verdict', (e) => e.dataset.ok), 'true');
  await page.fill('#plan-name', 'two-vials');
  await page.fill('#plan-description', 'both vials into the tray');
  await act(() => page.click('#plan-save'));
  await assertNoErrorAt('plan');
  // A scratch plan saved and undone.
  await page.fill('#plan-name', 'scratch');
  await act(() => page.click('#plan-save'));
  assert.ok(await page.$('#plan-pick option[value="scratch"]'));
  const changes = Number(await page.$eval('body', (b) => b.dataset.changes));
  assert.match(await page.$eval('#history li:first-child', (e) => e.textContent), /plans\/scratch/);
  await act(() => page.click('#undo'));
  assert.equal(await page.$('#plan-pick option[value="scratch"]'), null, 'the undo took the scratch plan away');
  assert.ok(Number(await page.$eval('body', (b) => b.dataset.changes)) > changes, 'the undo is a change of its own');
  await shot(page, 'plan');
  await act(() => page.click('#release-control'));
  assert.equal(await page.$eval('#editor-status', (e) => e.dataset.editor), '');
  const saved = (await readBack(`/api/worlds/${WORLD}`)).document;
  assert.deepEqual(saved.plans.map((p) => p.name), ['two-vials']);
  assert.deepEqual(saved.plans[0].operations, [
    { operator: 'put', gripped: 'vial_1', target: 'tray_1' },
    { operator: 'put', gripped: 'vial_2', target: 'tray_1' },
  ]);
  assert.equal(saved.classes.find((c) => c.name === 'vial').attributes.grip_force_n, 15);
  assert.equal(saved.classes.find((c) => c.name === 'tray').slots.length, 2);
  log(`world ${WORLD} saved after ${Number(await page.$eval('body', (b) => b.dataset.changes))} changes (${Math.round((Date.now() - started) / 1000)} s)`);

  // The editor with its viewer: it shows the world's editing cell from the live stream.
  const viewerPage = await browser.context.newPage();
  await viewerPage.goto(new URL(`/editor.html?world=${WORLD}`, url).href);
  await viewerPage.waitForSelector('body[data-ready="true"]');
  assert.match(await viewerPage.$eval('#viewer', (f) => f.getAttribute('src') ?? ''), /^\/viewer\/index\.html\?url=/);
  const { recording_id: cellRecording } = await readBack(`/api/viz?world=${WORLD}`);
  assert.ok(cellRecording, 'the editing cell has a recording on the live stream');
  await viewerPage.waitForFunction(() => document.getElementById('viewer').dataset.recording, null, { timeout: 90000 });
  assert.equal(await viewerPage.$eval('#viewer', (f) => f.dataset.recording), cellRecording, 'the viewer shows the editing cell');
  // And draws it: the arm's orange, a colour the viewer's own UI never uses.
  let orange = 0;
  const drawBy = Date.now() + 90_000;
  while (Date.now() < drawBy) {
    await viewerPage.waitForTimeout(2_000);
    const { width, height, channels, pixels } = decodePng(await viewerPage.locator('#viewer').screenshot());
    orange = 0;
    for (let i = 0; i < width * height; i++) {
      const [r, g, b] = [pixels[i * channels], pixels[i * channels + 1], pixels[i * channels + 2]];
      if (r > 150 && g > 60 && g < 170 && b < 80 && r - g > 50) orange++;
    }
    if (orange > 400) break;
  }
  await shot(viewerPage, 'viewer');
  assert.ok(orange > 400, `the viewer draws the editing cell's arm (${orange} arm-coloured pixels)`);
  await viewerPage.close();
  log(`the viewer shows the editing cell's recording ${cellRecording}`);

  // 5. Teaching on the workbench, in the new world.
  const bench = await browser.context.newPage();
  bench.on('pageerror', (e) => errors.push(`workbench: ${e}`));
  await bench.goto(withToken(new URL('/index.html?viewer=off', url).href));
  await bench.waitForSelector('body[data-ready="true"]');
  await bench.fill('#operator', 'ada');
  await bench.selectOption('#world-pick', WORLD);
  await bench.waitForFunction((w) => document.body.dataset.world === w, WORLD);
  assert.equal(await bench.$eval('#world-name', (e) => e.textContent), WORLD);
  assert.ok(await bench.$('#plan-pick option[value="two-vials"]'), 'the world\'s plan is offered');
  const { press, teachUntilReview } = operatorAt(url, { log, shot: (p, n) => shot(p, `bench-${n}`) });
  await bench.fill('#plan-text', 'put, vial_1, tray_1');
  await bench.check('#rules-subset');
  for (const name of await bench.$$eval('#rule-choices input', (l) => l.map((i) => i.value))) {
    if (['rules/handling/classify.rules', 'rules/learned'].includes(name)) await bench.check(`#rule-choices input[value="${name}"]`);
    else await bench.uncheck(`#rule-choices input[value="${name}"]`);
  }
  await bench.check('#start-paused');
  assert.equal(await press(bench, '#create', 'none'), 'paused');
  assert.equal(await press(bench, '#run', 'paused'), 'needs_instruction');
  const sessionId = await bench.$eval('#status', (e) => e.dataset.session);
  assert.equal((await readBack(`/api/sessions/${sessionId}`)).world, WORLD, 'the session runs in the new world');
  const asked = await teachUntilReview(bench, 'vial_1', 'tray_1');
  assert.equal(asked, 9, 'a put takes nine actions');
  assert.match(await bench.$eval('#rules-text', (e) => e.textContent), /\?g isa vial/);
  assert.equal(await press(bench, '#accept', 'reviewing'), 'completed');
  log(`put taught in ${WORLD} with ${asked} questions, accepted`);

  await bench.fill('#plan-text', 'put, vial_2, tray_1');
  assert.equal(await press(bench, '#create', 'completed'), 'paused');
  assert.equal(await press(bench, '#run', 'paused'), 'completed');
  assert.equal(await bench.$eval('#status', (e) => e.dataset.questions), '0', 'no question');
  const why = await bench.$$eval('#why li', (l) => l.map((x) => [x.className, x.textContent]));
  assert.ok(why.length >= 9, why.join('\n'));
  for (const [cls, text] of why) {
    assert.equal(cls, 'auto', text);
    assert.match(text, /— rule (put_vial_tray|grasp_vial)_\d+/, text);
  }
  const second = await readBack(`/api/sessions/${await bench.$eval('#status', (e) => e.dataset.session)}`);
  assert.equal(second.symbolic_state['vial_2.location'], 'tray_1', JSON.stringify(second.symbolic_state));
  await shot(bench, 'autonomous');
  log(`put, vial_2, tray_1 ran with no question (${why.length} actions)`);
  assert.equal(await stateOf(bench), 'completed');

  // The browser logs the refusals provoked above as failed loads: the cycle and the slots
  // (400), the jaws into the vial (422).
  const refusals = (code) => errors.filter((x) => x.includes(`status of ${code}`)).length;
  assert.equal(refusals(400), 2, errors.join('\n'));
  assert.equal(refusals(422), 1, errors.join('\n'));
  const unexpected = errors.filter((x) => !/re_viewer|ERR_NAME_NOT_RESOLVED|ERR_CONNECTION_REFUSED|status of 400|status of 422/.test(x));
  assert.deepEqual(unexpected, [], 'no other page errors');
  log(`done in ${Math.round((Date.now() - started) / 1000)} s`);
} finally {
  await browser.close();
}
