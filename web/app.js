// The workbench page: one place for running plans and teaching them. It fetches the world from
// the REST API, renders the world panel and embeds the Rerun web viewer (served by our server
// under /viewer/, streaming from its gRPC server). The world selector (every world of
// GET /api/worlds, the server's by default or `?world=`) chooses the world a new session runs
// in; the world panel then shows that world. The session view (plan editor, sessions,
// controls, instruction dialog, faults, events, report) lives in session.js, the table's top
// view in workbench-run.js.

import { setupLivePanels } from './workbench-run.js';
import { setSessionWorld, setupSession } from './session.js';
import { attribute, deg, mm, mmVec, value } from './units.js';
import { liveViewerSrc, showRecording } from './viewer.js';

/** Creates an element with optional class, text and children. */
function el(tag, { cls, text, attrs } = {}, ...children) {
  const node = document.createElement(tag);
  if (cls) node.className = cls;
  if (text !== undefined) node.textContent = text;
  for (const [k, v] of Object.entries(attrs ?? {})) node.setAttribute(k, v);
  for (const child of children) if (child) node.append(child);
  return node;
}

async function getJson(path) {
  const response = await fetch(path);
  const body = await response.json();
  if (!response.ok) throw new Error(`${path}: ${body.error ?? response.status}`);
  return body;
}

const fmtValue = value;

function renderRobot(robot, state) {
  const rows = robot.joints.map((j, i) =>
    el('tr', {},
      el('td', { cls: 'mono', text: j.name }),
      el('td', { cls: 'mono', text: deg(state.joints[i]?.position_rad ?? 0) }),
      el('td', { cls: 'mono dim', text: `[${deg(j.lower_rad)}, ${deg(j.upper_rad)}]` }),
      el('td', { cls: 'mono dim', text: `${deg(j.max_velocity_rad_s)}/s` })));
  return el('div', {},
    el('p', {}, el('b', { text: robot.name }),
      el('span', { cls: 'dim', text: ` · ${robot.links.length} links · gripper ${mm(state.gripper_width_m)}` })),
    el('table', {},
      el('tr', {}, el('th', { text: 'joint' }), el('th', { text: 'q' }),
        el('th', { text: 'limits' }), el('th', { text: 'v max' })),
      ...rows),
    el('p', { cls: 'mono dim', text: `TCP ${mmVec(state.tcp.position_m)} · wrist centre ${mmVec(state.wrist_centre_m)}` }),
    renderKinematics(robot, state));
}

/** The arm's kinematic parameters as the server derived them from the URDF, and its branches. */
function renderKinematics(robot, state) {
  const k = robot.kinematics;
  const inUse = state.branch ?? robot.branch_in_use;
  const params = k.closed_form
    ? el('table', { attrs: { 'data-kinematics': 'derived' } },
      ...[
        ['shoulder height (J2 axis)', k.shoulder_height_m],
        ['shoulder offset (J2 ahead of J1)', k.shoulder_offset_m],
        ['lateral offset (arm plane beside J1)', k.lateral_offset_m],
        ['upper arm (J2 → J3)', k.upper_arm_m],
        ['elbow offset (across J4)', k.elbow_offset_m],
        ['forearm along J4', k.forearm_along_j4_m],
        ['forearm in the arm plane', k.forearm_m],
        ['wrist centre → tool', k.wrist_to_tool_m],
      ].map(([label, v]) => el('tr', {},
        el('td', { text: label }), el('td', { cls: 'mono', text: mm(v) }))))
    : el('p', { cls: 'dim', attrs: { 'data-kinematics': 'numeric' },
      text: `no closed-form IK (${k.refusal}); the numeric IK is used` });
  const branches = el('ul', { cls: 'facts', attrs: { 'data-branches': '' } },
    ...robot.branches.map((b) => el('li', { attrs: { 'data-branch': b.name } },
      el('span', { cls: 'mono', text: b.name }),
      b.name === inUse ? el('b', { text: ' in use' }) : null,
      b.refused ? el('span', { cls: 'dim', text: ` refused: ${b.refused}` }) : null)));
  const current = robot.branches.some((b) => b.name === inUse)
    ? null : el('p', { cls: 'dim', text: `in use: ${inUse}` });
  return el('div', {},
    el('h4', { text: 'Kinematics (derived from the URDF)' }), params,
    el('h4', { text: 'Kinematic branches served' }), branches, current);
}

function renderClasses(classes) {
  // A forest: roots are classes without a parent (or whose parent is unknown).
  const names = new Set(classes.map((c) => c.name));
  const children = new Map();
  for (const c of classes) {
    const parent = c.parent && names.has(c.parent) ? c.parent : null;
    if (!children.has(parent)) children.set(parent, []);
    children.get(parent).push(c);
  }
  const branch = (parent) => (children.get(parent) ?? []).map((c) => {
    const attrs = Object.entries(c.attributes ?? {}).map(([k, v]) => `${k}=${attribute(k, v)}`);
    const sub = branch(c.name);
    return el('li', { attrs: { 'data-class': c.name } },
      el('span', { cls: 'mono', text: c.name }),
      attrs.length ? el('span', { cls: 'dim', text: `  ${attrs.join(' ')}` }) : null,
      sub.length ? el('ul', {}, ...sub) : null);
  });
  return branch(null);
}

function renderObject(o) {
  const positions = (o.positions ?? []).map((p) =>
    el('tr', {},
      el('td', { cls: 'mono', text: p.name }),
      el('td', { cls: 'kind', text: p.kind + (p.relative_to ? ` ${p.relative_to}` : '') }),
      el('td', { cls: 'mono', text: p.world ? mmVec(p.world.position_m) : `Δ ${mmVec(p.offset_m)}` }),
      el('td', { cls: 'dim', text: p.inherited_from ? `from ${p.inherited_from}` : '' })));
  const attrs = Object.entries(o.attributes ?? {}).map(([k, v]) =>
    el('tr', {}, el('td', { cls: 'mono', text: k }), el('td', { cls: 'mono', text: attribute(k, v) })));
  return el('details', { cls: 'object', attrs: { 'data-object': o.name } },
    el('summary', {}, el('span', { cls: 'mono', text: o.name }),
      el('span', { cls: 'class-tag', text: o.class })),
    el('p', { cls: 'dim', text: `is-a ${[o.class, ...(o.ancestors ?? [])].join(' › ')}` +
      (o.part_of ? ` · part of ${o.part_of}` : '') + (o.fixed ? ' · fixed' : '') +
      ` · at ${mmVec(o.pose.position_m)}` }),
    positions.length ? el('table', {},
      el('tr', {}, el('th', { text: 'position' }), el('th', { text: 'type' }),
        el('th', { text: 'in world' }), el('th', {})),
      ...positions) : null,
    attrs.length ? el('table', {}, el('tr', {}, el('th', { text: 'attribute' }), el('th', { text: 'value' })), ...attrs) : null);
}

// A recording is named by its file name, never by where the server keeps it.
const baseName = (p) => String(p).split(/[\\/]/).pop();

/** The world panel for `world`; `state` is the server's arm, shown for the server's world. */
function renderWorld(world, state) {
  document.getElementById('world-name').textContent = world.name;
  document.getElementById('world-description').textContent = world.description ?? '';
  document.getElementById('robot').replaceChildren(state
    ? renderRobot(world.robot, state)
    : el('p', {}, el('b', { text: world.robot.name }),
      el('span', { cls: 'dim', text: ` · ${world.robot.joints.length} axes · at home in a new session` })));
  document.getElementById('classes').replaceChildren(...renderClasses(world.classes));
  document.getElementById('objects').replaceChildren(...world.objects.map(renderObject));
  document.getElementById('initial-state').replaceChildren(
    ...world.initial_state.map((f) => el('li', { text: `${f.subject}.${f.attribute} = ${fmtValue(f.value)}` })));
}

/** The world selector: every world of `GET /api/worlds`, the server's by default (or
 * `?world=`); a new session runs in the one chosen. */
async function setupWorldPick(server, state) {
  const pick = document.getElementById('world-pick');
  const list = await getJson('/api/worlds');
  pick.replaceChildren(...list.worlds.map((w) => el('option', { text: w.name, attrs: { value: w.name } })));
  const choose = async (name) => {
    pick.value = name;
    const world = name === server.name ? server : await getJson(`/api/world?world=${encodeURIComponent(name)}`);
    renderWorld(world, name === server.name ? state : null);
    setSessionWorld(world);
    document.body.dataset.world = name;
  };
  pick.onchange = () => choose(pick.value).catch((err) => {
    document.getElementById('error').textContent = String(err.message ?? err);
  });
  const wanted = new URLSearchParams(location.search).get('world');
  return wanted && wanted !== server.name && list.worlds.some((w) => w.name === wanted)
    ? () => choose(wanted) : () => choose(server.name);
}

async function main() {
  const status = document.getElementById('status');
  try {
    const [world, viz, state] = await Promise.all([
      getJson('/api/world'), getJson('/api/viz'), getJson('/api/robot/state'),
    ]);
    renderWorld(world, state);
    setupLivePanels(world);
    const chooseFirst = await setupWorldPick(world, state);

    // `?viewer=off` leaves the viewer out (a second screen, a slow machine).
    const viewer = document.getElementById('viewer');
    const note = document.getElementById('viewer-note');
    const wanted = new URLSearchParams(location.search).get('viewer') !== 'off';
    if (viz.viewer_url && wanted) {
      // The live stream carries every recording of the server (its own, each session's, each
      // editing cell's); the viewer shows the session on the page, else the server's own — not
      // whichever recording it happened to receive last.
      let shownName = viz.recording_id;
      document.addEventListener('wismo:session-shown', (e) => {
        shownName = e.detail.name;
        showRecording(viewer, shownName);
      });
      viewer.addEventListener('load', () => { if (shownName) showRecording(viewer, shownName); });
      viewer.src = liveViewerSrc();
      note.textContent = `Rerun ${viz.rerun_version} · live through this workbench` +
        (viz.recording ? ` · recording ${baseName(viz.recording)}` : '');
    } else {
      note.textContent = wanted ? 'This server runs without a live stream.' : 'viewer off';
    }
    status.textContent = 'no session';
    await setupSession(world);
    await chooseFirst();
    document.body.dataset.ready = 'true';
  } catch (err) {
    status.textContent = String(err.message ?? err);
    status.classList.add('error');
    document.body.dataset.ready = 'error';
  }
}

main();
