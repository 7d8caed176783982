// Small DOM helpers shared by the rules and recordings pages.

/** The element with this id. */
export const $ = (id) => document.getElementById(id);

/** A new element: `attrs` are attributes (`class`, and `onclick` etc. as listeners). */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

/** Fetches `path` (GET unless `init` says otherwise) as JSON; a non-2xx answer throws its `error`. */
export async function getJson(path, init) {
  const res = await fetch(path, init);
  const body = await res.json().catch(() => ({ error: `not JSON (HTTP ${res.status})` }));
  if (!res.ok) throw new Error(body.error ?? `HTTP ${res.status}`);
  return body;
}
