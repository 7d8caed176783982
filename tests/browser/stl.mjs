// Binary STL files for the browser scripts, made in memory.

/** A closed upright cylinder (radius and height in file units, `n` segments round) as a
 * binary STL: 2n side triangles and n in each cap, every normal outwards, every edge shared by
 * two triangles (a watertight solid). Its base is centred on the origin. */
export function closedCylinderStl(radius, height, n) {
  const ring = (z) => Array.from({ length: n }, (_, i) => {
    const a = (2 * Math.PI * i) / n;
    return [radius * Math.cos(a), radius * Math.sin(a), z];
  });
  const bottom = ring(0);
  const top = ring(height);
  const tris = [];
  for (let i = 0; i < n; i++) {
    const j = (i + 1) % n;
    tris.push([bottom[i], bottom[j], top[j]], [bottom[i], top[j], top[i]]);
    tris.push([[0, 0, height], top[i], top[j]]);
    tris.push([[0, 0, 0], bottom[j], bottom[i]]);
  }
  const buf = Buffer.alloc(84 + 50 * tris.length);
  buf.write('closed cylinder', 0, 'ascii');
  buf.writeUInt32LE(tris.length, 80);
  tris.forEach((t, k) => {
    const [a, b, c] = t;
    const u = b.map((v, i) => v - a[i]);
    const w = c.map((v, i) => v - a[i]);
    const nrm = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
    const len = Math.hypot(...nrm) || 1;
    const floats = [...nrm.map((v) => v / len), ...a, ...b, ...c];
    const at = 84 + 50 * k;
    floats.forEach((f, i) => buf.writeFloatLE(f, at + 4 * i));
    buf.writeUInt16LE(0, at + 48);
  });
  return buf;
}
