// The run websocket with automatic reconnection. It reconnects with
// ?after=<last seq applied> so the server sends exactly the missed records
// (the reducer drops any doubles), backs off 0.25 s .. 4 s, and reports its
// status ('connecting' | 'open' | 'closed') for the connection indicator.

export class RunSocket {
  ws = null;
  closed = false;
  delay = 250;
  timer = null;
  reconnects = 0;

  /**
   * @param {object} o
   * @param {string} o.url websocket URL without the query (ws://host/ws/runs/ID)
   * @param {() => number} o.lastSeq the seq of the last record applied (-1 for none)
   * @param {(msg: object) => void} o.onMessage
   * @param {(status: string) => void} o.onStatus
   */
  constructor({ url, lastSeq, onMessage, onStatus, batch = 100, WebSocketImpl = globalThis.WebSocket }) {
    Object.assign(this, { url, batch, lastSeq, onMessage, onStatus, WS: WebSocketImpl });
    this.connect();
  }

  connect() {
    if (this.closed) return;
    this.onStatus('connecting');
    const seq = this.lastSeq();
    // batch: a busy run's records arrive several to a frame ('records' messages).
    const query = new URLSearchParams({ batch: String(this.batch) });
    if (seq >= 0) query.set('after', String(seq));
    const ws = new this.WS(`${this.url}?${query}`);
    this.ws = ws;
    ws.onopen = () => {
      this.delay = 250;
      this.onStatus('open');
    };
    ws.onmessage = (ev) => {
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return; // not ours
      }
      this.onMessage(msg);
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      // 4404: no such run; 1008: the request was refused. Retrying cannot help.
      if (ev.code === 4404 || ev.code === 1008) this.closed = true;
      if (this.closed) {
        this.onStatus('closed');
        return;
      }
      this.onStatus('connecting');
      this.reconnects += 1;
      this.timer = setTimeout(() => this.connect(), this.delay);
      this.delay = Math.min(4000, this.delay * 2);
    };
    ws.onerror = () => {
      // onclose follows and schedules the reconnect
    };
  }

  close() {
    this.closed = true;
    clearTimeout(this.timer);
    if (this.ws) this.ws.close();
    else this.onStatus('closed');
  }
}

/** ws:// or wss:// URL of a path on the page's origin (or on an explicit http base). */
export function wsUrl(path, base = '') {
  const origin = base || globalThis.location.origin;
  return origin.replace(/^http/, 'ws') + path;
}
