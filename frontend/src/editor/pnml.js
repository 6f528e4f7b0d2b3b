// PNML (ISO/IEC 15909-2 P/T nets) in the browser, for the static page when
// the service is offline. With the service, import and export go through
// /api/nets/import and /export (backend/petri/io, which also reads the
// foreign dialects); this reader takes the core of the standard: places
// with name, initialMarking and position, transitions, arcs with
// inscription, and the inhibitor arcs of PIPE/WoPeD (type="inhibitor").

import { emptyDocument, newArc, newPlace, newTransition } from '../core/model.js';
import { RuleError } from '../core/rules.js';

const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);

/** A PNML document of the net's P/T structure and layout. */
export function documentToPnml(doc) {
  const pos = (id) => {
    const p = doc.layout.nodes[id];
    return p ? `<graphics><position x="${p.x}" y="${p.y}"/></graphics>` : '';
  };
  const name = (n) => (n ? `<name><text>${esc(n)}</text></name>` : '');
  const lines = [
    '<?xml version="1.0" encoding="UTF-8"?>',
    '<pnml xmlns="http://www.pnml.org/version-2009/grammar/pnml">',
    `<net id="${esc(doc.name || 'net')}" type="http://www.pnml.org/version-2009/grammar/ptnet">`,
    name(doc.name),
    '<page id="page0">',
  ];
  for (const p of doc.net.places) {
    const m = p.initial_tokens ? `<initialMarking><text>${p.initial_tokens}</text></initialMarking>` : '';
    lines.push(`<place id="${esc(p.id)}">${name(p.name)}${pos(p.id)}${m}</place>`);
  }
  for (const t of doc.net.transitions) lines.push(`<transition id="${esc(t.id)}">${name(t.name)}${pos(t.id)}</transition>`);
  for (const a of doc.net.arcs) {
    const w = a.weight !== 1 ? `<inscription><text>${a.weight}</text></inscription>` : '';
    const kind = a.kind === 'inhibitor' ? '<type value="inhibitor"/>' : '';
    lines.push(`<arc id="${esc(a.id)}" source="${esc(a.source)}" target="${esc(a.target)}">${w}${kind}</arc>`);
  }
  lines.push('</page>', '</net>', '</pnml>');
  return lines.join('\n');
}

function local(el, name) {
  for (const c of el.children) if (c.localName === name) return c;
  return null;
}

function textOf(el, name) {
  const c = local(el, name);
  if (!c) return null;
  const t = local(c, 'text');
  return (t ? t.textContent : c.textContent).trim();
}

function intOf(text, element, what) {
  // PIPE writes "Default,3"; the standard writes "3".
  const t = text.includes(',') ? text.split(',').pop() : text;
  const n = Number(t.trim());
  if (!Number.isInteger(n) || n < 0) throw new RuleError(element, `${what} ${JSON.stringify(text)} is not a non-negative integer`);
  return n;
}

/** Parse PNML text into a net document; throws RuleError naming the element at fault. */
export function pnmlToDocument(text, fileName = 'net') {
  const xml = new DOMParser().parseFromString(text, 'application/xml');
  if (xml.getElementsByTagName('parsererror').length) throw new RuleError(fileName, 'not well-formed XML');
  const net = [...xml.getElementsByTagNameNS('*', 'net')][0];
  if (!net) throw new RuleError(fileName, 'no <net> element: not a PNML file');
  const doc = emptyDocument(textOf(net, 'name') ?? net.getAttribute('id') ?? fileName);
  const all = (tag) => [...net.getElementsByTagNameNS('*', tag)];
  // WoPeD writes a node's top-left corner beside its <dimension>; rtm keeps centres
  // (as the service's reader does, backend/petri/io/pnml_read.py).
  const woped = all('toolspecific').some((t) => t.getAttribute('tool') === 'WoPeD');
  const position = (el, id) => {
    const g = local(el, 'graphics');
    const p = g && local(g, 'position');
    if (!p) return;
    const d = woped ? local(g, 'dimension') : null;
    const half = (axis) => (d ? Number(d.getAttribute(axis)) / 2 : 0);
    doc.layout.nodes[id] = { x: Number(p.getAttribute('x')) + half('x'), y: Number(p.getAttribute('y')) + half('y') };
  };
  for (const el of all('place')) {
    const id = el.getAttribute('id');
    if (!id) throw new RuleError('place', 'a place without an id');
    const m = textOf(el, 'initialMarking');
    doc.net.places.push(newPlace(id, { name: textOf(el, 'name') ?? '', initial_tokens: m ? intOf(m, `place ${id}`, 'initial marking') : 0 }));
    position(el, id);
  }
  for (const el of all('transition')) {
    const id = el.getAttribute('id');
    if (!id) throw new RuleError('transition', 'a transition without an id');
    doc.net.transitions.push(newTransition(id, { name: textOf(el, 'name') ?? '' }));
    position(el, id);
  }
  for (const el of all('arc')) {
    const id = el.getAttribute('id');
    const ins = textOf(el, 'inscription');
    const type = local(el, 'type');
    const kind = (type?.getAttribute('value') ?? type?.textContent ?? 'normal').trim() === 'inhibitor' ? 'inhibitor' : 'normal';
    doc.net.arcs.push(newArc(el.getAttribute('source'), el.getAttribute('target'), { id: id || undefined, kind, weight: ins ? intOf(ins, `arc ${id}`, 'inscription') : 1 }));
  }
  // Positions must be numbers to be used; drop the broken ones (auto layout follows).
  for (const [id, p] of Object.entries(doc.layout.nodes)) if (!Number.isFinite(p.x) || !Number.isFinite(p.y)) delete doc.layout.nodes[id];
  return doc;
}
