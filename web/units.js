// Numbers as a person reads them: positions in mm, angles in degrees, forces in N, torques in
// N·m, times in s, each rounded to what the cell can resolve, and never "-0" or 1e-17 noise.
// Orientations are shown as roll-pitch-yaw in degrees, never as quaternions.

/** `x` rounded to `digits` decimals, with noise (|x| below half the last digit) shown as 0. */
export function num(x, digits = 1) {
  if (typeof x !== 'number' || !Number.isFinite(x)) return String(x);
  const s = x.toFixed(digits);
  return /^-0(\.0*)?$/.test(s) ? s.slice(1) : s;
}

const vec = (v, f) => `(${v.map(f).join(', ')})`;

/** A length given in metres, in mm. */
export const mm = (m) => `${num(m * 1000, 1)} mm`;
/** A position (metres), in mm. */
export const mmVec = (v) => `${vec(v, (x) => num(x * 1000, 1))} mm`;
/** An angle given in radians, in degrees. */
export const deg = (rad) => `${num((rad * 180) / Math.PI, 1)}°`;
/** Several angles given in radians, in degrees. */
export const degVec = (v) => `${vec(v, (x) => num((x * 180) / Math.PI, 1))}°`;
/** Angles already in degrees. */
export const degreesVec = (v) => `${vec(v, (x) => num(x, 1))}°`;
/** A force in N. */
export const newton = (n) => `${num(n, 1)} N`;
/** A force vector in N. */
export const newtonVec = (v) => `${vec(v, (x) => num(x, 1))} N`;
/** A torque vector in N·m. */
export const torqueVec = (v) => `${vec(v, (x) => num(x, 2))} N·m`;
/** A time in s. */
export const seconds = (s) => `${num(s, 2)} s`;

/** Roll, pitch, yaw (Z-Y-X, radians) of a unit quaternion given as [x, y, z, w] or {x,y,z,w}. */
export function rpyOfQuaternion(q) {
  const [x, y, z, w] = Array.isArray(q) ? q : [q.x ?? q.i, q.y ?? q.j, q.z ?? q.k, q.w];
  const roll = Math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  const pitch = Math.asin(Math.max(-1, Math.min(1, 2 * (w * y - z * x))));
  const yaw = Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  return [roll, pitch, yaw];
}

/** A pose of the wire (`position_m` with `rpy_deg`, `rpy_rad` or `rotation` as a quaternion). */
export function pose(p) {
  if (!p) return '';
  const at = p.position_m ? `at ${mmVec(p.position_m)}` : '';
  let rpy = '';
  if (p.rpy_deg) rpy = degreesVec(p.rpy_deg);
  else if (p.rpy_rad) rpy = degVec(p.rpy_rad);
  else if (p.rotation ?? p.quaternion ?? p.orientation) rpy = degVec(rpyOfQuaternion(p.rotation ?? p.quaternion ?? p.orientation));
  return [at, rpy && `rpy ${rpy}`].filter(Boolean).join(', ');
}

const NUMBER = String.raw`-?\d+(?:\.\d+)?(?:e-?\d+)?`;
const MM_OF = (s) => num(Number(s) * 1000, 1);

/** Text from the server with lengths in m said in mm ("(0.3, 0.2, 0.1) m", "0.03 m") and long
 * decimals rounded ("0.30000000000000004", "1.2e-17"). */
export function tidy(text) {
  return String(text)
    .replace(new RegExp(String.raw`\((\s*${NUMBER}(?:\s*,\s*${NUMBER})*\s*)\) ?m\b`, 'g'),
      (_, inner) => `(${inner.split(',').map((x) => MM_OF(x.trim())).join(', ')}) mm`)
    .replace(new RegExp(String.raw`(^|[^\w.])(${NUMBER}) ?m\b`, 'g'), (_, pre, x) => `${pre}${MM_OF(x)} mm`)
    .replace(/-?\d+(?:\.\d+)?e-\d+/gi, (s) => (Math.abs(Number(s)) < 5e-4 ? '0' : s))
    .replace(/-?\d+\.\d{4,}/g, (s) => num(Number(s), 3).replace(/\.?0+$/, ''));
}

/** A value of the symbolic state or an attribute: strings as they are, numbers rounded. */
export function value(v) {
  if (typeof v === 'number') return tidy(String(v));
  if (typeof v === 'string') return tidy(v);
  return tidy(JSON.stringify(v));
}

/** An attribute's value, in the unit its name ends in (`grip_width_m` in mm, `_n` in N, …). */
export function attribute(name, v) {
  if (typeof v !== 'number') return value(v);
  if (name.endsWith('_m')) return mm(v);
  if (name.endsWith('_nm')) return `${num(v, 2)} N·m`;
  if (name.endsWith('_n')) return newton(v);
  if (name.endsWith('_rad')) return deg(v);
  if (name.endsWith('_deg')) return `${num(v, 1)}°`;
  if (name.endsWith('_s')) return seconds(v);
  if (name.endsWith('_c')) return `${num(v, 1)} °C`;
  if (name.endsWith('_kg')) return `${num(v, 3)} kg`;
  return value(v);
}

/** One action of the wire, e.g. `gross_motion pre(probe_1) at (312.0, …) mm, rpy (…)°`. */
export function action(a) {
  if (!a) return '';
  if (typeof a === 'string') return tidy(a);
  const kind = a.kind ?? a.action;
  const parts = [kind];
  if (a.target) parts.push(a.target);
  if (a.target_pose) parts.push(pose(a.target_pose));
  if (a.force_limit_n != null) parts.push(`force limit ${newton(a.force_limit_n)}`);
  if (a.force_n != null) parts.push(newton(a.force_n));
  if (a.turns != null) parts.push(`${num(a.turns, 2)} turns`);
  if (a.max_torque_nm != null) parts.push(`max ${num(a.max_torque_nm, 2)} N·m`);
  if (a.function) parts.push(a.function);
  return parts.filter(Boolean).join(' ');
}

/** The kind of an action of the wire. */
export const actionKind = (a) => (typeof a === 'string' ? a.split(/[\s(]/)[0] : a?.kind ?? a?.action ?? '');

/** Rows [key, label, text] of a sensor batch, every number with its unit. */
export function batchRows(b) {
  if (!b) return [];
  const rows = [];
  const add = (key, label, text) => rows.push([key, label, text]);
  const known = {
    action: ['action', (v) => (typeof v === 'string' ? v : actionKind(v))],
    state: ['state', String],
    reason: ['reason', (v) => tidy(v)],
    detail: ['detail', (v) => tidy(v)],
    time_s: ['time', seconds],
    force_n: ['force', newtonVec],
    torque_nm: ['torque', torqueVec],
    joints_rad: ['joints', degVec],
    tool_position_m: ['tool at', mmVec],
    tool: ['tool', pose],
    gripper_width_m: ['gripper width', mm],
    grip_force_n: ['grip force', newton],
    object_present: ['object present', String],
    holding: ['holding', (v) => String(v ?? 'nothing')],
    slip: ['slip', String],
  };
  for (const [key, v] of Object.entries(b)) {
    if (v === null || v === undefined) continue;
    if (known[key]) {
      add(key, known[key][0], known[key][1](v));
    } else if (key === 'radar') {
      const n = v.reduce((k, scan) => k + (scan.events?.length ?? 0), 0);
      add(key, 'radar', `${v.length} scans, ${n} reports`);
    } else if (key === 'replans') {
      add(key, 'replans', String(v.length));
    } else if (key === 'planned') {
      add(key, 'planned', v.duration_s != null ? `path of ${seconds(v.duration_s)}` : 'a path');
    } else if (typeof v !== 'object') {
      add(key, key.replace(/_/g, ' '), value(v));
    }
  }
  return rows;
}
