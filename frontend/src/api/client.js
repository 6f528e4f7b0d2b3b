// The REST client of the rtm service (backend/api). One function per route;
// errors become ApiError carrying the server's {"error": {code, message,
// element, problem}} body, so the UI can name the element at fault. No DOM
// beyond fetch.

export class ApiError extends Error {
  constructor(status, body) {
    const e = body?.error ?? {};
    super(e.message ?? (typeof body === 'string' && body ? body : `HTTP ${status}`));
    this.name = 'ApiError';
    this.status = status;
    this.code = e.code ?? null;
    this.element = e.element ?? null;
    this.problem = e.problem ?? null;
    this.body = body;
  }
}

export class ApiClient {
  /** @param {string} base the service origin ('' = same origin). */
  constructor(base = '', fetchImpl = globalThis.fetch?.bind(globalThis)) {
    this.base = base.replace(/\/$/, '');
    this.fetch = fetchImpl;
  }

  async request(method, path, { json, body, headers = {}, raw = false } = {}) {
    const init = { method, headers: { ...headers } };
    if (json !== undefined) {
      init.body = JSON.stringify(json);
      init.headers['Content-Type'] = 'application/json';
    } else if (body !== undefined) init.body = body;
    let res;
    try {
      res = await this.fetch(`${this.base}${path}`, init);
    } catch (err) {
      throw new ApiError(0, { error: { code: 'unreachable', message: `the service is unreachable (${err.message})` } });
    }
    if (raw && res.ok) return res;
    const text = await res.text();
    let data = text;
    try {
      data = text ? JSON.parse(text) : null;
    } catch {
      // a non-JSON body (an export, or a proxy's error page) stays text
    }
    if (!res.ok) throw new ApiError(res.status, data);
    return data;
  }

  health() {
    return this.request('GET', '/api/health');
  }

  listNets() {
    return this.request('GET', '/api/nets');
  }

  /** The reachability graph of a net's saved revision (JSON), cut at maxStates markings. */
  reachabilityGraph(id, maxStates) {
    return this.request('GET', `/api/nets/${encodeURIComponent(id)}/reachability-graph?max_states=${encodeURIComponent(maxStates)}`);
  }

  /** Where the graph is exported (format dot or graphml), for a download link. */
  reachabilityGraphUrl(id, format, maxStates) {
    return `${this.base}/api/nets/${encodeURIComponent(id)}/reachability-graph?format=${format}&max_states=${maxStates}`;
  }

  createNet(document) {
    return this.request('POST', '/api/nets', { json: document });
  }

  getNet(id) {
    return this.request('GET', `/api/nets/${encodeURIComponent(id)}`);
  }

  /** PUT with the revision the edit started from; a 409 ApiError has body.current_revision and body.current. */
  saveNet(id, baseRevision, document) {
    return this.request('PUT', `/api/nets/${encodeURIComponent(id)}`, { json: { base_revision: baseRevision, document } });
  }

  deleteNet(id) {
    return this.request('DELETE', `/api/nets/${encodeURIComponent(id)}`);
  }

  history(id) {
    return this.request('GET', `/api/nets/${encodeURIComponent(id)}/history`);
  }

  restore(id, revision) {
    return this.request('POST', `/api/nets/${encodeURIComponent(id)}/restore`, { json: { revision } });
  }

  importNet(text, kind) {
    const type = kind === 'json' ? 'application/json' : 'application/xml';
    return this.request('POST', '/api/nets/import', { body: text, headers: { 'Content-Type': type } });
  }

  async exportNet(id, format) {
    const res = await this.request('GET', `/api/nets/${encodeURIComponent(id)}/export?format=${format}`, { raw: true });
    return res.text();
  }

  validate(document) {
    return this.request('POST', '/api/validate', { json: document });
  }

  validateCondition(condition, events) {
    return this.request('POST', '/api/validate/condition', { json: { condition, events } });
  }

  qualitative(id) {
    return this.request('POST', `/api/nets/${encodeURIComponent(id)}/analysis/qualitative`);
  }

  coverability(id) {
    return this.request('GET', `/api/nets/${encodeURIComponent(id)}/analysis/coverability`);
  }

  startJob(id, kind, params = {}) {
    return this.request('POST', `/api/nets/${encodeURIComponent(id)}/jobs`, { json: { kind, params } });
  }

  job(jobId) {
    return this.request('GET', `/api/jobs/${encodeURIComponent(jobId)}`);
  }

  cancelJob(jobId) {
    return this.request('DELETE', `/api/jobs/${encodeURIComponent(jobId)}`);
  }

  listRuns(netId) {
    return this.request('GET', `/api/runs?net_id=${encodeURIComponent(netId)}`);
  }

  createRun(netId, options = {}) {
    return this.request('POST', '/api/runs', { json: { net_id: netId, ...options } });
  }

  runControl(runId, verb, json = undefined) {
    return this.request('POST', `/api/runs/${encodeURIComponent(runId)}/${verb}`, json === undefined ? {} : { json });
  }

  changeTokens(runId, place, delta, reason) {
    return this.request('POST', `/api/runs/${encodeURIComponent(runId)}/tokens`, { json: { place, delta, reason } });
  }

  breakpoint(runId, element, enabled) {
    return this.request('POST', `/api/runs/${encodeURIComponent(runId)}/breakpoints`, { json: { element, enabled } });
  }

  marking(runId, seq) {
    return this.request('GET', `/api/runs/${encodeURIComponent(runId)}/marking?seq=${seq}`);
  }

  createSeries(netId, runs, options = {}) {
    return this.request('POST', '/api/series', { json: { net_id: netId, runs, options } });
  }

  getSeries(seriesId) {
    return this.request('GET', `/api/series/${encodeURIComponent(seriesId)}`);
  }

  listSeries(netId, state = null) {
    const q = new URLSearchParams({ net_id: netId });
    if (state) q.set('state', state);
    return this.request('GET', `/api/series?${q}`);
  }

  stopSeries(seriesId, reason = '') {
    return this.request('POST', `/api/series/${encodeURIComponent(seriesId)}/stop`, { json: { reason } });
  }

  learningCurve(netId, task) {
    return this.request('GET', `/api/nets/${encodeURIComponent(netId)}/learning/curve?task=${encodeURIComponent(task)}`);
  }

  learning(netId) {
    return this.request('GET', `/api/nets/${encodeURIComponent(netId)}/learning`);
  }

  getRun(runId) {
    return this.request('GET', `/api/runs/${encodeURIComponent(runId)}`);
  }

  records(runId, after) {
    return this.request('GET', `/api/runs/${encodeURIComponent(runId)}/records?after=${after}`);
  }

  /** Poll a job until it ends; onProgress(job) on every poll; returns the final job. */
  async waitJob(jobId, { onProgress = () => {}, intervalMs = 250, signal = null } = {}) {
    for (;;) {
      const job = await this.job(jobId);
      onProgress(job);
      if (['done', 'failed', 'cancelled'].includes(job.state)) return job;
      if (signal?.aborted) return job;
      await new Promise((r) => setTimeout(r, intervalMs));
    }
  }
}
