// A person at the workbench page, for the browser scripts: reads the situation shown on the page
// (the symbolic state table), answers the instruction dialog with the action the hand-written
// rules would choose (`rules/handling/pick.rules`, `place.rules`, written down here from the
// paper's put, not read from the rule files), confirms outcomes and waits for the session to
// settle. Used by the workbench's browser scripts.
import assert from 'node:assert/strict';

/**
 * What a person picking `g` up does in state `st`, until it is held at its pre-position:
 * [action, params], or null once it is (or another object is held).
 */
export function pickUp(st, g) {
  const at = st['robot.at'], hold = st['gripper.holding'], gs = st['gripper.state'];
  if (hold === 'none') {
    if (at !== `pre(${g})` && at !== `grip(${g})`) return ['gross_motion', { target: 'pre(?g)' }];
    if (at === `pre(${g})` && gs === 'closed') return ['open_gripper', {}];
    if (at === `pre(${g})`) return ['fine_motion', { target: 'grip(?g)', force_limit_n: '10.0' }];
    if (at === `grip(${g})` && gs === 'open') return ['grip', { force_n: '?g.grip_force_n' }];
  } else if (hold === g && at === `grip(${g})`) {
    return ['fine_motion', { target: 'pre(?g)' }];
  }
  return null;
}

/**
 * Starts a session of `plan` from the workbench's form, started paused, on the rule files
 * `ruleFiles` only: the page must show it paused.
 */
export async function startPaused(page, plan, ruleFiles) {
  await page.fill('#plan-text', plan);
  await page.check('#rules-subset');
  for (const name of await page.$$eval('#rule-choices input', (l) => l.map((i) => i.value))) {
    if (ruleFiles.includes(name)) await page.check(`#rule-choices input[value="${name}"]`);
    else await page.uncheck(`#rule-choices input[value="${name}"]`);
  }
  await page.check('#start-paused');
  const prev = await page.$eval('#status', (e) => e.textContent);
  await page.click('#create');
  await page.waitForFunction((p) => document.getElementById('status').textContent !== p, prev);
  assert.equal(await stateOf(page), 'paused', await page.textContent('#error'));
}

/** What the hand-written rules would do in state `st` for `put g → t`: [action, params]. */
export function oracle(st, g, t) {
  const at = st['robot.at'], hold = st['gripper.holding'];
  if (hold === 'none' && at === `place(${t})`) return ['fine_motion', { target: 'pre(?t)' }];
  const picking = pickUp(st, g);
  if (picking) return picking;
  if (hold === g) {
    // 30 mm below the place position: the contact stop finds the shelf.
    if (at === `pre(${t})`) return ['fine_motion', { target: 'place(?t)', offset_mm: [0, 0, -30], force_limit_n: '15.0' }];
    if (at === `place(${t})`) return ['open_gripper', {}];
    return ['gross_motion', { target: 'pre(?t)' }];
  }
  throw new Error(`no hand-written answer for ${JSON.stringify(st)}`);
}

const TERMINAL_OR_WAITING = (d) => d.state && d.state !== 'none' && d.state !== 'running' &&
  !(d.state === 'paused' && d.driving === 'run');

/** The state the page shows for its session (`#status[data-state]`). */
export const stateOf = (page) => page.$eval('#status', (e) => e.dataset.state);
/** The session the page shows. */
export const sessionOf = (page) => page.$eval('#status', (e) => e.dataset.session);

/** The symbolic state table of the page as an object. */
export const shownState = (page) => page.$$eval('#state tr', (rows) =>
  Object.fromEntries(rows.map((r) => [r.dataset.key, r.children[1].textContent])));

/** An operator driving pages of the server at `url`; `shot(page, name)` saves a screenshot.
 * Every click, selection and field typed into through it is counted per page
 * (`interactions(page)`; `count(page, n)` adds what a test did itself). */
export function operatorAt(url, { log = console.log, shot = async () => {} } = {}) {
  const counts = new WeakMap();
  const count = (page, n = 1) => counts.set(page, (counts.get(page) ?? 0) + n);
  const interactions = (page) => counts.get(page) ?? 0;
  // Waits until the session waits for someone: not running, and not paused while running on.
  async function settled(page) {
    try {
      await page.waitForFunction(() => {
        const d = document.getElementById('status').dataset;
        return d.state && d.state !== 'none' && d.state !== 'running' &&
          !(d.state === 'paused' && d.driving === 'run');
      }, null, { timeout: 180000 });
    } catch (e) {
      const why = await page.evaluate(() => [document.getElementById('status').textContent, document.getElementById('error').textContent]);
      const id = await sessionOf(page);
      const server = await (await fetch(new URL(`/api/sessions/${id}`, url))).json().catch(() => ({}));
      throw new Error(`session ${id} did not settle: page says ${why.join(' | ')}; server says ${server.state} (${server.driving}) v${server.version}`);
    }
    return stateOf(page);
  }

  // Clicks `button` and waits for a newer document of the session (or a new session), then
  // for it to settle. `from` is the state the click starts from.
  async function press(page, button, from) {
    const before = await page.$eval('#status', (e) => e.dataset.version);
    assert.equal(await stateOf(page), from);
    await page.click(button);
    count(page);
    await page.waitForFunction((b) => document.getElementById('status').dataset.version !== b, before)
      .catch(async (e) => {
        throw new Error(`${button}: no newer document; the page says ${await page.textContent('#error')} (${e.message})`);
      });
    return settled(page);
  }

  // Answers one question in the dialog; `tweak` may change the hand-written answer, `correct`
  // may return corrections ([subject, attribute, value]) of the outcome's classification.
  // `decide` is what the person would do in a state (the put of the hand-written rules unless
  // the test teaches another verb). The person decides from the state shown, then reads the
  // dialog and changes only what differs from the decision (each change counted); Execute;
  // a warning the dialog asks about is answered with Execute anyway (the decision stands).
  // With "go on when the outcome is as meant" ticked, an outcome as meant is confirmed by
  // going on; a person who means to correct the outcome unticks it first.
  async function answer(page, g, t, n, tweak = (a) => a, correct = () => [], decide = oracle) {
    const st = await shownState(page);
    const [action, params] = tweak(decide(st, g, t));
    log(`${g} question ${n}: robot.at=${st['robot.at']} holding=${st['gripper.holding']} → ${action} ${JSON.stringify(params)}`);
    if (await page.$eval('#action', (s) => s.value) !== action) {
      await page.selectOption('#action', action);
      count(page);
    }
    for (const name of await page.$$eval('#params .param', (rows) => rows.map((r) => r.dataset.param))) {
      const row = `#params [data-param="${name}"]`;
      const want = params[name];
      const shown = await page.$eval(`${row} select`, (sel) => ({ value: sel.value, text: sel.selectedOptions[0]?.textContent ?? '' }));
      if (want === undefined) {
        // Not part of the decision: an optional parameter left out.
        if (shown.value !== '') {
          await page.selectOption(`${row} select`, '');
          count(page);
        }
        continue;
      }
      if (typeof want === 'number') {
        if (shown.value !== 'number') {
          await page.selectOption(`${row} select`, 'number');
          count(page);
        }
        if (Number(await page.$eval(`${row} input.number`, (i) => i.value || 'NaN')) !== want) {
          await page.fill(`${row} input.number`, String(want));
          count(page);
        }
        continue;
      }
      if (!(shown.text === want || shown.text.startsWith(`${want} =`))) {
        const value = await page.$eval(`${row} select`, (sel, w) =>
          [...sel.options].find((o) => o.textContent === w || o.textContent.startsWith(`${w} =`))?.value, want);
        assert.ok(value !== undefined, `option ${want} for ${name}`);
        await page.selectOption(`${row} select`, value);
        count(page);
      }
      if (name === 'target' && await page.$(`${row} .offset-x`)) {
        const offset = params.offset_mm ?? [0, 0, 0];
        for (const [i, a] of ['x', 'y', 'z'].entries()) {
          if (Number(await page.$eval(`${row} .offset-${a}`, (x) => x.value || '0')) !== offset[i]) {
            await page.fill(`${row} .offset-${a}`, String(offset[i]));
            count(page);
          }
        }
      }
    }
    const corrections = correct(action, st);
    const goOn = await page.isChecked('#go-on');
    if (corrections.length && goOn) {
      await page.uncheck('#go-on');
      count(page);
    }
    const before = await page.$eval('#status', (e) => e.dataset.version);
    await page.click('#execute');
    count(page);
    // The model's check: nothing against it executes at once; else the dialog asks.
    await page.waitForFunction((b) => document.getElementById('status').dataset.version !== b ||
      !document.getElementById('q-warnings').hidden || document.querySelector('.field-error'), before, { timeout: 120000 });
    const refused = await page.$eval('.field-error', (e) => e.textContent).catch(() => null);
    assert.equal(refused, null, `the dialog refused the answer: ${refused}`);
    if (await page.isVisible('#q-warnings')) {
      log(`${g} question ${n}: the dialog asks: ${await page.textContent('#q-warning-list')}`);
      await page.click('#execute-anyway');
      count(page);
    }
    await page.waitForFunction((b) => document.getElementById('status').dataset.version !== b, before, { timeout: 120000 });
    const s = await settled(page);
    if (s !== 'confirming') {
      // Gone on: the outcome was as meant, and the next question says what it was.
      assert.ok(!corrections.length, 'a correction needs the outcome shown');
      const last = s === 'needs_instruction' ? await page.textContent('#q-last') : '';
      // (Empty when rules acted after the answer: then the last action was theirs.)
      if (last) assert.match(last, new RegExp(`^last answer: ${action} .*→ (completed|stopped_on_contact)`));
      return s;
    }
    const outcome = await page.$eval('#o-action', (e) => e.textContent);
    assert.match(outcome, new RegExp(`^${action}\\(`), outcome);
    // The sensor batch panel shows what the action level reported, with units.
    const batch = await page.$$eval('#batch tr', (rows) => Object.fromEntries(rows.map((r) => [r.dataset.key, r.children[1].textContent])));
    assert.equal(batch.action, action, JSON.stringify(batch));
    assert.ok(['completed', 'stopped_on_contact'].includes(batch.state), JSON.stringify(batch));
    assert.match(batch.time_s ?? '', /^\d+\.\d\d s$/, JSON.stringify(batch));
    for (const [key, text] of Object.entries(batch)) {
      assert.doesNotMatch(text, /e-\d|\d\.\d{5,}/, `${key} is rounded: ${text}`);
    }
    // Confirm takes the keyboard, not "Add correction".
    assert.equal(await page.evaluate(() => document.activeElement?.id), 'confirm');
    if (n === 1) await shot(page, `outcome-${g}`);
    for (const [i, [subject, attribute, value]] of corrections.entries()) {
      await page.click('#add-correction');
      const row = `#corrections .correction:nth-child(${i + 1})`;
      await page.fill(`${row} .c-subject`, subject);
      await page.fill(`${row} .c-attribute`, attribute);
      await page.fill(`${row} .c-value`, value);
      count(page, 4);
    }
    if (corrections.length) await shot(page, `correction-${g}`);
    const next = await press(page, '#confirm', 'confirming');
    if (corrections.length && goOn) {
      // Ticked again for the next question (the dialog is gone after the last one: the
      // setting stays as ticked, as the page keeps it).
      if (await page.isVisible('#go-on')) await page.check('#go-on');
      else await page.$eval('#go-on', (c) => { c.checked = true; c.dispatchEvent(new Event('change')); });
      count(page);
    }
    return next;
  }

  // Aborts the session shown from state `from`: Abort, then the confirmation it asks for.
  async function abort(page, from) {
    assert.equal(await stateOf(page), from);
    await page.click('#abort');
    count(page);
    await page.waitForSelector('#abort-confirm', { state: 'visible' });
    assert.match(await page.textContent('#abort-question'), /^Abort session \d+\?/);
    return press(page, '#abort-yes', from);
  }

  // Answers questions until the proposal review; returns the number of questions.
  async function teachUntilReview(page, g, t, tweak, correct, decide) {
    let asked = 0;
    let s = await stateOf(page);
    while (s === 'needs_instruction') {
      asked++;
      if (asked === 1) await shot(page, `question-${g}`);
      assert.ok(asked <= 20, 'too many questions');
      s = await answer(page, g, t, asked, tweak, correct, decide);
    }
    assert.equal(s, 'reviewing', await page.$eval('#error', (e) => e.textContent));
    return asked;
  }

  return { settled, press, answer, abort, teachUntilReview, interactions, count };
}

/** Polls `GET /api/sessions/{id}` until the session waits for someone or has ended. */
export async function settledOverRest(url, id, timeoutMs = 180000) {
  const deadline = Date.now() + timeoutMs;
  for (;;) {
    const d = await (await fetch(new URL(`/api/sessions/${id}`, url))).json();
    if (TERMINAL_OR_WAITING(d)) return d;
    if (Date.now() > deadline) throw new Error(`session ${id} still ${d.state} after ${timeoutMs} ms`);
    await new Promise((r) => setTimeout(r, 200));
  }
}
