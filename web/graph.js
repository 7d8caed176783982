// The substrategy graph of a demonstration, laid out as SVG: shared by the workbench's review
// and the rules page. The graph comes from the API as nodes (situations) and edges (actions).
const SVG = 'http://www.w3.org/2000/svg';
function svg(tag, attrs = {}, text) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// Nodes stand in one column in order of first visit; an edge to the next node is a straight
// arrow with its label beside it, any other edge an arc on the right, one lane per edge.
export function drawGraph(g) {
  const boxW = 250, lineH = 13, pad = 6, gap = 46, left = 10;
  const heights = g.nodes.map((n) => Math.max(1, n.label.split('\n').length) * lineH + 2 * pad);
  const tops = [];
  let y = 10;
  for (const h of heights) { tops.push(y); y += h + gap; }
  const index = Object.fromEntries(g.nodes.map((n, i) => [n.id, i]));
  const arcs = g.edges.filter((e) => index[e.to] !== index[e.from] + 1);
  const width = left + boxW + 260 + arcs.length * 18;
  const root = svg('svg', { width, height: y, viewBox: `0 0 ${width} ${y}`, role: 'img', 'aria-label': `substrategy ${g.demonstration}` });
  const defs = svg('defs');
  const marker = svg('marker', { id: 'arrow', viewBox: '0 0 10 10', refX: 10, refY: 5, markerWidth: 7, markerHeight: 7, orient: 'auto-start-reverse' });
  marker.append(svg('path', { d: 'M 0 0 L 10 5 L 0 10 z' }));
  defs.append(marker);
  root.append(defs);
  g.nodes.forEach((n, i) => {
    const group = svg('g', { class: 'node', 'data-node': n.id });
    const goal = n.label.startsWith('goal');
    group.append(svg('rect', { x: left, y: tops[i], width: boxW, height: heights[i], rx: 4, class: goal ? 'goal' : '' }));
    n.label.split('\n').forEach((line, k) => group.append(svg('text', { x: left + pad, y: tops[i] + pad + (k + 1) * lineH - 3 }, line)));
    root.append(group);
  });
  let lane = 0;
  for (const e of g.edges) {
    const a = index[e.from], b = index[e.to];
    const group = svg('g', { class: 'edge', 'data-from': e.from, 'data-to': e.to });
    const label = e.label.length > 48 ? `${e.label.slice(0, 46)}…` : e.label;
    if (b === a + 1) {
      const x = left + boxW / 2, y1 = tops[a] + heights[a], y2 = tops[b];
      group.append(svg('line', { x1: x, y1, x2: x, y2, 'marker-end': 'url(#arrow)' }));
      const t = svg('text', { x: x + 8, y: (y1 + y2) / 2 + 4, class: 'edge' }, label);
      t.append(svg('title', {}, e.label));
      group.append(t);
    } else {
      lane += 1;
      const x0 = left + boxW, xr = x0 + 250 + lane * 18;
      const y1 = tops[a] + heights[a] / 2, y2 = tops[b] + heights[b] / 2 + 4;
      group.append(svg('path', { d: `M ${x0} ${y1} C ${xr} ${y1}, ${xr} ${y2}, ${x0} ${y2}`, 'marker-end': 'url(#arrow)' }));
      const t = svg('text', { x: x0 + 10, y: (y1 + y2) / 2, class: 'edge' }, label);
      t.append(svg('title', {}, e.label));
      group.append(t);
    }
    root.append(group);
  }
  return root;
}

