// The recordings page opens a session at an operation (tests/recordings_browser.rs sets up a
// server in which a two-operation plan session has run; WISMO_SESSION names it). Checks what a
// reviewer sees: the session's summary (operations, actions, gross motions, duration, size),
// one button per operation, and the embedded Rerun viewer opened on the session's own
// recording with the time cursor at the operation's start, in the review layout the recording
// carries. The cursor, read back from the viewer's handle, is at the summary's start time
// (nanoseconds, as the recording's own sim_time range over its duration shows). The oracle for
// "the viewer shows it there": the 3-D cell view drawn at operation 1's
// start (the arm at home) and at operation 2's start (the arm where the first put left it)
// differ, and each is drawn again the same when opened once more. Screenshots to
// $WISMO_OUTPUT_DIR.
//
// Usage: WISMO_URL=http://127.0.0.1:PORT/ WISMO_SESSION=<name> node tests/browser/recordings.mjs
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { launch } from './launch.mjs';
import { decodePng } from './png.mjs';

const url = process.env.WISMO_URL;
const session = process.env.WISMO_SESSION;
const withToken = (u) => (process.env.WISMO_TOKEN ? `${u}#token=${process.env.WISMO_TOKEN}` : u);
const outDir = process.env.WISMO_OUTPUT_DIR ?? 'tests/output';
assert.ok(url && session, 'set WISMO_URL and WISMO_SESSION');
mkdirSync(outDir, { recursive: true });
const step = (msg) => console.log(`recordings: ${msg}`);
const api = async (path) => (await fetch(new URL(path, url))).json();

const browser = await launch({ width: 1800, height: 1100 });

/** Opens operation `op` (1-based) of the session and waits until the viewer has drawn the arm
 * and its drawing has settled; returns the viewer's pixels. */
async function openAt(page, op, shot) {
  const row = page.locator(`#recordings tr[data-name="${session}"]`);
  await row.locator(`button.op[data-op="${op}"]`).click();
  await page.waitForSelector(`body[data-viewing="${session}/op${op}"]`);
  const frame = await (await page.waitForSelector('#viewer')).contentFrame();
  await frame.waitForURL(/\/viewer\/index\.html\?url=/, { timeout: 30_000 });
  await frame.locator('#the_canvas_id').waitFor({ state: 'visible', timeout: 120_000 });
  // The page moves the cursor through the viewer's handle once the recording has loaded.
  await page.waitForSelector('#viewer[data-cursor]', { timeout: 200_000 });
  assert.equal(await page.getAttribute('#viewer', 'data-cursor'), 'set', await page.textContent('#error'));
  let last = null;
  let stable = 0;
  const deadline = Date.now() + 120_000;
  while (Date.now() < deadline) {
    await page.waitForTimeout(2_000);
    const png = decodePng(await page.locator('#viewer').screenshot({ timeout: 120_000 }));
    if (arm(png) > 150 && last && same(cell(last), cell(png))) stable++;
    else stable = 0;
    last = png;
    if (stable >= 2) break;
  }
  await page.screenshot({ path: join(outDir, shot), timeout: 120_000 });
  assert.ok(stable >= 2, `the viewer settled on operation ${op} (arm pixels ${arm(last)})`);
  return { png: last, cursor: await cursor(frame) };
}

/** What the viewer's handle says of its active recording's `sim_time` cursor. */
function cursor(frame) {
  return frame.evaluate(() => {
    const h = window._handle ?? window.wismoHandle; // wismoHandle: see web/recordings.js
    const id = h.get_active_recording_id();
    return {
      id,
      timeline: h.get_active_timeline(id),
      playing: h.get_playing(id),
      time: h.get_time_for_timeline(id, 'sim_time'),
      range: h.get_timeline_time_range(id, 'sim_time'),
    };
  });
}

/** One frame of the viewer's playback at 60 Hz, in seconds: how close the cursor must be. */
const FRAME_S = 1 / 60;

/** Checks that the viewer is paused on `sim_time` at `startS` seconds, in the unit its
 * timeline range says: the range spans the summary's simulated duration `durationS`. */
function assertCursorAt(c, startS, durationS, what) {
  assert.equal(c.timeline, 'sim_time', `${what}: the sim_time timeline is active`);
  assert.equal(c.playing, false, `${what}: paused`);
  const [min, max] = [Number(c.range?.min), Number(c.range?.max)];
  assert.ok(Number.isFinite(min) && Number.isFinite(max), `${what}: a sim_time range ${JSON.stringify(c.range)}`);
  // The unit of the handle's times, from the recording itself: its range over its duration.
  const perS = (max - min) / durationS;
  assert.ok(Math.abs(perS / 1e9 - 1) < 0.05, `${what}: the handle speaks nanoseconds (${perS} per s)`);
  assert.ok(Math.abs(c.time / 1e9 - startS) < FRAME_S,
    `${what}: the cursor at ${c.time / 1e9} s, the operation starts at ${startS} s`);
}

/** Arm-coloured (the robot's orange) pixels below the viewer's top bar. */
function arm({ width, height, channels, pixels }) {
  let n = 0;
  for (let i = width * 40; i < width * height; i++) {
    const [r, g, b] = [pixels[i * channels], pixels[i * channels + 1], pixels[i * channels + 2]];
    if (r > 150 && g > 60 && g < 170 && b < 80 && r - g > 50) n++;
  }
  return n;
}

/** The 3-D cell view's pixels: the review layout's left column, above the plots. */
function cell({ width, height, channels, pixels }) {
  const out = [];
  const [x1, y0, y1] = [Math.floor(width * 0.4), 60, Math.floor(height * 0.5)];
  for (let y = y0; y < y1; y += 2) {
    for (let x = 4; x < x1; x += 2) {
      const i = (y * width + x) * channels;
      out.push(pixels[i], pixels[i + 1], pixels[i + 2]);
    }
  }
  return out;
}

/** The review layout's "symbolic state" panel (the right column, under the rule log): its
 * pixels, and how many are text (away from the panel's background, its commonest shade). */
function statePanel({ width, height, channels, pixels }) {
  const out = [];
  const shades = new Map();
  const [x0, x1, y0, y1] = [0.8, 0.97, 0.66, 0.88].map((f, i) => Math.floor(f * (i < 2 ? width : height)));
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      const i = (y * width + x) * channels;
      const l = Math.round((pixels[i] + pixels[i + 1] + pixels[i + 2]) / 3);
      out.push(pixels[i], pixels[i + 1], pixels[i + 2]);
      shades.set(l, (shades.get(l) ?? 0) + 1);
    }
  }
  const background = [...shades].sort((a, b) => b[1] - a[1])[0][0];
  let ink = 0;
  for (let i = 0; i < out.length; i += 3) {
    if (Math.abs((out[i] + out[i + 1] + out[i + 2]) / 3 - background) > 60) ink++;
  }
  return { pixels: out, ink, total: out.length / 3 };
}

/** Whether two pixel lists are the same but for a few pixels (antialiasing). */
function same(a, b) {
  let differ = 0;
  for (let i = 0; i < a.length; i++) if (Math.abs(a[i] - b[i]) > 24) differ++;
  return differ < a.length * 0.002;
}

try {
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));

  const list = await api('/api/recordings');
  const r = list.recordings.find((x) => x.name === session);
  assert.ok(r, `${session} listed`);
  const view = r.view;
  assert.ok(view && view.summary, `${session} has a recording with a summary: ${JSON.stringify(r)}`);
  const s = view.summary;
  assert.equal(s.operations.length, 2);
  assert.ok(s.complete, 'the session ended: its recording is complete');

  await page.goto(withToken(new URL('/recordings.html', url).href));
  await page.waitForSelector('body[data-ready]');
  assert.equal(await page.getAttribute('body', 'data-ready'), 'true', await page.textContent('#status'));
  const row = page.locator(`#recordings tr[data-name="${session}"]`);
  const summary = await row.locator('.review .summary').textContent();
  for (const want of [`2 operations`, `${s.actions} actions`, `${s.gross_motions} gross motions`,
    `${s.duration_s.toFixed(1)} s simulated`]) {
    assert.ok(summary.includes(want), `summary says ${want}: ${summary}`);
  }
  assert.equal(await row.locator('button.op').count(), 2, 'one button per operation');
  assert.match(await row.locator('button.op[data-op="2"]').textContent(), /insert, probe_3, satellite/);
  step(`summary: ${summary}`);

  // Operation 2: the viewer opens the session's recording with the time cursor at its start.
  const { png: second, cursor: at2 } = await openAt(page, 2, 'recordings_operation_2.png');
  step(`viewer cursor: ${JSON.stringify(at2)}`);
  assertCursorAt(at2, s.operations[1].start_s, s.duration_s, 'operation 2');
  const src = await page.getAttribute('#viewer', 'src');
  const rrd = new URL(view.url, url).href;
  const when = `when=sim_time@${s.operations[1].start_s.toFixed(6)}s`;
  assert.equal(src, `/viewer/index.html?url=${encodeURIComponent(`${rrd}#${when}`)}#${when}`);
  step(`operation 2 opened at ${s.operations[1].start_s.toFixed(2)} s; ${arm(second)} arm pixels`);

  // Operation 1 (the arm at home) looks different; operation 2 again looks the same.
  const { png: first, cursor: at1 } = await openAt(page, 1, 'recordings_operation_1.png');
  step(`viewer cursor: ${JSON.stringify(at1)}`);
  assertCursorAt(at1, s.operations[0].start_s, s.duration_s, 'operation 1');
  assert.ok(!same(cell(first), cell(second)), 'the cell at operation 1 differs from operation 2');
  // The symbolic state panel shows what the session knew there: text at both operations'
  // starts (the recording's /state), different text at each.
  const [state1, state2] = [statePanel(first), statePanel(second)];
  for (const st of [state1, state2]) {
    assert.ok(st.ink > 150 && st.ink < st.total / 4, `the symbolic state panel shows text (${state1.ink}, ${state2.ink} of ${st.total} pixels)`);
  }
  assert.ok(!same(state1.pixels, state2.pixels), 'the symbolic state differs between the operations');
  step(`the symbolic state panel: ${state1.ink} and ${state2.ink} of ${state1.total} pixels are text, different at the two operations`);
  const { png: again } = await openAt(page, 2, 'recordings_operation_2_again.png');
  assert.ok(same(cell(again), cell(second)), 'operation 2 is drawn the same when opened again');
  step('the time cursor follows the chosen operation');
  assert.deepEqual(errors, [], 'no uncaught errors on the page');
  console.log('recordings: 1 passed, 0 failed');
} finally {
  await browser.close();
}
