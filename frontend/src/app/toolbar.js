// The toolbar: each button runs a named action (core/actions.js) and is
// disabled while that action is not available: its module is not in the
// active set (the modeler's Undo in the monitor), or its own test fails
// (nothing to undo). A button naming several actions runs the first one
// available (a toggle: enter or leave).

import { showHelp } from '../editor/help.js';
import { TOOLS } from './editing.js';

/** data-testid of a toolbar button -> the actions it runs. */
export const BUTTONS = {
  ...Object.fromEntries(TOOLS.map((t) => [`tool-${t}`, [`tool.${t}`]])),
  'btn-undo': ['undo'],
  'btn-redo': ['redo'],
  'btn-save': ['save'],
  'btn-new': ['new'],
  'btn-open': ['open'],
  'btn-history': ['history'],
  'btn-import': ['import'],
  'btn-export-json': ['export.json'],
  'btn-export-pnml': ['export.pnml'],
  'btn-fit': ['fit'],
  'btn-zoom-in': ['zoom.in'],
  'btn-zoom-out': ['zoom.out'],
  'btn-snap': ['snap'],
  'btn-layout': ['layout'],
  'btn-mark-errors': ['mark-errors'],
  'btn-hide-errors': ['hide-errors'],
  'btn-help': ['help'],
  'btn-analyze': ['analyze'],
  'btn-token-game': ['token-game.enter', 'token-game.leave'],
  'btn-run': ['run.start'],
  'btn-step': ['run.step'],
  'btn-pause': ['run.pause'],
  'btn-resume': ['run.resume'],
  'btn-stop': ['run.stop'],
  'btn-edit': ['run.leave'],
};

export class Toolbar {
  static id = 'toolbar';

  constructor(core) {
    this.core = core;
    core.actions.register('help', () => showHelp());
    this.buttons = [];
    for (const [testid, names] of Object.entries(BUTTONS)) {
      const b = core.$(testid);
      if (!b) continue;
      this.buttons.push([b, names]);
      b.addEventListener('click', (e) => {
        e.preventDefault();
        const name = names.find((n) => core.actions.isEnabled(n));
        if (!name) return;
        try {
          Promise.resolve(core.actions.run(name)).catch((err) => core.messages.notify(err));
        } catch (err) {
          core.messages.notify(err);
        }
      });
    }
    core.bus.on('state.changed', () => this.update());
  }

  /** Enable exactly the buttons whose action is available now (written only on change: no restyle per frame). */
  update() {
    const { actions } = this.core;
    for (const [b, names] of this.buttons) {
      const off = !names.some((n) => actions.has(n) && actions.isEnabled(n));
      if (b.disabled !== off) b.disabled = off;
    }
  }
}
