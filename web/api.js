// The API page: renders the server's OpenAPI 3.1 document (GET /api/openapi.json) — every
// operation by tag with its parameters, request bodies and their examples, responses and the
// token it needs, then every schema as a table of its properties. Hand-written and small on
// purpose: no renderer is downloaded or bundled, and only what this server's document uses
// ($ref, oneOf/anyOf/allOf, enums, arrays and tuples, maps, nullable types) is drawn.
import { $, el, getJson } from './dom.js';

const METHODS = ['get', 'put', 'post', 'delete', 'patch', 'head', 'options', 'trace'];
const SCHEMA_PREFIX = '#/components/schemas/';

let doc = null;

/** Text with `code` spans and paragraphs, as the document's descriptions write them. */
function rich(text, cls = 'desc') {
  const out = el('div', { class: cls });
  for (const para of String(text ?? '').split(/\n{2,}/)) {
    if (!para.trim()) continue;
    const p = el('p', { class: 'desc' });
    para.split('`').forEach((part, i) => p.append(i % 2 ? el('code', {}, part) : part));
    out.append(p);
  }
  return out;
}

function refName(ref) {
  return ref.startsWith(SCHEMA_PREFIX) ? ref.slice(SCHEMA_PREFIX.length) : ref;
}

function resolve(schema) {
  if (!schema?.$ref) return schema;
  return doc.components?.schemas?.[refName(schema.$ref)] ?? schema;
}

/** A short, inline name of a schema's type (links for references). */
function typeNode(s) {
  const span = el('span');
  if (!s || Object.keys(s).length === 0 || s === true) {
    span.append('any');
    return span;
  }
  if (s.$ref) {
    const name = refName(s.$ref);
    span.append(el('a', { href: `#schema-${name}` }, name));
    return span;
  }
  const alternatives = s.oneOf ?? s.anyOf;
  if (alternatives) {
    alternatives.forEach((a, i) => {
      if (i) span.append(' | ');
      span.append(typeNode(a));
    });
    return span;
  }
  if (s.allOf) {
    s.allOf.forEach((a, i) => {
      if (i) span.append(' & ');
      span.append(typeNode(a));
    });
    return span;
  }
  if (s.enum) {
    span.append(s.enum.map((v) => JSON.stringify(v)).join(' | '));
    return span;
  }
  if (s.const !== undefined) {
    span.append(JSON.stringify(s.const));
    return span;
  }
  const types = Array.isArray(s.type) ? s.type : s.type ? [s.type] : (s.properties ? ['object'] : []);
  types.forEach((t, i) => {
    if (i) span.append(' | ');
    if (t === 'array') {
      if (s.prefixItems) {
        span.append('[');
        s.prefixItems.forEach((p, j) => {
          if (j) span.append(', ');
          span.append(typeNode(p));
        });
        span.append(']');
      } else {
        span.append('array of ', typeNode(s.items));
        if (s.minItems !== undefined && s.minItems === s.maxItems) span.append(` (${s.minItems})`);
      }
    } else if (t === 'object' && s.additionalProperties && typeof s.additionalProperties === 'object' && !s.properties) {
      span.append('map of ', typeNode(s.additionalProperties));
    } else {
      span.append(t);
      if (s.format) span.append(el('span', { class: 'dim' }, ` (${s.format})`));
    }
  });
  if (!types.length) span.append('any');
  return span;
}

/** Whether a schema has structure of its own worth a nested table. */
function nested(s) {
  if (!s || s.$ref) return false;
  if (s.properties || s.oneOf || s.anyOf || s.allOf) return true;
  return s.type === 'array' && s.items && nested(s.items);
}

/** A schema drawn in full: its properties, or its alternatives, one level of nesting deep per call. */
function schemaBody(s, depth = 0) {
  const out = el('div');
  if (!s) return out;
  if (s.$ref) {
    out.append(el('p', { class: 'desc' }, 'see ', typeNode(s)));
    return out;
  }
  const alternatives = s.oneOf ?? s.anyOf;
  if (alternatives) {
    out.append(el('p', { class: 'dim small' }, s.oneOf ? 'one of:' : 'any of:'));
    const ul = el('ul');
    for (const a of alternatives) {
      const li = el('li', {}, typeNode(a));
      if (a.description) li.append(rich(a.description));
      if (nested(a) && depth < 6) li.append(schemaBody(a, depth + 1));
      ul.append(li);
    }
    out.append(ul);
    return out;
  }
  if (s.allOf) {
    for (const a of s.allOf) out.append(schemaBody(a, depth + 1));
    return out;
  }
  if (s.type === 'array' && s.items) {
    out.append(el('p', { class: 'desc' }, typeNode(s)));
    if (nested(s.items) && depth < 6) out.append(schemaBody(s.items, depth + 1));
    return out;
  }
  if (s.properties) {
    const required = new Set(s.required ?? []);
    const table = el('table', { class: 'props' });
    for (const [name, p] of Object.entries(s.properties)) {
      const nameCell = el('td', { class: 'name' }, name);
      if (required.has(name)) nameCell.append(el('span', { class: 'req' }, 'required'));
      const about = el('td');
      const target = resolve(p);
      if (p.description ?? (p.$ref ? null : target?.description)) about.append(rich(p.description ?? target.description));
      if (p.default !== undefined) about.append(el('p', { class: 'dim small' }, `default ${JSON.stringify(p.default)}`));
      if (nested(p) && depth < 6) about.append(schemaBody(p, depth + 1));
      table.append(el('tr', {}, nameCell, el('td', { class: 'type' }, typeNode(p)), about));
    }
    out.append(table);
    if (s.additionalProperties === false) out.append(el('p', { class: 'dim small' }, 'no other fields'));
    return out;
  }
  out.append(el('p', { class: 'desc' }, typeNode(s)));
  return out;
}

function example(name, value, summary) {
  const d = el('details', { class: 'example' });
  d.append(el('summary', {}, `example${name ? ` “${name}”` : ''}${summary ? `: ${summary}` : ''}`));
  d.append(el('pre', { class: 'source' }, typeof value === 'string' ? value : JSON.stringify(value, null, 2)));
  return d;
}

function content(c) {
  const out = el('div');
  for (const [type, media] of Object.entries(c ?? {})) {
    const line = el('p', { class: 'desc' }, el('code', {}, type));
    if (media.schema) line.append(' — ', typeNode(media.schema));
    out.append(line);
    if (media.schema && nested(media.schema)) out.append(schemaBody(media.schema));
    if (media.example !== undefined) out.append(example('', media.example));
    for (const [name, ex] of Object.entries(media.examples ?? {})) {
      out.append(example(name, ex.value, ex.summary));
    }
  }
  return out;
}

function parameters(params) {
  const table = el('table', { class: 'props' });
  for (const p of params) {
    const nameCell = el('td', { class: 'name' }, p.name);
    if (p.required) nameCell.append(el('span', { class: 'req' }, 'required'));
    const about = el('td', {}, el('span', { class: 'dim' }, `in ${p.in}`));
    if (p.description) about.append(rich(p.description));
    const target = resolve(p.schema);
    if (target?.enum) about.append(el('p', { class: 'dim small' }, target.enum.join(', ')));
    table.append(el('tr', {}, nameCell, el('td', { class: 'type' }, typeNode(p.schema)), about));
  }
  return table;
}

/** Whether an operation can be called without the token (`{}` among its requirements). */
function tokenOptional(op) {
  const security = op.security ?? doc.security ?? [];
  return security.length === 0 || security.some((r) => Object.keys(r).length === 0);
}

function operation(path, method, op) {
  const id = `op-${op.operationId ?? `${method}-${path}`}`;
  const head = el('h3', {}, el('span', { class: `method ${method}` }, method), path);
  head.append(el('span', { class: 'lock' }, tokenOptional(op) ? 'token on non-loopback binds' : 'token required'));
  const art = el('article', { class: 'op', id, 'data-method': method, 'data-path': path });
  art.dataset.text = [method, path, ...(op.tags ?? []), op.summary ?? '', op.operationId ?? ''].join(' ').toLowerCase();
  art.append(head);
  if (op.summary) art.append(rich(op.summary, 'desc summary'));
  if (op.description) art.append(rich(op.description));
  if (op.parameters?.length) art.append(el('h4', {}, 'parameters'), parameters(op.parameters));
  if (op.requestBody) {
    art.append(el('h4', {}, `request body${op.requestBody.required ? ' (required)' : ''}`));
    if (op.requestBody.description) art.append(rich(op.requestBody.description));
    art.append(content(op.requestBody.content));
  }
  art.append(el('h4', {}, 'responses'));
  const table = el('table', { class: 'props responses' });
  for (const [status, r] of Object.entries(op.responses ?? {})) {
    const resp = r.$ref ? doc.components?.responses?.[r.$ref.split('/').pop()] ?? r : r;
    const about = el('td', {}, rich(resp.description ?? ''));
    about.append(content(resp.content));
    table.append(el('tr', { 'data-status': status }, el('td', { class: 'status' }, status), about));
  }
  art.append(table);
  return art;
}

function render() {
  const info = doc.info ?? {};
  $('version').textContent = `· OpenAPI ${doc.openapi} · v${info.version ?? '?'}`;
  $('info').replaceChildren(el('h2', {}, info.title ?? 'API'), rich(info.description ?? ''));

  const byTag = new Map((doc.tags ?? []).map((t) => [t.name, { about: t.description, ops: [] }]));
  for (const [path, item] of Object.entries(doc.paths ?? {})) {
    for (const method of METHODS) {
      const op = item[method];
      if (!op) continue;
      const tag = op.tags?.[0] ?? 'other';
      if (!byTag.has(tag)) byTag.set(tag, { about: '', ops: [] });
      byTag.get(tag).ops.push({ path, method, op });
    }
  }
  const toc = $('toc');
  const ops = $('operations');
  toc.replaceChildren();
  ops.replaceChildren();
  let count = 0;
  for (const [tag, { about, ops: list }] of byTag) {
    if (!list.length) continue;
    toc.append(el('h3', {}, tag));
    ops.append(el('h2', { id: `tag-${tag}` }, tag), rich(about, 'desc dim'));
    for (const { path, method, op } of list) {
      const art = operation(path, method, op);
      ops.append(art);
      const link = el('a', { href: `#${art.id}`, 'data-text': art.dataset.text }, el('span', { class: `method ${method}` }, method), path);
      toc.append(link);
      count += 1;
    }
  }
  const schemas = $('schemas');
  schemas.replaceChildren();
  toc.append(el('h3', {}, 'schemas'));
  const names = Object.keys(doc.components?.schemas ?? {}).sort();
  for (const name of names) {
    const s = doc.components.schemas[name];
    const art = el('article', { class: 'schema', id: `schema-${name}` }, el('h3', {}, name));
    art.dataset.text = `schema ${name}`.toLowerCase();
    if (s.description) art.append(rich(s.description));
    art.append(schemaBody(s));
    schemas.append(art);
    toc.append(el('a', { href: `#${art.id}`, 'data-text': art.dataset.text }, name));
  }
  $('status').textContent = `${count} operations, ${names.length} schemas`;
}

function filter() {
  const q = $('filter').value.trim().toLowerCase();
  for (const node of document.querySelectorAll('article.op, article.schema, #toc a')) {
    node.classList.toggle('hidden', q !== '' && !node.dataset.text.includes(q));
  }
}

async function main() {
  try {
    doc = await getJson('/api/openapi.json');
    render();
    $('filter').addEventListener('input', filter);
    if (location.hash) document.getElementById(location.hash.slice(1))?.scrollIntoView();
    document.body.dataset.ready = 'true';
  } catch (e) {
    $('status').textContent = 'failed';
    $('status').classList.add('error');
    $('error').textContent = `The API document could not be read: ${e.message}`;
    document.body.dataset.ready = 'false';
  }
}

main();
