// A tiny hyperscript for building panels: h('div', {class: 'x', onclick}, ...children).

export function h(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs ?? {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
    else if (k === 'value') e.value = v;
    else if (k === 'checked') e.checked = Boolean(v);
    else if (k === 'testid') e.setAttribute('data-testid', v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat(Infinity)) {
    if (c === null || c === undefined || c === false) continue;
    e.appendChild(typeof c === 'string' || typeof c === 'number' ? document.createTextNode(String(c)) : c);
  }
  return e;
}

/** A labelled row of the properties panel. */
export function row(label, input, hint = null) {
  return h('label', { class: 'row' }, h('span', { class: 'row-label' }, label), input, hint);
}

/** Parse a number input: '' -> null, else a finite number or NaN. */
export function numberOrNull(text) {
  const t = String(text).trim();
  if (t === '') return null;
  return Number(t);
}

/** A modal dialog; resolves with the value of the button pressed (and the form's fields), or null on cancel. */
export function modal(title, body, buttons, testid = 'dialog') {
  return new Promise((resolve) => {
    const form = h('form', { method: 'dialog' });
    const dlg = h('dialog', { class: 'modal', testid }, form);
    form.append(h('h3', {}, title), body, h('div', { class: 'buttons' }, ...buttons.map((b) => h('button', { value: b.value, testid: b.testid ?? null, class: b.primary ? 'primary' : null }, b.label))));
    document.body.appendChild(dlg);
    dlg.addEventListener('close', () => {
      const value = dlg.returnValue || null;
      const fields = {};
      for (const input of form.querySelectorAll('input, textarea, select')) if (input.name) fields[input.name] = input.value;
      dlg.remove();
      resolve(value === 'cancel' || value === null ? null : { value, fields });
    });
    dlg.showModal();
  });
}
