// The properties panel: everything the net document holds about the
// selected element (or about the document when nothing is selected). Each
// change of a field is one command, hence one undo step, run through the
// modeler's 'execute' action: where that action is not available (the
// monitor) the net's fields are read-only. Other modules add their own part
// for an element through the bus ('properties.place', 'properties.transition',
// 'properties.learned'), e.g. the monitor's run controls.

import { validateCondition } from '../core/conditions.js';
import { macroLabel } from '../core/fold.js';
import { findArc, findPlace, findTask, findTransition, newAction, outputTransitions, PLACE_ROLES } from '../core/model.js';
import { h, numberOrNull, row } from './dom.js';

export class PropertiesPanel {
  static id = 'properties';

  constructor(core) {
    this.core = core;
    this.root = core.$('properties');
    core.bus.on('selection.changed', () => this.render());
    core.bus.on('canvas.redrawn', () => this.render());
    core.bus.on('mode.changed', () => this.render());
  }

  /** Can the net's fields be edited here (the modeler's commands available)? */
  get editable() {
    return this.core.actions.isEnabled('execute');
  }

  run(name, params) {
    if (!this.editable) return false;
    try {
      this.core.actions.run('execute', name, params);
      return true;
    } catch (err) {
      this.core.messages.notify(err);
      this.render();
      return false;
    }
  }

  /** Focus a field of the panel (double-click on a node: its name). */
  focus(name) {
    const e = this.root.querySelector(`[data-testid="prop-${name}"]`);
    if (e) {
      e.focus();
      e.select?.();
    }
  }

  render() {
    const core = this.core;
    const doc = core.doc;
    const sel = [...core.selected.ids];
    const focused = document.activeElement?.getAttribute?.('data-testid');
    this.root.textContent = '';
    let body;
    if (sel.length === 0) body = this.documentPanel(doc);
    else if (sel.length > 1) body = this.multiPanel(doc, sel);
    else if (findPlace(doc, sel[0])) body = this.placePanel(doc, findPlace(doc, sel[0]));
    else if (findTransition(doc, sel[0])) body = this.transitionPanel(doc, findTransition(doc, sel[0]));
    else if (findArc(doc, sel[0])) body = this.arcPanel(doc, findArc(doc, sel[0]));
    else if (core.folds.some((f) => f.id === sel[0])) body = this.macroPanel(core.folds.find((f) => f.id === sel[0]));
    else body = this.documentPanel(doc);
    // In the monitor the net's fields are read-only; the run's own controls (tokens, breakpoints) are not.
    if (!this.editable) for (const e of body.querySelectorAll('input, select, textarea, button')) if (!e.closest('.run-controls')) e.disabled = true;
    this.root.append(body);
    if (focused) this.root.querySelector(`[data-testid="${focused}"]`)?.focus();
  }

  input(testid, value, onchange, attrs = {}) {
    return h('input', { testid, value: value ?? '', onchange: (e) => onchange(e.target.value, e), ...attrs });
  }

  documentPanel(doc) {
    const it = doc.interpretation;
    const controls = doc.net.places.filter((p) => p.role === 'control');
    const goal = it.goal_marking ? Object.entries(it.goal_marking).map(([p, n]) => `${p}:${n}`).join(', ') : '';
    return h(
      'div',
      {},
      h('h3', {}, 'Net'),
      row('Name', this.input('prop-doc-name', doc.name, (v) => this.run('document.update', { changes: { name: v } }))),
      row('Description', h('textarea', { testid: 'prop-doc-description', rows: 3, onchange: (e) => this.run('document.update', { changes: { description: e.target.value } }) }, doc.description)),
      row(
        'Events',
        this.input('prop-events', it.events.join(', '), (v) =>
          this.run('events.set', { events: v.split(/[\s,]+/).filter(Boolean) }),
        ),
        h('small', {}, 'comma separated; conditions may use only these'),
      ),
      row(
        'Step place',
        h(
          'select',
          { testid: 'prop-step-place', onchange: (e) => this.run('document.update', { changes: { step_place: e.target.value || null } }) },
          h('option', { value: '' }, '(none)'),
          controls.map((p) => h('option', { value: p.id, selected: it.step_place === p.id }, p.id)),
        ),
      ),
      row(
        'Goal marking',
        this.input('prop-goal', goal, (v) => {
          const text = v.trim();
          if (!text) return this.run('document.update', { changes: { goal_marking: null } });
          const m = {};
          for (const part of text.split(',')) {
            const [p, n] = part.split(':').map((s) => s.trim());
            m[p] = Number(n ?? 1);
          }
          return this.run('document.update', { changes: { goal_marking: m } });
        }),
        h('small', {}, 'place:tokens, ...'),
      ),
      h('p', { class: 'stats' }, `${doc.net.places.length} places, ${doc.net.transitions.length} transitions, ${doc.net.arcs.length} arcs`),
    );
  }

  idRow(id) {
    return row('Id', this.input('prop-id', id, (v) => {
      if (this.run('element.rename', { id, newId: v.trim() })) this.core.selected.select([v.trim()]);
    }));
  }

  placePanel(doc, p) {
    const parts = [
      h('h3', {}, 'Place'),
      this.idRow(p.id),
      row('Name', this.input('prop-name', p.name, (v) => this.run('place.update', { id: p.id, changes: { name: v } }))),
      row('Tokens', this.input('prop-tokens', p.initial_tokens, (v) => this.run('tokens.set', { id: p.id, tokens: Number(v) }), { type: 'number', min: 0, step: 1 })),
      row('Capacity', this.input('prop-capacity', p.capacity ?? '', (v) => this.run('place.update', { id: p.id, changes: { capacity: numberOrNull(v) } }), { type: 'number', min: 1, step: 1, placeholder: 'none' })),
      row(
        'Role',
        h(
          'select',
          { testid: 'prop-role', onchange: (e) => this.run('place.update', { id: p.id, changes: { role: e.target.value } }) },
          PLACE_ROLES.map((r) => h('option', { value: r, selected: p.role === r }, r.replace('_', ' '))),
        ),
      ),
      row(
        'Sojourn rate (1/s)',
        this.input('prop-place-rate', doc.timing.places[p.id]?.rate_per_s ?? '', (v) => this.run('timing.place', { id: p.id, rate_per_s: numberOrNull(v) }), { type: 'number', step: 'any', placeholder: 'none' }),
      ),
      this.hiddenRow(doc, p.id),
      this.labelRow(doc, p.id),
    ];
    if (p.role === 'primitive_task') parts.push(this.taskSection(doc, p));
    parts.push(...this.core.bus.collect('properties.place', p));
    return h('div', {}, parts);
  }

  /** "reset label" when the label was dragged away from its default place. */
  labelRow(doc, id) {
    if (!doc.layout.labels[id]) return null;
    return h('button', { type: 'button', testid: 'btn-label-reset', onclick: () => this.run('label.move', { id, offset: null }) }, 'reset label');
  }

  hiddenRow(doc, id) {
    return row(
      'Hidden (error branch)',
      h('input', { type: 'checkbox', testid: 'prop-hidden', checked: doc.interpretation.hidden.includes(id), onchange: (e) => this.run('hidden.set', { ids: [id], hidden: e.target.checked }) }),
    );
  }

  taskSection(doc, p) {
    const task = findTask(doc, p.id) ?? { actions: [newAction('action1')], success_transitions: [], failure_transitions: [], error_transitions: [], required_reliability: null };
    const save = (next) => this.run('task.set', { place: p.id, task: next });
    const setAction = (i, key, value) => {
      const actions = task.actions.map((a, j) => (j === i ? { ...a, [key]: value } : a));
      save({ ...task, actions });
    };
    const rows = task.actions.map((a, i) =>
      h(
        'tr',
        { 'data-action': a.name },
        h('td', {}, this.input(`action-name-${i}`, a.name, (v) => setAction(i, 'name', v.trim()))),
        h('td', {}, this.input(`action-cost-${i}`, a.cost, (v) => setAction(i, 'cost', Number(v)), { type: 'number', step: 'any', min: 0 })),
        h('td', {}, this.input(`action-reliability-${i}`, a.reliability, (v) => setAction(i, 'reliability', Number(v)), { type: 'number', step: 'any', min: 0, max: 1 })),
        h('td', {}, this.input(`action-duration-${i}`, a.mean_duration_s ?? '', (v) => setAction(i, 'mean_duration_s', numberOrNull(v)), { type: 'number', step: 'any', min: 0, placeholder: '-' })),
        h('td', {}, this.input(`action-location-${i}`, a.location ?? '', (v) => setAction(i, 'location', v.trim() || null), { placeholder: 'task server' })),
        h('td', {}, h('button', { type: 'button', title: 'remove', testid: `action-remove-${i}`, disabled: task.actions.length < 2, onclick: () => save({ ...task, actions: task.actions.filter((_, j) => j !== i) }) }, '×')),
      ),
    );
    const jsonField = (i, key, label) =>
      h(
        'details',
        { class: 'json-field' },
        h('summary', {}, `${task.actions[i].name}: ${label}`),
        h('textarea', {
          testid: `action-${key}-${i}`,
          rows: 3,
          spellcheck: 'false',
          onchange: (e) => {
            try {
              setAction(i, key, JSON.parse(e.target.value || (key === 'trials' ? '[]' : '{}')));
            } catch (err) {
              this.core.messages.notify(`primitive task ${p.id} action ${task.actions[i].name}: ${key} is not valid JSON (${err.message})`);
            }
          },
        }, JSON.stringify(task.actions[i][key] ?? (key === 'trials' ? [] : {}))),
      );
    const extras = task.actions.map((_, i) => [jsonField(i, 'parameters', 'parameters (JSON object)'), jsonField(i, 'trials', 'trials [{element, reliability, cost}]')]);
    const outs = outputTransitions(doc, p.id);
    const exitOf = (t) =>
      task.success_transitions.includes(t) ? 'success' : task.failure_transitions.includes(t) ? 'failure' : task.error_transitions.includes(t) ? 'error' : '';
    const setExit = (t, kind) => {
      const strip = (list) => list.filter((x) => x !== t);
      const next = { ...task, success_transitions: strip(task.success_transitions), failure_transitions: strip(task.failure_transitions), error_transitions: strip(task.error_transitions) };
      if (kind) next[`${kind}_transitions`] = [...next[`${kind}_transitions`], t];
      save(next);
    };
    const learned = this.core.bus.collect('properties.learned', p.id)[0] ?? null;
    return h(
      'div',
      { class: 'task' },
      h('h4', {}, 'Primitive actions'),
      h(
        'table',
        { class: 'actions', testid: 'actions-table' },
        h('tr', {}, ['name', 'cost', 'R', 'mean s', 'where', ''].map((c) => h('th', {}, c))),
        rows,
      ),
      extras,
      h('button', { type: 'button', testid: 'action-add', onclick: () => {
        let n = task.actions.length + 1;
        while (task.actions.some((a) => a.name === `action${n}`)) n += 1;
        save({ ...task, actions: [...task.actions, newAction(`action${n}`)] });
      } }, '+ action'),
      h('h4', {}, 'Exits'),
      outs.length === 0 ? h('p', { class: 'hint' }, 'no output transitions yet') : null,
      outs.map((t) =>
        row(
          t,
          h('select', { testid: `exit-${t}`, onchange: (e) => setExit(t, e.target.value) }, ['', 'success', 'failure', 'error'].map((k) => h('option', { value: k, selected: exitOf(t) === k }, k || '(none)'))),
        ),
      ),
      row('Required R', this.input('prop-required-r', task.required_reliability ?? '', (v) => save({ ...task, required_reliability: numberOrNull(v) }), { type: 'number', step: 'any', min: 0, max: 1, placeholder: 'none' })),
      learned ? h('div', { class: 'learned' }, h('h4', {}, 'Learned selection probabilities'), Object.entries(learned).map(([a, q]) => h('div', {}, `${a}: ${Number(q).toFixed(3)}`))) : null,
    );
  }

  transitionPanel(doc, t) {
    const it = doc.interpretation;
    const cond = it.conditions[t.id] ?? '';
    const msg = h('div', { class: 'cond-error', testid: 'condition-error' });
    const marker = h('pre', { class: 'cond-marker' });
    const showValidation = (text) => {
      const v = validateCondition(text, it.events);
      msg.textContent = v.valid ? '' : v.message;
      marker.textContent = v.valid || v.position === null ? '' : `${text}\n${' '.repeat(v.position)}^`;
      condInput.classList.toggle('invalid', !v.valid);
      return v;
    };
    const condInput = h('input', {
      testid: 'prop-condition',
      value: cond,
      spellcheck: 'false',
      placeholder: 'true',
      oninput: (e) => showValidation(e.target.value),
      onchange: (e) => {
        const v = showValidation(e.target.value);
        if (v.valid) this.run('condition.set', { id: t.id, text: e.target.value });
        else this.validateOnServer(e.target.value, it.events, msg);
      },
    });
    const timing = doc.timing.transitions[t.id] ?? null;
    const setTiming = (changes) => {
      if (changes === null) return this.run('timing.transition', { id: t.id, timing: null });
      const base = timing ?? { kind: 'timed', rate_per_s: null, server: 'single', weight: null, priority: 1 };
      const next = { ...base, ...changes };
      if (next.kind === 'timed') next.weight = null;
      else next.rate_per_s = null;
      return this.run('timing.transition', { id: t.id, timing: next });
    };
    const panel = h(
      'div',
      {},
      h('h3', {}, 'Transition'),
      this.idRow(t.id),
      row('Name', this.input('prop-name', t.name, (v) => this.run('transition.update', { id: t.id, changes: { name: v } }))),
      row('Condition', condInput),
      marker,
      msg,
      h('h4', {}, 'GSPN timing'),
      row(
        'Kind',
        h(
          'select',
          { testid: 'prop-timing-kind', onchange: (e) => setTiming(e.target.value ? { kind: e.target.value } : null) },
          ['', 'timed', 'immediate'].map((k) => h('option', { value: k, selected: (timing?.kind ?? '') === k }, k || '(none)')),
        ),
      ),
      timing?.kind === 'timed'
        ? [
            row('Rate (1/s)', this.input('prop-rate', timing.rate_per_s ?? '', (v) => setTiming({ rate_per_s: numberOrNull(v) }), { type: 'number', step: 'any', min: 0 })),
            row('Server', h('select', { testid: 'prop-server', onchange: (e) => setTiming({ server: e.target.value }) }, ['single', 'infinite'].map((s) => h('option', { value: s, selected: timing.server === s }, s)))),
          ]
        : null,
      timing?.kind === 'immediate' ? row('Weight', this.input('prop-weight', timing.weight ?? '', (v) => setTiming({ weight: numberOrNull(v) }), { type: 'number', step: 'any', min: 0 })) : null,
      timing ? row('Priority', this.input('prop-priority', timing.priority, (v) => setTiming({ priority: Number(v) }), { type: 'number', step: 1, min: 1 })) : null,
      this.hiddenRow(doc, t.id),
      this.labelRow(doc, t.id),
      this.core.bus.collect('properties.transition', t),
    );
    showValidation(cond);
    return panel;
  }

  arcPanel(doc, a) {
    return h(
      'div',
      {},
      h('h3', {}, 'Arc'),
      this.idRow(a.id),
      h('p', {}, `${a.source} → ${a.target}`),
      row('Weight', this.input('prop-weight', a.weight, (v) => this.run('arc.update', { id: a.id, changes: { weight: Number(v) } }), { type: 'number', min: 1, step: 1 })),
      row(
        'Kind',
        h(
          'select',
          {
            testid: 'prop-arc-kind',
            onchange: (e) => {
              const before = new Set(doc.net.arcs.map((x) => x.id));
              if (this.run('arc.update', { id: a.id, changes: { kind: e.target.value } })) {
                const fresh = doc.net.arcs.find((x) => !before.has(x.id));
                this.core.selected.select([fresh ? fresh.id : a.id]);
              }
            },
          },
          ['normal', 'inhibitor'].map((k) => h('option', { value: k, selected: a.kind === k }, k)),
        ),
      ),
      h('p', { class: 'hint' }, 'double-click the arc to add a waypoint; double-click a waypoint to remove it'),
      h('button', { type: 'button', onclick: () => this.run('arc.waypoints', { id: a.id, points: [] }) }, 'straighten'),
    );
  }

  multiPanel(doc, sel) {
    const nodes = sel.filter((id) => findPlace(doc, id) || findTransition(doc, id));
    const pair = sel.length === 2 && sel.every((id) => findTransition(doc, id)) ? sel : null;
    return h(
      'div',
      {},
      h('h3', {}, `${sel.length} elements`),
      h('button', { type: 'button', testid: 'btn-hide-selection', onclick: () => this.run('hidden.set', { ids: nodes, hidden: true }) }, 'mark hidden'),
      h('button', { type: 'button', onclick: () => this.run('hidden.set', { ids: nodes, hidden: false }) }, 'unmark hidden'),
      h('button', { type: 'button', testid: 'btn-fold', disabled: nodes.length < 2, onclick: () => this.guard(() => this.core.actions.run('fold.selection')) }, 'fold into macro-place'),
      pair
        ? h('button', { type: 'button', testid: 'btn-fold-branches', title: 'fold the concurrent branches between this fork and join', onclick: () => this.guard(() => this.core.actions.run('fold.branches', pair[0], pair[1])) }, `fold the branches between ${pair[0]} and ${pair[1]}`)
        : null,
      h('button', { type: 'button', onclick: () => this.guard(() => this.core.actions.run('delete')) }, 'delete'),
    );
  }

  macroPanel(fold) {
    const doc = this.core.doc;
    return h(
      'div',
      {},
      h('h3', {}, 'Macro-place'),
      this.idRow(fold.id),
      h('p', { testid: 'macro-label' }, macroLabel(doc, fold)),
      h('p', {}, `stands for ${fold.members.length} nodes: ${fold.members.join(', ')}; saved with the net`),
      h('button', { type: 'button', testid: 'btn-unfold', disabled: !this.editable, onclick: () => this.guard(() => this.core.actions.run('unfold', fold.id)) }, 'unfold'),
      this.labelRow(doc, fold.id),
    );
  }

  /** Run a UI action; a refused one is shown in the message bar. */
  guard(fn) {
    try {
      fn();
    } catch (err) {
      this.core.messages.notify(err);
    }
  }

  /** The service's verdict on a condition the browser refused (its message replaces the local one when it differs). */
  async validateOnServer(text, events, target) {
    if (!this.core.documents.server) return;
    try {
      const v = await this.core.api.validateCondition(text, events);
      if (!v.valid && v.error) target.textContent = `${v.error.message} (server)`;
    } catch {
      // the local message stays
    }
  }
}
