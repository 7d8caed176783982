// The workbench page's table panel: a top view of the radar-surveyed table where the user drops
// (click), moves (drag) and removes boxes (POST/PUT/DELETE /api/world/obstacles) while the arm
// moves, in every session (all sessions share the table). The view draws world metres
// directly: x to the right, y up (SVG y = -world y); the form and the list speak mm.

import { mmVec } from './units.js';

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
  const edge = () => (Number(document.getElementById('box-edge').value) || 100) / 1000;
  const centreZ = (size) => {
    const z = document.getElementById('box-z').value;
    return z === '' ? zTop + size / 2 : Number(z) / 1000;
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
      li.textContent = `${b.name} ${b.size_m.map((v) => (v * 1000).toFixed(0)).join('×')} mm at ` +
        `${mmVec(b.position_m)}${b.surveyed ? '' : ' · not surveyed'}`;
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

/** Sets up the table panel for the loaded world. */
export function setupLivePanels(world) {
  setupTable(world);
}
