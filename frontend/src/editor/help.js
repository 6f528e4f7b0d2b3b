// The keyboard and mouse reference, shown by "?" or the toolbar's "?" button
// (as PIPE's and Groot's help lists do). One table, so what the dialog says
// and what canvas.js does are reviewed side by side; the e2e test presses
// the keys of this table and checks their effect.

import { h, modal } from './dom.js';

/** [keys, what they do], in the order shown. */
export const SHORTCUTS = Object.freeze([
  ['V or S', 'select tool: click, shift-click to add, drag a box to select, drag to move'],
  ['P', 'place tool: click empty canvas to create a place'],
  ['T', 'transition tool: click empty canvas to create a transition'],
  ['A', 'arc tool: click (or drag from) a node, then the other node; clicks on empty canvas on the way add waypoints'],
  ['I', 'inhibitor arc tool (place to transition)'],
  ['Delete / Backspace', 'delete the selection (a macro-place deletes what it stands for)'],
  ['Ctrl+Z', 'undo'],
  ['Ctrl+Shift+Z / Ctrl+Y', 'redo'],
  ['Ctrl+C / Ctrl+X / Ctrl+V', 'copy / cut / paste (also into another net or tab)'],
  ['Ctrl+A', 'select everything drawn'],
  ['Ctrl+S', 'save to the service'],
  ['Escape', 'cancel the arc being drawn, clear the selection'],
  ['Arrow keys', 'move the selection by one grid step (with Shift: by 1 px)'],
  ['+ / −', 'add / remove an initial token on the selected places'],
  ['F', 'fit the net in the window'],
  ['G', 'show / hide the grid'],
  ['H', 'hide / show the error-recovery branches'],
  ['?', 'this help'],
  ['wheel', 'zoom about the pointer'],
  ['Space+drag, middle drag, Alt+drag', 'pan'],
  ['drag a label', 'move the label (one undo step); "reset label" in the properties puts it back'],
  ['double-click an arc', 'add a waypoint there; drag a waypoint to move it, double-click it to remove it'],
  ['double-click a macro-place', 'unfold it'],
  ['double-click a node', 'edit its name'],
]);

export function showHelp() {
  const table = h(
    'table',
    { class: 'help-keys', testid: 'help-keys' },
    SHORTCUTS.map(([keys, what]) => h('tr', {}, h('th', {}, keys), h('td', {}, what))),
  );
  return modal('Keyboard and mouse', table, [{ label: 'Close', value: 'cancel', testid: 'btn-help-close' }], 'help-dialog');
}
