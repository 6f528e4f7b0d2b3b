// Transition conditions over events (paper II.A-B), parsed in the browser for
// live validation with the same grammar, messages and 0-based error
// positions as backend/petri/conditions.py (a hand-written recursive descent;
// nothing is evaluated with eval). The server's /api/validate/condition
// stays the judge; this gives the answer while the user types. DOM-free.
//
//   expr   := term ("or" term)*
//   term   := factor ("and" factor)*
//   factor := "not" factor | "(" expr ")" | "true" | "false" | EVENT
//   EVENT  := [A-Za-z_][A-Za-z0-9_.]*      aliases: & && | || ! ~

export const KEYWORDS = new Set(['and', 'or', 'not', 'true', 'false']);
const ALIASES = { '&&': 'and', '&': 'and', '||': 'or', '|': 'or', '!': 'not', '~': 'not' };

export class ConditionSyntaxError extends Error {
  constructor(text, position, problem) {
    super(`${problem} at position ${position} in condition '${text}'`);
    this.name = 'ConditionSyntaxError';
    this.text = text;
    this.position = position;
    this.problem = problem;
  }
}

function tokenize(text) {
  const tokens = [];
  const re = /\s*(?:([A-Za-z_][A-Za-z0-9_.]*)|(&&|\|\||[()&|!~])|(\S))/y;
  let pos = 0;
  while (pos < text.length) {
    re.lastIndex = pos;
    const m = re.exec(text);
    if (m === null) break; // only trailing whitespace is left
    const start = m.index + m[0].length - (m[1] ?? m[2] ?? m[3]).length;
    if (m[3] !== undefined) throw new ConditionSyntaxError(text, start, `unexpected character '${m[3]}'`);
    if (m[1] !== undefined) tokens.push([KEYWORDS.has(m[1]) ? m[1] : 'event', m[1], start]);
    else tokens.push([ALIASES[m[2]] ?? m[2], m[2], start]);
    pos = re.lastIndex;
  }
  tokens.push(['end', '', text.length]);
  return tokens;
}

/** Parse a condition into {type: 'or'|'and'|'not'|'const'|'event', ...}; throws ConditionSyntaxError. */
export function parseCondition(text) {
  const tokens = tokenize(text);
  let i = 0;
  const peek = () => tokens[i];
  const take = () => tokens[i++];
  const fail = (tok, expected) =>
    new ConditionSyntaxError(text, tok[2], `expected ${expected}, found ${tok[0] === 'end' ? 'end of condition' : `'${tok[1]}'`}`);

  // expr := term ('or' term)*, term := factor ('and' factor)*: one rule per binary operator.
  const operands = (op, next) => () => {
    const items = [next()];
    while (peek()[0] === op) {
      take();
      items.push(next());
    }
    return items.length === 1 ? items[0] : { type: op, operands: items };
  };
  const term = operands('and', () => factor());
  const expr = operands('or', term);
  function factor() {
    const tok = take();
    const kind = tok[0];
    if (kind === 'not') return { type: 'not', operand: factor() };
    if (kind === '(') {
      const inner = expr();
      const close = take();
      if (close[0] !== ')') throw fail(close, `')' to close the '(' at position ${tok[2]}`);
      return inner;
    }
    if (kind === 'true' || kind === 'false') return { type: 'const', value: kind === 'true' };
    if (kind === 'event') return { type: 'event', name: tok[1] };
    throw fail(tok, "an event name, 'not', 'true', 'false' or '('");
  }

  if (peek()[0] === 'end') throw new ConditionSyntaxError(text, 0, 'empty condition');
  const tree = expr();
  if (peek()[0] !== 'end') throw fail(peek(), "'and', 'or' or the end");
  return tree;
}

export function conditionEvents(tree, out = new Set()) {
  if (tree.type === 'event') out.add(tree.name);
  else if (tree.type === 'not') conditionEvents(tree.operand, out);
  else if (tree.type === 'and' || tree.type === 'or') for (const o of tree.operands) conditionEvents(o, out);
  return out;
}

export function evaluateCondition(tree, occurred) {
  switch (tree.type) {
    case 'const':
      return tree.value;
    case 'event':
      return occurred.has(tree.name);
    case 'not':
      return !evaluateCondition(tree.operand, occurred);
    case 'and':
      return tree.operands.every((o) => evaluateCondition(o, occurred));
    default:
      return tree.operands.some((o) => evaluateCondition(o, occurred));
  }
}

/**
 * Live validation of a condition text against the declared events:
 * {valid, position, message} where position is where to draw the error mark
 * (null when the text parses but uses undeclared events).
 */
export function validateCondition(text, events = null) {
  if (text.trim() === '') return { valid: true, position: null, message: null, events: [] };
  try {
    const tree = parseCondition(text);
    const used = [...conditionEvents(tree)].sort();
    if (events) {
      const known = new Set(events);
      const unknown = used.filter((e) => !known.has(e));
      if (unknown.length) {
        const position = text.search(new RegExp(`(?<![A-Za-z0-9_.])${unknown[0].replace(/\./g, '\\.')}(?![A-Za-z0-9_.])`));
        return {
          valid: false,
          position: position >= 0 ? position : null,
          message: `condition uses undeclared event(s) ${unknown.join(', ')}`,
          events: used,
        };
      }
    }
    return { valid: true, position: null, message: null, events: used };
  } catch (err) {
    if (err instanceof ConditionSyntaxError) return { valid: false, position: err.position, message: err.message, events: [] };
    throw err;
  }
}
