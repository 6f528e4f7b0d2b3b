// Task-server health (server-health): every task server of the location map
// and every local process, live over /ws/servers (connected, last
// heartbeat, protocol version, actions running, last error, reconnects,
// restarts). Reconnects by itself; shown from the start, before any run.

import { wsUrl } from '../api/socket.js';
import { h } from '../editor/dom.js';

const RETRY_MS = 2000;

const ago = (t, now) => (typeof t === 'number' ? `${Math.max(0, now - t).toFixed(1)} s ago` : 'never');

export class ServerHealthPanel {
  constructor(base) {
    this.base = base;
    this.el = h('div', { class: 'server-health', testid: 'server-health', 'data-state': 'connecting' }, 'task servers: connecting…');
    this.ws = null;
    this.closed = false;
  }

  start() {
    if (this.closed || this.ws) return;
    const ws = new WebSocket(wsUrl('/ws/servers', this.base));
    this.ws = ws;
    ws.onmessage = (e) => {
      try {
        this.show(JSON.parse(e.data));
      } catch {
        // a frame that is not ours: ignore it
      }
    };
    ws.onclose = () => {
      this.ws = null;
      this.el.dataset.state = 'closed';
      if (!this.closed) setTimeout(() => this.start(), RETRY_MS);
    };
  }

  stop() {
    this.closed = true;
    this.ws?.close();
  }

  show(msg) {
    if (msg.type !== 'servers') return;
    const now = msg.t;
    this.el.dataset.state = 'open';
    const servers = msg.servers.map((s) =>
      h(
        'li',
        { 'data-server': s.name, 'data-connected': String(s.connected), class: s.connected ? 'up' : 'down' },
        h('strong', {}, s.name),
        ` ${s.connected ? 'connected' : 'not connected'}`,
        s.protocol_version !== null ? ` · protocol ${s.protocol_version}` : '',
        ` · heartbeat ${ago(s.last_heartbeat, now)}`,
        ` · ${s.running.length} running`,
        s.running.length ? h('small', {}, ` (${s.running.map((r) => r.action).join(', ')})`) : '',
        s.reconnects ? ` · ${s.reconnects} reconnect(s)` : '',
        s.problem ? h('div', { class: 'problem' }, s.problem) : '',
        s.last_error && s.last_error !== s.problem ? h('div', { class: 'last-error', 'data-at': s.last_error_at }, `last error ${ago(s.last_error_at, now)}: ${s.last_error}`) : '',
      ),
    );
    const processes = msg.processes.map((p) =>
      h('li', { 'data-process': p.name, 'data-state': p.state }, h('strong', {}, p.name), ` ${p.kind} · ${p.state}`, p.pid ? ` · pid ${p.pid}` : '', p.exit_code !== null ? ` · exit ${p.exit_code}` : '', ` · ${p.restarts} restart(s)`, p.message && p.state !== 'running' ? h('div', { class: 'problem' }, p.message) : ''),
    );
    this.el.replaceChildren(
      h('div', {}, 'Task servers'),
      servers.length ? h('ul', { class: 'servers' }, ...servers) : h('p', {}, 'no task server in the location map'),
      h('div', {}, 'Local processes'),
      processes.length ? h('ul', { class: 'processes' }, ...processes) : h('p', {}, 'none'),
    );
  }
}
