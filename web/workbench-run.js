// The workbench page's two live panels: "Run a plan" (POST /api/plans, the session's events over
// its WebSocket, Abort) and "Table", a top view of the radar-surveyed table where the user drops
// (click), moves (drag) and removes boxes (POST/PUT/DELETE /api/world/obstacles) while the arm
// moves. The view draws world metres directly: x to the right, y up (SVG y = -world y).

const SVG = 'http://www.w3.org/2000/svg';

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

async function call(method, path, body, type = 'application/json') {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
    init.headers['Content-Type'] = type;
  }
  const res = await fetch(path, init);
  const text = await res.text();
  const json = text ? JSON.parse(text) : null;
  if (!res.ok) throw new Error(json?.error ?? `${method} ${path}: ${res.status}`);
  return json;
}

// ---------------------------------------------------------------------------------------------
// Run a plan.

function setupRun(world) {
  const pick = document.getElementById('plan-pick');
  const text = document.getElementById('plan-text');
  const run = document.getElementById('plan-run');
  const abort = document.getElementById('plan-abort');
  const state = document.getElementById('plan-state');
  const list = document.getElementById('plan-events');
  const planText = (p) => p.operations.map((o) => o.join(', ')).join('\n');
  for (const p of world.plans) {
    pick.append(new Option(`${p.name} (${p.operations.length})`, p.name));
  }
  const show = () => {
    const p = world.plans.find((x) => x.name === pick.value);
    if (p) text.value = planText(p);
  };
  pick.addEventListener('change', show);
  show();

  let session = null;
  let socket = null;
  const setState = (s) => {
    state.textContent = session ? `session ${session} · ${s}` : s;
    state.dataset.state = s;
    const live = s === 'running' || s === 'paused';
    abort.disabled = !live;
    run.disabled = live;
  };
  const line = (textContent, cls) => {
    const li = document.createElement('li');
    li.textContent = textContent;
    if (cls) li.className = cls;
    list.append(li);
    while (list.children.length > 200) list.firstChild.remove();
    list.scrollTop = list.scrollHeight;
  };
  const onEvent = (e) => {
    switch (e.kind) {
      case 'status': setState(e.state); break;
      case 'operation_started':
        line(`operation ${e.index + 1}: ${e.operation.operator}, ${e.operation.gripped}, ${e.operation.target}`);
        break;
      case 'sensor_batch': {
        const b = e.batch;
        for (const scan of b.radar ?? []) {
          for (const r of scan.events) line(`radar: ${r.track} ${r.kind} at ${scan.time_s.toFixed(2)} s`);
        }
        for (const r of b.replans ?? []) {
          if (r.stopped) line(`⛔ ${r.stopped}`, 'stop');
          else line(`↪ ${r.blocked_by}: new path spliced in at ${r.time_s.toFixed(2)} s, ` +
            `never stopped (≥ ${r.min_joint_speed_after_rad_s.toFixed(2)} rad/s)`, 'replan');
        }
        line(`${b.action} → ${b.state}${b.detail ? ` (${b.detail})` : ''}`);
        break;
      }
      case 'goal_reached': line(`operation ${e.index + 1} done: goal holds`); break;
      default: break;
    }
  };
  run.addEventListener('click', async () => {
    list.replaceChildren();
    try {
      const created = await call('POST', '/api/plans', text.value, 'text/plain');
      session = created.session;
      setState(created.state);
      socket?.close();
      const proto = location.protocol === 'https:' ? 'wss' : 'ws';
      socket = new WebSocket(`${proto}://${location.host}${created.events_url}`);
      socket.addEventListener('message', (m) => onEvent(JSON.parse(m.data)));
    } catch (err) {
      setState('error');
      line(String(err.message ?? err), 'stop');
    }
  });
  abort.addEventListener('click', () => session && call('POST', `/api/sessions/${session}/abort`).catch(() => {}));
}

// ---------------------------------------------------------------------------------------------
// The table's top view.

function setupTable(world) {
  const svg = document.getElementById('table-view');
  const errorBox = document.getElementById('table-error');
  const removeButton = document.getElementById('box-remove');
  const list = document.getElementById('box-list');
  const radar = world.radar;
  if (!radar) {
    document.getElementById('table-panel').hidden = true;
    return;
  }
  const [x0, y0, zTop] = radar.region_min_m;
  const [x1, y1] = radar.region_max_m;
  // A square view around the surveyed region.
  const margin = 0.15;
  const side = Math.max(x1 - x0, y1 - y0) + 2 * margin;
  const cx = (x0 + x1) / 2;
  const cy = (y0 + y1) / 2;
  svg.setAttribute('viewBox', `${cx - side / 2} ${-cy - side / 2} ${side} ${side}`);
  svg.dataset.surveys = radar.surveys;

  const inView = (x, y, r) => Math.abs(x - cx) < side / 2 + r && Math.abs(y - cy) < side / 2 + r;
  const background = svgEl('g');
  background.append(svgEl('rect', { class: 'region', x: x0, y: -y1, width: x1 - x0, height: y1 - y0, 'stroke-width': 0.004 }));
  for (const o of world.objects) {
    const g = o.geometry;
    const [x, y] = o.pose.position_m;
    if (!g || o.name === radar.surveys) continue;
    if (g.type === 'box') {
      const [w, d] = g.size_m;
      if (!inView(x, y, Math.max(w, d))) continue;
      background.append(svgEl('rect', { class: 'object', x: x - w / 2, y: -y - d / 2, width: w, height: d, 'stroke-width': 0.003 }));
    } else {
      if (!inView(x, y, g.radius_m)) continue;
      background.append(svgEl('circle', { class: 'object', cx: x, cy: -y, r: g.radius_m, 'stroke-width': 0.003 }));
    }
    background.append(svgEl('text', { class: 'object-label', x: x + 0.02, y: -y - 0.02 }, o.name));
  }
  const boxesLayer = svgEl('g');
  const trail = svgEl('polyline', { class: 'trail', points: '' });
  const tcp = svgEl('circle', { class: 'tcp', r: 0.015, cx: -99, cy: -99 });
  svg.append(background, trail, boxesLayer, tcp);

  let boxes = [];
  let selected = null;
  let drag = null;
  const toWorld = (ev) => {
    const pt = svg.createSVGPoint();
    pt.x = ev.clientX;
    pt.y = ev.clientY;
    const p = pt.matrixTransform(svg.getScreenCTM().inverse());
    return [p.x, -p.y];
  };
  const fail = (err) => { errorBox.textContent = String(err.message ?? err); };
  const edge = () => Number(document.getElementById('box-edge').value) || 0.1;
  const centreZ = (size) => {
    const z = document.getElementById('box-z').value;
    return z === '' ? zTop + size / 2 : Number(z);
  };

  const draw = () => {
    boxesLayer.replaceChildren();
    for (const b of boxes) {
      const [x, y] = drag?.name === b.name ? drag.at : b.position_m;
      const [w, d] = b.size_m;
      const rect = svgEl('rect', {
        class: `box${selected === b.name ? ' selected' : ''}`,
        x: x - w / 2, y: -y - d / 2, width: w, height: d, 'stroke-width': 0.003,
        'data-box': b.name,
      });
      rect.addEventListener('pointerdown', (ev) => {
        ev.stopPropagation();
        selected = b.name;
        drag = { name: b.name, at: [x, y], moved: false, z: b.position_m[2] };
        svg.setPointerCapture(ev.pointerId);
        removeButton.disabled = false;
        draw();
      });
      boxesLayer.append(rect, svgEl('text', { class: 'box-label', x: x + w / 2 + 0.01, y: -y }, b.name));
    }
    list.replaceChildren(...boxes.map((b) => {
      const li = document.createElement('li');
      li.dataset.box = b.name;
      li.textContent = `${b.name} ${b.size_m.map((v) => v.toFixed(2)).join('×')} m at ` +
        `(${b.position_m.map((v) => v.toFixed(2)).join(', ')})${b.surveyed ? '' : ' · not surveyed'}`;
      return li;
    }));
    svg.dataset.boxes = String(boxes.length);
  };
  const refresh = async () => {
    try {
      boxes = await call('GET', '/api/world/obstacles');
      if (selected && !boxes.some((b) => b.name === selected)) {
        selected = null;
        removeButton.disabled = true;
      }
      draw();
    } catch (err) { fail(err); }
  };

  svg.addEventListener('pointermove', (ev) => {
    if (!drag) return;
    drag.at = toWorld(ev);
    drag.moved = true;
    draw();
  });
  svg.addEventListener('pointerup', async () => {
    if (!drag) return;
    const d = drag;
    drag = null;
    if (!d.moved) return draw();
    try {
      errorBox.textContent = '';
      await call('PUT', `/api/world/obstacles/${encodeURIComponent(d.name)}`,
        { position_m: [d.at[0], d.at[1], d.z] });
    } catch (err) { fail(err); }
    refresh();
  });
  svg.addEventListener('pointerdown', async (ev) => {
    if (ev.button !== 0) return;
    const [x, y] = toWorld(ev);
    const size = edge();
    let n = 1;
    while (boxes.some((b) => b.name === `box_${n}`)) n += 1;
    try {
      errorBox.textContent = '';
      const b = await call('POST', '/api/world/obstacles',
        { name: `box_${n}`, size_m: [size, size, size], position_m: [x, y, centreZ(size)] });
      selected = b.name;
      removeButton.disabled = false;
    } catch (err) { fail(err); }
    refresh();
  });
  removeButton.addEventListener('click', async () => {
    if (!selected) return;
    try {
      await call('DELETE', `/api/world/obstacles/${encodeURIComponent(selected)}`);
    } catch (err) { fail(err); }
    selected = null;
    removeButton.disabled = true;
    refresh();
  });

  // The arm's tool point, live (the running session's cell writes it every control step).
  const path = [];
  const follow = async () => {
    try {
      const s = await call('GET', '/api/robot/state');
      const [x, y] = s.tcp.position_m;
      tcp.setAttribute('cx', x);
      tcp.setAttribute('cy', -y);
      const last = path[path.length - 1];
      if (!last || Math.hypot(last[0] - x, last[1] - y) > 0.005) {
        path.push([x, y]);
        if (path.length > 400) path.shift();
        trail.setAttribute('points', path.map(([px, py]) => `${px},${-py}`).join(' '));
      }
    } catch { /* the next poll tries again */ }
  };
  setInterval(follow, 100);
  setInterval(refresh, 1000);
  follow();
  refresh();
}

/** Sets up both panels for the loaded world. */
export function setupLivePanels(world) {
  setupRun(world);
  setupTable(world);
}
