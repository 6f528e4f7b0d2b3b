// Replay of a finished run (replay-slider): the marking right after record
// k, from the service (GET /api/runs/{id}/marking?seq=k: rebuilt from the
// records by the state equation), painted on the canvas; play/pause walks k
// at a chosen speed (records per second).

import { h } from '../editor/dom.js';

export class ReplayControl {
  /**
   * @param {{api: object, onMarking: (marking: object|null, seq: number) => void, onError: (e: any) => void}} o
   */
  constructor({ api, onMarking, onError }) {
    this.api = api;
    this.onMarking = onMarking;
    this.onError = onError;
    this.runId = null;
    this.timer = null;
    this.asked = 0; // the newest request: older answers arriving late are dropped
    this.slider = h('input', { type: 'range', min: 1, max: 1, value: 1, step: 1, testid: 'replay-slider', 'aria-label': 'replay: the marking after record k' });
    this.play = h('button', { type: 'button', testid: 'replay-play', 'aria-pressed': 'false' }, '▶ play');
    this.speed = h('select', { testid: 'replay-speed', title: 'records per second' }, ...[1, 5, 20, 100].map((v) => h('option', { value: v, selected: v === 5 }, `${v}/s`)));
    this.text = h('span', { testid: 'replay-seq' }, '');
    this.el = h('div', { class: 'replay', testid: 'replay', hidden: true }, 'Replay ', this.slider, ' ', this.play, ' ', this.speed, ' ', this.text);
    this.slider.addEventListener('input', () => this.show(Number(this.slider.value)));
    this.play.addEventListener('click', () => (this.timer ? this.pause() : this.start()));
  }

  /** Offer the replay of a run with records 1..last (null: none). */
  open(runId, last) {
    this.pause();
    this.runId = runId;
    this.el.hidden = !runId || !(last > 0);
    if (this.el.hidden) return;
    this.slider.max = String(last);
    this.slider.value = String(last);
    this.text.textContent = `record ${last} of ${last}`;
    this.el.dataset.seq = String(last);
  }

  close() {
    this.open(null, 0);
  }

  async show(seq) {
    if (!this.runId) return;
    const ask = ++this.asked;
    this.slider.value = String(seq);
    try {
      const res = await this.api.marking(this.runId, seq);
      if (ask !== this.asked) return;
      this.text.textContent = `record ${seq} of ${this.slider.max}`;
      this.el.dataset.seq = String(seq);
      this.onMarking(res.marking, seq);
    } catch (err) {
      this.onError(err);
    }
  }

  start() {
    if (!this.runId) return;
    if (Number(this.slider.value) >= Number(this.slider.max)) this.slider.value = '1';
    this.play.setAttribute('aria-pressed', 'true');
    this.play.textContent = '❚❚ pause';
    const tick = () => {
      const k = Number(this.slider.value);
      if (k >= Number(this.slider.max)) {
        this.pause();
        return;
      }
      this.show(k + 1).then(() => {
        if (this.timer) this.timer = setTimeout(tick, 1000 / Number(this.speed.value));
      });
    };
    this.timer = setTimeout(tick, 0);
  }

  pause() {
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
    this.play.setAttribute('aria-pressed', 'false');
    this.play.textContent = '▶ play';
  }
}
