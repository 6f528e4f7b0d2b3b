// The token game's state: the marking reached from the document's initial
// marking by the transitions fired so far, the events the user set (the
// conditions of an interpreted net hold or not by them, paper II.A), and the
// history of firings with a position in it for stepping back and forward.
// It never touches the document: leaving the game leaves the net as it was.
// The firing rule is core/rules.js FiringRule. DOM-free.

import { initialMarking } from './model.js';
import { FiringRule } from './rules.js';

/**
 * A small seeded generator (mulberry32, T. Ettinger 2017): the same seed
 * gives the same random firings in every browser.
 *
 * @returns {() => number} uniform numbers in [0, 1)
 */
export function seededRandom(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

export class TokenGameState {
  constructor(doc) {
    this.rule = new FiringRule(doc);
    this.m0 = initialMarking(doc);
    this.events = new Set();
    // Events gate conditions only in an interpreted net (one that declares events).
    this.interpreted = (doc.interpretation?.events ?? []).length > 0 || Object.keys(this.rule.conditions).length > 0;
    this.steps = []; // [{transition, marking}] the marking after each firing
    this.at = 0; // steps[0 .. at-1] are in effect
  }

  get marking() {
    return this.at === 0 ? this.m0 : this.steps[this.at - 1].marking;
  }

  get gate() {
    return this.interpreted ? this.events : null;
  }

  whyNot(t) {
    return this.rule.whyNot(this.marking, t, this.gate);
  }

  enabled() {
    return this.rule.enabled(this.marking, this.gate);
  }

  setEvent(name, occurred) {
    if (occurred) this.events.add(name);
    else this.events.delete(name);
  }

  /** Fire t (throws RuleError saying why when it is not enabled); later history is dropped. */
  fire(t) {
    const marking = this.rule.fire(this.marking, t, this.gate);
    this.steps.length = this.at;
    this.steps.push({ transition: t, marking });
    this.at += 1;
    return marking;
  }

  canBack() {
    return this.at > 0;
  }

  canForward() {
    return this.at < this.steps.length;
  }

  back() {
    if (this.canBack()) this.at -= 1;
  }

  forward() {
    if (this.canForward()) this.at += 1;
  }

  /** Go to history position i (0 = m0). */
  goTo(i) {
    this.at = Math.max(0, Math.min(this.steps.length, i));
  }

  /** Fire up to n transitions, each drawn uniformly from the enabled ones; stops at a dead marking. */
  fireRandom(n, seed) {
    const rand = seededRandom(seed);
    const fired = [];
    for (let i = 0; i < n; i += 1) {
      const en = this.enabled();
      if (!en.length) break;
      const t = en[Math.floor(rand() * en.length)];
      this.fire(t);
      fired.push(t);
    }
    return fired;
  }
}
