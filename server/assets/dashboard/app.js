// Pointfoot dashboard: live status over server-sent events, controls over the
// HTTP API, plots on canvases (uPlot for the time series). No build step, no
// framework; every URL is relative to the page, on the page's own origin.
'use strict';
(() => {
  const $ = (id) => document.getElementById(id);

  // ---- the API -------------------------------------------------------------

  // The page is served at `/` (or `/dashboard/index.html`); the API sits beside it.
  const BASE = (() => {
    let p = location.pathname;
    p = p.slice(0, p.lastIndexOf('/') + 1);
    if (p.endsWith('/dashboard/')) p = p.slice(0, -'dashboard/'.length);
    return p;
  })();
  // A server with several robots: `?robot=NAME` picks one; the API paths
  // `api/v1/X` then go to `api/v1/robots/NAME/X` (the server-wide ones stay).
  const ROBOT = new URLSearchParams(location.search).get('robot') || '';
  const url = (path) => {
    if (ROBOT && path.startsWith('api/v1/') && !path.startsWith('api/v1/robots')) {
      return BASE + 'api/v1/robots/' + encodeURIComponent(ROBOT) + '/' + path.slice('api/v1/'.length);
    }
    return BASE + path;
  };

  const TOKEN_KEY = 'pointfoot.token';
  const store = {
    get(k) { try { return localStorage.getItem(k) || ''; } catch (_) { return ''; } },
    set(k, v) { try { localStorage.setItem(k, v); } catch (_) { /* private mode */ } },
  };

  /** One request; never throws: {ok, status, data}. Error bodies are {error, detail, field}. */
  async function api(method, path, body) {
    const headers = {};
    const token = $('token').value.trim();
    // Reads too: a server with an observer's read token wants one on every request.
    if (token) headers.Authorization = 'Bearer ' + token;
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    const ctrl = new AbortController();
    const timer = setTimeout(() => ctrl.abort(), 10000);
    try {
      const r = await fetch(url(path), {
        method, headers, signal: ctrl.signal, cache: 'no-store',
        body: body === undefined ? undefined : JSON.stringify(body),
      });
      const text = await r.text();
      let data = null;
      try { data = text ? JSON.parse(text) : null; } catch (_) { data = { error: 'bad_response', detail: text }; }
      return { ok: r.ok, status: r.status, data };
    } catch (e) {
      const detail = e.name === 'AbortError' ? 'no answer within 10 s' : 'the server cannot be reached';
      return { ok: false, status: 0, data: { error: 'network', detail } };
    } finally {
      clearTimeout(timer);
    }
  }

  function errorText(r) {
    const d = r.data || {};
    let t = (d.error ? d.error + ': ' : '') + (d.detail || ('HTTP ' + r.status));
    if (r.status === 401) t += ' (set the API token below)';
    if (r.status === 403) t += ' (this is the read token: set the API token below)';
    return t;
  }

  /** Runs a request, writing its error (or nothing) into the element `errId`. */
  async function act(errId, method, path, body) {
    const el = $(errId);
    el.textContent = '';
    const r = await api(method, path, body);
    if (!r.ok) el.textContent = errorText(r) + (r.data && r.data.field ? ` [${r.data.field}]` : '');
    return r;
  }

  // ---- bounded history -----------------------------------------------------

  class Ring {
    constructor(n) { this.n = n; this.a = new Float64Array(n); this.len = 0; this.head = 0; }
    push(v) {
      this.a[this.head] = v;
      this.head = (this.head + 1) % this.n;
      if (this.len < this.n) this.len++;
    }
    get(i) { return this.a[(this.head - this.len + i + this.n) % this.n]; }
    last() { return this.len ? this.get(this.len - 1) : NaN; }
    clear() { this.len = 0; this.head = 0; }
  }

  const RATE_HZ = 30;
  const HISTORY_S = 10; // what the time plots show
  const PORTRAIT_S = 2.5; // the last few steps in the phase portraits
  const CAP = 2 * RATE_HZ * HISTORY_S;
  const KEYS = ['t', 'x', 'xd', 'y', 'yd', 'z', 'zt', 'side', 'p50', 'p99', 'jit', 'plan'];
  const hist = Object.fromEntries(KEYS.map((k) => [k, new Ring(CAP)]));
  const path = { x: new Ring(3000), y: new Ring(3000) }; // the CoM path of the top view

  function clearHistory() {
    KEYS.forEach((k) => hist[k].clear());
    path.x.clear(); path.y.clear();
  }

  // ---- live status ---------------------------------------------------------

  let latest = null;
  let connected = false;
  let everConnected = false;
  let lastEventAt = 0;
  let dirty = true;
  let es = null;
  let retryTimer = null;

  function openStream() {
    if (es) es.close();
    // An EventSource cannot send headers: the token goes in the query.
    const token = $('token').value.trim();
    const auth = token ? `&access_token=${encodeURIComponent(token)}` : '';
    es = new EventSource(url(`api/v1/telemetry?rate_hz=${RATE_HZ}${auth}`));
    es.addEventListener('status', (ev) => {
      let s;
      try { s = JSON.parse(ev.data); } catch (_) { return; }
      onStatus(s);
    });
    es.onerror = () => {
      setDisconnected();
      // The browser retries a dropped stream by itself, but gives up on an
      // HTTP error answer: then open a new one, every 2 s at most.
      if (es.readyState === EventSource.CLOSED && !retryTimer) {
        retryTimer = setTimeout(() => { retryTimer = null; openStream(); }, 2000);
      }
    };
  }

  function setDisconnected() {
    connected = false;
    $('banner-disconnected').hidden = false;
    $('conn').textContent = 'disconnected';
    $('conn').className = 'bad';
  }

  // A stream that stays silent (a hung server) is as good as gone.
  setInterval(() => {
    if (connected && performance.now() - lastEventAt > 3000) {
      setDisconnected();
      openStream();
    }
  }, 1000);

  function onStatus(s) {
    lastEventAt = performance.now();
    if (!connected) {
      connected = true;
      $('banner-disconnected').hidden = true;
      $('conn').textContent = 'live';
      $('conn').className = 'ok';
      // A new server (or the first answer of one that was down when the page loaded).
      if (everConnected || !$('plugins').querySelector('form')) onReconnect();
      everConnected = true;
    }
    const r = s.robot || {};
    // A restarted server starts its clocks again: start the plots again too.
    if (latest && (s.uptime_s < latest.uptime_s - 0.5 || (r.time || 0) < (latest.robot.time || 0) - 0.5)) {
      clearHistory();
    }
    latest = s;
    const com = r.com || [NaN, NaN, NaN];
    const v = r.com_velocity || [NaN, NaN, NaN];
    const ticks = s.ticks || {};
    const plan = s.last_plan || {};
    const row = {
      t: r.time, x: com[0], xd: v[0], y: com[1], yd: v[1], z: com[2],
      zt: num(r.com_height_target), side: s.stance === 'left' ? 1 : 0,
      p50: num(ticks.compute_p50_us), p99: num(ticks.compute_p99_us), jit: num(ticks.jitter_p99_us),
      plan: num(plan.elapsed_us),
    };
    KEYS.forEach((k) => hist[k].push(row[k]));
    const px = path.x.last(), py = path.y.last();
    if (!(Math.hypot(com[0] - px, com[1] - py) < 0.01)) { path.x.push(com[0]); path.y.push(com[1]); }
    updateBanners(s);
    syncSlots(s.plugins);
    dirty = true;
  }

  // A swap by another client: reload that slot's form (not while it is being edited).
  const reloading = new Set();
  function syncSlots(plugins) {
    for (const p of plugins || []) {
      const [slot, kind] = String(p.kind).split(':');
      const legend = $(`plugin-${slot}-active`);
      if (!legend || reloading.has(slot) || legend.textContent === `${slot}: ${kind}`) continue;
      if ($('plugin-' + slot).contains(document.activeElement) && document.activeElement !== document.body) continue;
      reloading.add(slot);
      reloadSlot(slot).finally(() => setTimeout(() => reloading.delete(slot), 1000));
    }
  }

  function num(v) { return typeof v === 'number' && Number.isFinite(v) ? v : NaN; }
  function fmt(v, d = 3) { return typeof v === 'number' && Number.isFinite(v) ? v.toFixed(d) : '–'; }
  function setText(id, t) { const e = $(id); if (e.textContent !== t) e.textContent = t; }

  function updateText(s) {
    const r = s.robot || {};
    const com = r.com || [], v = r.com_velocity || [], ticks = s.ticks || {}, plan = s.last_plan;
    setText('robot-name', r.name || '');
    setText('mode', s.mode + (s.safe_reason ? ` (${s.safe_reason})` : ''));
    $('mode').className = s.mode === 'active' ? 'ok' : s.mode === 'safe' ? 'bad' : '';
    setText('phase', s.phase);
    setText('stance', s.stance);
    setText('steps', String(s.steps));
    setText('tick', String(ticks.ticks));
    setText('robot-time', fmt(r.time, 2) + ' s');
    setText('active-plugins', (s.plugins || []).map((p) => p.kind).join('  '));
    setText('com-x', fmt(com[0])); setText('com-y', fmt(com[1])); setText('com-z', fmt(com[2]));
    setText('com-vx', fmt(v[0])); setText('com-vy', fmt(v[1]));
    setText('com-height-target', fmt(r.com_height_target));
    setText('tick-p50', fmt(ticks.compute_p50_us, 1)); setText('tick-p99', fmt(ticks.compute_p99_us, 1));
    setText('tick-max', fmt(ticks.compute_max_us, 1));
    setText('jitter-p99', fmt(ticks.jitter_p99_us, 1)); setText('jitter-max', fmt(ticks.jitter_max_us, 1));
    setText('deadline-misses', String(ticks.deadline_misses ?? '–'));
    setText('planner-us', plan ? fmt(plan.elapsed_us, 0) : '–');
    setText('plan-source', plan ? `${plan.planner || ''} ${plan.source || ''}${plan.reason ? ': ' + plan.reason : ''}` : '–');
    setText('planner-fallbacks', String(s.planner_fallbacks ?? '–'));
    setText('controller-fallbacks', String(s.controller_fallbacks ?? '–'));

    setText('goal-point', goalText(s.goal));
  }

  /** The banners, on every event (they change rarely; the numbers are redrawn less often). */
  function updateBanners(s) {
    const show = (id, on) => { if ($(id).hidden === on) $(id).hidden = !on; };
    show('banner-estop', !!s.estop);
    document.body.classList.toggle('estop', !!s.estop);
    show('banner-safe', s.mode === 'safe');
    setText('banner-safe', 'SAFE MODE' + (s.safe_reason ? `: ${s.safe_reason}` : ''));
    show('banner-fall', s.phase === 'fallen' || s.phase === 'catching');
    if (s.fall) setText('banner-fall', `FALLEN: ${s.fall.reason} at t = ${fmt(s.fall.time, 2)} s (hold to catch it)`);
  }

  function goalText(g) {
    if (!g) return 'none';
    if (g.waypoints) return `${g.waypoints.length} waypoints`;
    let t = g.point ? `(${fmt(g.point[0], 2)}, ${fmt(g.point[1], 2)}) m` : '';
    if (g.velocity) t += ` moving (${fmt(g.velocity[0], 2)}, ${fmt(g.velocity[1], 2)}) m/s`;
    return t;
  }

  function onReconnect() {
    loadPlugins();
    terrain.key = null; terrain.supported = null;
  }

  // ---- controls ------------------------------------------------------------

  ['start', 'stop', 'hold'].forEach((m) => {
    $('btn-' + m).addEventListener('click', () => act('mode-error', 'PUT', 'api/v1/mode', { mode: m }));
  });
  const estop = (engaged) => act('mode-error', 'PUT', 'api/v1/estop', { engaged });
  $('btn-estop').addEventListener('click', () => estop(true));
  $('btn-estop-release').addEventListener('click', () => estop(false));
  document.addEventListener('keydown', (e) => { if (e.key === 'Escape') estop(true); });

  document.querySelectorAll('.push-pad button').forEach((b) => {
    b.addEventListener('click', () => {
      const [dx, dy] = b.dataset.dir.split(',').map(Number);
      const f = Number($('push-force').value);
      const duration = Number($('push-duration').value);
      act('push-error', 'POST', 'api/v1/push', { force: [dx * f, dy * f, 0], duration });
    });
  });

  $('btn-goal-clear').addEventListener('click', () => act('goal-error', 'DELETE', 'api/v1/goal'));

  $('token').value = store.get(TOKEN_KEY);
  $('token').addEventListener('input', () => store.set(TOKEN_KEY, $('token').value.trim()));

  // ---- plugin forms from the JSON schemas -----------------------------------

  async function loadPlugins() {
    const r = await api('GET', 'api/v1/plugins');
    const host = $('plugins');
    if (!r.ok) {
      if (!host.children.length) host.textContent = 'plugins: ' + errorText(r);
      return;
    }
    host.textContent = '';
    r.data.forEach((view) => host.appendChild(slotForm(view)));
  }

  async function reloadSlot(slot) {
    const r = await api('GET', 'api/v1/plugins/' + slot);
    if (!r.ok) return;
    const old = $('plugin-' + slot);
    const result = $(`plugin-${slot}-result`).textContent;
    const open = $(`plugin-${slot}-details`).open;
    const fresh = slotForm(r.data);
    old.replaceWith(fresh);
    $(`plugin-${slot}-result`).textContent = result;
    $(`plugin-${slot}-details`).open = open;
  }

  function el(tag, attrs = {}, ...kids) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (k === 'text') e.textContent = v;
      else if (v !== undefined && v !== null) e.setAttribute(k, v);
    }
    kids.forEach((k) => e.appendChild(k));
    return e;
  }

  function slotForm(view) {
    const slot = view.slot;
    const form = el('form', { id: 'plugin-' + slot, novalidate: '' });
    const fs = el('fieldset', { class: 'slot' });
    fs.appendChild(el('legend', { text: `${slot}: ${view.active.kind}`, id: `plugin-${slot}-active` }));
    const select = el('select', { id: `plugin-${slot}-kind`, name: 'kind' });
    view.available.forEach((p) => {
      const o = el('option', { value: p.name, text: p.name });
      if (p.name === view.active.kind) o.selected = true;
      select.appendChild(o);
    });
    const summary = el('div', { class: 'summary' });
    const params = el('div', { id: `plugin-${slot}-params` });
    const details = el('details', { id: `plugin-${slot}-details` }, el('summary', { text: 'parameters' }), params);
    const apply = el('button', { type: 'submit', id: `plugin-${slot}-apply`, text: 'apply' });
    const error = el('div', { id: `plugin-${slot}-error`, class: 'error', role: 'alert' });
    const result = el('div', { id: `plugin-${slot}-result`, class: 'result' });
    fs.append(el('div', { class: 'row' }, select, apply), summary, details, error, result);
    form.appendChild(fs);

    let fields = [];
    const build = () => {
      const info = view.available.find((p) => p.name === select.value);
      const isActive = select.value === view.active.kind;
      summary.textContent = info ? info.summary : '';
      params.textContent = '';
      details.firstChild.textContent = `parameters (${Object.keys((info && info.params && info.params.properties) || {}).length})`;
      fields = [];
      const props = (info && info.params && info.params.properties) || {};
      for (const [name, schema] of Object.entries(props)) {
        const initial = isActive && view.active.params && name in view.active.params
          ? view.active.params[name] : schema.default;
        const f = paramField(slot, name, schema, initial, isActive);
        fields.push(f);
        params.appendChild(f.row);
      }
    };
    select.addEventListener('change', () => { error.textContent = ''; result.textContent = ''; build(); details.open = true; });
    build();

    form.addEventListener('submit', async (e) => {
      e.preventDefault();
      error.textContent = ''; result.textContent = '';
      fields.forEach((f) => f.setError(''));
      const body = { kind: select.value, params: {} };
      for (const f of fields) {
        const v = f.read();
        if (v !== undefined) body.params[f.name] = v;
      }
      apply.disabled = true;
      const r = await api('PUT', 'api/v1/plugins/' + slot, body);
      apply.disabled = false;
      if (r.ok) {
        result.textContent = `applied: ${r.data.active.kind}`;
        reloadSlot(slot);
        if (slot === 'surface') terrain.key = null;
        return;
      }
      const d = r.data || {};
      const field = typeof d.field === 'string' ? d.field : '';
      const name = field.startsWith('params.') ? field.slice(7).replace(/[[.].*$/, '') : '';
      const target = fields.find((f) => f.name === name);
      if (target) { target.setError(errorText(r)); details.open = true; }
      else error.textContent = errorText(r) + (field ? ` [${field}]` : '');
    });
    return form;
  }

  /** One parameter's input(s), from its JSON-schema property. */
  function paramField(slot, name, schema, initial, sendAlways) {
    const id = `plugin-${slot}-${name}`;
    const row = el('label', { class: 'param', id: id + '-row' });
    row.appendChild(el('span', { class: 'name', text: name }));
    const type = schema.type;
    let read;
    let dirty = sendAlways;
    const mark = () => { dirty = true; };
    const numberInput = (sid, v, integer) => {
      const i = el('input', { type: 'number', id: sid, step: integer ? '1' : 'any' });
      if (typeof v === 'number') i.value = String(v);
      i.addEventListener('input', mark);
      return i;
    };
    const parseNum = (i) => (i.value.trim() === '' ? undefined : Number(i.value));
    if (type === 'number' || type === 'integer') {
      const i = numberInput(id, initial, type === 'integer');
      row.appendChild(i);
      read = () => parseNum(i);
    } else if (type === 'boolean') {
      const i = el('input', { type: 'checkbox', id });
      i.checked = !!initial;
      i.addEventListener('change', mark);
      row.appendChild(i);
      read = () => i.checked;
    } else if (type === 'string') {
      const i = el('input', { type: 'text', id });
      i.value = initial == null ? '' : String(initial);
      i.addEventListener('input', mark);
      row.appendChild(i);
      read = () => i.value;
    } else if (type === 'array' && schema.minItems === 2 && schema.maxItems === 2
      && schema.items && (schema.items.type === 'number' || schema.items.type === 'integer')) {
      const pair = Array.isArray(initial) ? initial : [];
      const integer = schema.items.type === 'integer';
      const a = numberInput(id + '-0', pair[0], integer), b = numberInput(id + '-1', pair[1], integer);
      row.appendChild(el('span', {}, a, b));
      read = () => {
        const x = parseNum(a), y = parseNum(b);
        return x === undefined && y === undefined ? undefined : [x ?? null, y ?? null];
      };
    } else {
      // Matrices and anything else: JSON text.
      const i = el('textarea', { id, rows: '2' });
      i.value = initial === undefined ? '' : JSON.stringify(initial);
      i.addEventListener('input', mark);
      row.appendChild(i);
      read = () => {
        if (i.value.trim() === '') return undefined;
        try { return JSON.parse(i.value); } catch (_) { return i.value; }
      };
    }
    const range = rangeText(type === 'array' ? schema.items || {} : schema);
    row.appendChild(el('span', { class: 'desc', text: (schema.description || '') + range }));
    const err = el('span', { class: 'error', id: id + '-error', role: 'alert' });
    row.appendChild(err);
    return {
      name, row,
      read: () => (dirty ? read() : undefined),
      setError: (t) => { err.textContent = t; row.classList.toggle('invalid', !!t); },
    };
  }

  function rangeText(s) {
    const lo = s.exclusiveMinimum !== undefined ? `(${s.exclusiveMinimum}` : s.minimum !== undefined ? `[${s.minimum}` : null;
    const hi = s.maximum !== undefined ? `${s.maximum}]` : null;
    if (lo && hi) return ` ${lo}, ${hi}`;
    if (lo) return ` ${lo}, ∞)`;
    if (hi) return ` (−∞, ${hi}`;
    return '';
  }

  // ---- terrain height map ----------------------------------------------------

  const terrain = { key: null, supported: null, inflight: false, data: null, image: null, lastFetch: 0 };

  async function fetchTerrain(f) {
    // The whole plot area, on a 0.1 m raster so that a view keeps its map.
    const b = [Math.floor(f.x0 * 10) / 10, Math.ceil(f.x1 * 10) / 10, Math.floor(f.y0 * 10) / 10, Math.ceil(f.y1 * 10) / 10];
    const key = b.map((v) => v.toFixed(1)).join(',');
    const now = performance.now();
    if (terrain.supported === false || terrain.inflight || terrain.key === key || now - terrain.lastFetch < 1000) return;
    terrain.inflight = true; terrain.lastFetch = now;
    if (b[1] - b[0] > 100 || b[3] - b[2] > 100) return; // the server's largest map
    const q = `x0=${b[0].toFixed(1)}&x1=${b[1].toFixed(1)}&y0=${b[2].toFixed(1)}&y1=${b[3].toFixed(1)}&n=120`;
    const r = await api('GET', 'api/v1/terrain?' + q);
    terrain.inflight = false;
    if (r.status === 404 || r.status === 405) { terrain.supported = false; return; }
    if (!r.ok || !r.data) return;
    terrain.supported = true;
    terrain.key = key;
    setTerrain(r.data);
    dirty = true;
  }

  function setTerrain(d) {
    const nx = d.nx, ny = d.ny;
    let hs = d.heights || [];
    if (Array.isArray(hs[0])) hs = hs.flat();
    if (!(nx > 0 && ny > 0) || hs.length < nx * ny) return;
    let lo = Infinity, hi = -Infinity;
    for (const v of hs) { if (v < lo) lo = v; if (v > hi) hi = v; }
    const c = document.createElement('canvas');
    c.width = nx; c.height = ny;
    const g = c.getContext('2d');
    const img = g.createImageData(nx, ny);
    const flat = hi - lo < 1e-4;
    for (let j = 0; j < ny; j++) {
      for (let i = 0; i < nx; i++) {
        const t = flat ? 0 : (hs[j * nx + i] - lo) / (hi - lo);
        const [rr, gg, bb] = ramp(t);
        const k = ((ny - 1 - j) * nx + i) * 4; // row 0 is y0, at the bottom
        img.data[k] = rr; img.data[k + 1] = gg; img.data[k + 2] = bb; img.data[k + 3] = 255;
      }
    }
    g.putImageData(img, 0, 0);
    terrain.data = { x0: d.x0, x1: d.x1, y0: d.y0, y1: d.y1, nx, ny, hs, lo, hi };
    terrain.image = c;
    setText('terrain-range', flat ? `flat ground at ${fmt(lo, 3)} m` : `ground ${fmt(lo, 3)} m (pale) … ${fmt(hi, 3)} m (sand)`);
  }

  function ramp(t) { // pale blue-grey (low) to sand (high)
    const a = [232, 237, 242], b = [201, 160, 98];
    return a.map((v, i) => Math.round(v + (b[i] - v) * t));
  }

  /** The ground height at (x, y) from the fetched map (nearest node), or NaN. */
  function groundAt(x, y) {
    const d = terrain.data;
    if (!d || x < d.x0 || x > d.x1 || y < d.y0 || y > d.y1) return NaN;
    const i = Math.round(((x - d.x0) / (d.x1 - d.x0)) * (d.nx - 1));
    const j = Math.round(((y - d.y0) / (d.y1 - d.y0)) * (d.ny - 1));
    return d.hs[j * d.nx + i];
  }

  // ---- drawing helpers -------------------------------------------------------

  const COLORS = { right: '#d0452f', left: '#2a78c8', ink: '#1d2329', dim: '#8a939c', grid: '#e6e9ed', goal: '#1f8a3a', pred: '#7a3fc0' };

  function setupCanvas(c) {
    const dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    const ctx = c.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    return { ctx, w, h };
  }

  /** A linear map of [x0,x1]×[y0,y1] into the canvas (y up); `equal`: one scale for both. */
  function frame(w, h, xr, yr, equal) {
    const pad = { l: 46, r: 10, t: 8, b: 30 };
    const pw = Math.max(10, w - pad.l - pad.r), ph = Math.max(10, h - pad.t - pad.b);
    let [x0, x1] = xr, [y0, y1] = yr;
    if (equal) {
      const s = Math.min(pw / (x1 - x0), ph / (y1 - y0));
      const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
      x0 = cx - pw / s / 2; x1 = cx + pw / s / 2; y0 = cy - ph / s / 2; y1 = cy + ph / s / 2;
    }
    const sx = pw / (x1 - x0), sy = ph / (y1 - y0);
    return {
      x0, x1, y0, y1, sx, sy, pad, pw, ph,
      X: (x) => pad.l + (x - x0) * sx,
      Y: (y) => pad.t + (y1 - y) * sy,
      invX: (px) => x0 + (px - pad.l) / sx,
      invY: (py) => y1 - (py - pad.t) / sy,
    };
  }

  function niceStep(span, n) {
    const raw = span / n, p = 10 ** Math.floor(Math.log10(raw)), m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }

  function axes(ctx, f, xlabel, ylabel, grid = true) {
    ctx.save();
    ctx.font = '11px system-ui, sans-serif';
    ctx.fillStyle = COLORS.dim; ctx.strokeStyle = COLORS.grid; ctx.lineWidth = 1;
    const ticks = (lo, hi, n) => {
      const s = niceStep(hi - lo, n), d = Math.max(0, -Math.floor(Math.log10(s) + 1e-9));
      const out = [];
      for (let v = Math.ceil(lo / s) * s; v <= hi + 1e-12; v += s) out.push([v, (Math.abs(v) < s / 1e6 ? 0 : v).toFixed(d)]);
      return out;
    };
    ctx.textAlign = 'center'; ctx.textBaseline = 'top';
    for (const [v, t] of ticks(f.x0, f.x1, Math.max(2, f.pw / 70))) {
      const x = f.X(v);
      if (grid) { ctx.beginPath(); ctx.moveTo(x, f.pad.t); ctx.lineTo(x, f.pad.t + f.ph); ctx.stroke(); }
      ctx.fillText(t, x, f.pad.t + f.ph + 3);
    }
    ctx.textAlign = 'right'; ctx.textBaseline = 'middle';
    for (const [v, t] of ticks(f.y0, f.y1, Math.max(2, f.ph / 45))) {
      const y = f.Y(v);
      if (grid) { ctx.beginPath(); ctx.moveTo(f.pad.l, y); ctx.lineTo(f.pad.l + f.pw, y); ctx.stroke(); }
      ctx.fillText(t, f.pad.l - 4, y);
    }
    ctx.strokeStyle = '#b8c0c8';
    ctx.strokeRect(f.pad.l, f.pad.t, f.pw, f.ph);
    ctx.fillStyle = COLORS.ink;
    ctx.textAlign = 'right'; ctx.textBaseline = 'bottom';
    ctx.fillText(xlabel, f.pad.l + f.pw, f.pad.t + f.ph + 28);
    ctx.save(); ctx.translate(11, f.pad.t); ctx.rotate(-Math.PI / 2);
    ctx.textAlign = 'right'; ctx.textBaseline = 'middle'; ctx.fillText(ylabel, 0, 0);
    ctx.restore();
    ctx.restore();
  }

  function clip(ctx, f) { ctx.save(); ctx.beginPath(); ctx.rect(f.pad.l, f.pad.t, f.pw, f.ph); ctx.clip(); }

  function dot(ctx, x, y, r, fill, stroke) {
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.stroke(); }
  }

  function cross(ctx, x, y, r, color, width = 2.5) {
    ctx.save(); ctx.strokeStyle = color; ctx.lineWidth = width;
    ctx.beginPath(); ctx.moveTo(x - r, y - r); ctx.lineTo(x + r, y + r); ctx.moveTo(x + r, y - r); ctx.lineTo(x - r, y + r); ctx.stroke();
    ctx.restore();
  }

  function arrow(ctx, x0, y0, x1, y1, color) {
    const a = Math.atan2(y1 - y0, x1 - x0), L = Math.hypot(x1 - x0, y1 - y0);
    if (!(L > 2)) return;
    ctx.save(); ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - 7 * Math.cos(a - 0.4), y1 - 7 * Math.sin(a - 0.4));
    ctx.lineTo(x1 - 7 * Math.cos(a + 0.4), y1 - 7 * Math.sin(a + 0.4)); ctx.fill();
    ctx.restore();
  }

  /** Keeps a range while the data fit in it and fill a fair share of it; else a fresh one. */
  function sticky(prev, lo, hi, minSpan) {
    if (!Number.isFinite(lo) || !Number.isFinite(hi)) return prev || [-minSpan / 2, minSpan / 2];
    const span = Math.max(hi - lo, minSpan), mid = (lo + hi) / 2;
    if (prev && lo >= prev[0] && hi <= prev[1] && prev[1] - prev[0] < 2.2 * span * 1.25) return prev;
    return [mid - span * 0.65, mid + span * 0.65];
  }

  function bounds(values) {
    let lo = Infinity, hi = -Infinity;
    for (const v of values) if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
    return [lo, hi];
  }

  // ---- phase portraits ---------------------------------------------------------

  const portraitRanges = { x: {}, y: {} };

  function drawPortrait(axis) {
    const c = $('portrait-' + axis);
    const { ctx, w, h } = setupCanvas(c);
    const P = hist[axis], V = hist[axis + 'd'], T = hist.t, S = hist.side;
    const tNow = T.last();
    let i0 = T.len;
    while (i0 > 0 && T.get(i0 - 1) >= tNow - PORTRAIT_S) i0--;
    const ps = [], vs = [];
    for (let i = i0; i < T.len; i++) { ps.push(P.get(i)); vs.push(V.get(i)); }
    const plan = latest && latest.last_plan;
    const pred = plan && plan.predicted && Array.isArray(plan.predicted[axis]) ? plan.predicted[axis] : [];
    const sw = plan && Array.isArray(plan.switch_state) && plan.switch_state.length >= 4
      ? (axis === 'x' ? [plan.switch_state[0], plan.switch_state[1]] : [plan.switch_state[2], plan.switch_state[3]]) : null;
    const allP = ps.concat(pred.map((q) => q[0])), allV = vs.concat(pred.map((q) => q[1]), [0]);
    if (sw) { allP.push(sw[0]); allV.push(sw[1]); }
    const R = portraitRanges[axis];
    R.p = sticky(R.p, ...bounds(allP), 0.1);
    R.v = sticky(R.v, ...bounds(allV), 0.2);
    const f = frame(w, h, R.p, R.v, false);
    axes(ctx, f, `${axis} (m)`, `${axis === 'x' ? 'ẋ' : 'ẏ'} (m/s)`);
    clip(ctx, f);
    ctx.strokeStyle = '#9aa3ab'; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(f.pad.l, f.Y(0)); ctx.lineTo(f.pad.l + f.pw, f.Y(0)); ctx.stroke();
    // The measured path, coloured by stance foot, older parts fainter.
    ctx.lineWidth = 1.6;
    for (let k = 1; k < ps.length; k++) {
      const age = (tNow - T.get(i0 + k)) / PORTRAIT_S;
      ctx.globalAlpha = Math.max(0.15, 1 - age);
      ctx.strokeStyle = S.get(i0 + k) ? COLORS.left : COLORS.right;
      ctx.beginPath(); ctx.moveTo(f.X(ps[k - 1]), f.Y(vs[k - 1])); ctx.lineTo(f.X(ps[k]), f.Y(vs[k])); ctx.stroke();
    }
    ctx.globalAlpha = 1;
    // The planner's prediction after the switch, and the reversal on it.
    if (pred.length > 1) {
      ctx.setLineDash([5, 4]); ctx.strokeStyle = COLORS.pred; ctx.lineWidth = 1.6;
      ctx.beginPath();
      pred.forEach((q, k) => (k ? ctx.lineTo(f.X(q[0]), f.Y(q[1])) : ctx.moveTo(f.X(q[0]), f.Y(q[1]))));
      ctx.stroke(); ctx.setLineDash([]);
      for (let k = 1; k < pred.length; k++) {
        const [pa, va] = pred[k - 1], [pb, vb] = pred[k];
        if ((va > 0 && vb <= 0) || (va < 0 && vb >= 0)) {
          const s = va / (va - vb), pr = pa + s * (pb - pa);
          dot(ctx, f.X(pr), f.Y(0), 5, null, COLORS.pred);
          ctx.fillStyle = COLORS.pred; ctx.font = '11px system-ui, sans-serif';
          const tr = plan.t_reversal ? plan.t_reversal[axis === 'x' ? 0 : 1] : null;
          const left = f.X(pr) > f.pad.l + f.pw * 0.6;
          ctx.textAlign = left ? 'right' : 'left';
          ctx.fillText('reversal' + (typeof tr === 'number' ? ` t′=${tr.toFixed(2)} s` : ''), f.X(pr) + (left ? -7 : 7), f.Y(0) - 8);
          break;
        }
      }
    }
    if (sw) {
      const x = f.X(sw[0]), y = f.Y(sw[1]);
      ctx.fillStyle = COLORS.pred;
      ctx.beginPath(); ctx.moveTo(x, y - 6); ctx.lineTo(x + 6, y); ctx.lineTo(x, y + 6); ctx.lineTo(x - 6, y); ctx.fill();
    }
    if (ps.length) dot(ctx, f.X(ps[ps.length - 1]), f.Y(vs[vs.length - 1]), 4, COLORS.ink);
    ctx.restore();
  }

  // ---- top view ------------------------------------------------------------------

  const topView = { cx: 0, cy: 0, span: 0, frame: null };

  function fitTop(points) {
    const [xl, xh] = bounds(points.map((p) => p[0])), [yl, yh] = bounds(points.map((p) => p[1]));
    if (!Number.isFinite(xl)) return;
    const need = Math.max(xh - xl, yh - yl) + 0.6;
    const v = topView, half = v.span / 2 * 0.85;
    const inside = xl >= v.cx - half && xh <= v.cx + half && yl >= v.cy - half && yh <= v.cy + half;
    if (v.span > 0 && inside && need > v.span / 2.5) return;
    v.span = Math.max(2, Math.ceil(need * 1.3 / 0.5) * 0.5);
    v.cx = Math.round((xl + xh) / 2 / 0.1) * 0.1;
    v.cy = Math.round((yl + yh) / 2 / 0.1) * 0.1;
  }

  function drawTop() {
    const c = $('topview');
    const { ctx, w, h } = setupCanvas(c);
    const s = latest;
    const r = (s && s.robot) || {};
    const pts = [];
    if (r.com) pts.push(r.com);
    (r.feet || []).forEach((p) => pts.push(p));
    ((s && s.footsteps) || []).slice(-8).forEach((fs) => { pts.push(fs.target); pts.push(fs.position); });
    if (s && s.goal && s.goal.point) pts.push(s.goal.point);
    if (s && s.landing_target) pts.push(s.landing_target);
    fitTop(pts.length ? pts : [[0, 0]]);
    const v = topView;
    const f = frame(w, h, [v.cx - v.span / 2, v.cx + v.span / 2], [v.cy - v.span / 2, v.cy + v.span / 2], true);
    topView.frame = f;
    fetchTerrain(f);
    clip(ctx, f);
    if (terrain.image) {
      const d = terrain.data;
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(terrain.image, f.X(d.x0), f.Y(d.y1), (d.x1 - d.x0) * f.sx, (d.y1 - d.y0) * f.sy);
    }
    ctx.restore();
    axes(ctx, f, 'x (m)', 'y (m)');
    if (!s) return;
    clip(ctx, f);
    // CoM path
    ctx.strokeStyle = '#5d6670'; ctx.lineWidth = 1.2; ctx.beginPath();
    for (let i = 0; i < path.x.len; i++) {
      const X = f.X(path.x.get(i)), Y = f.Y(path.y.get(i));
      if (i) ctx.lineTo(X, Y); else ctx.moveTo(X, Y);
    }
    ctx.stroke();
    // Footsteps: planned (ring) against landed (dot).
    const steps = s.footsteps || [];
    steps.forEach((fs, k) => {
      const col = fs.side === 'left' ? COLORS.left : COLORS.right;
      ctx.globalAlpha = 0.35 + 0.65 * (k + 1) / steps.length;
      ctx.lineWidth = 1; ctx.strokeStyle = col;
      ctx.beginPath(); ctx.moveTo(f.X(fs.target[0]), f.Y(fs.target[1])); ctx.lineTo(f.X(fs.position[0]), f.Y(fs.position[1])); ctx.stroke();
      ctx.lineWidth = 1.5;
      dot(ctx, f.X(fs.target[0]), f.Y(fs.target[1]), 5.5, null, col);
      dot(ctx, f.X(fs.position[0]), f.Y(fs.position[1]), 3.5, fs.contact ? col : '#fff', col);
    });
    ctx.globalAlpha = 1;
    if (s.landing_target) {
      ctx.setLineDash([3, 3]); ctx.lineWidth = 1.5;
      dot(ctx, f.X(s.landing_target[0]), f.Y(s.landing_target[1]), 7, null, COLORS.ink);
      ctx.setLineDash([]);
    }
    // Feet now: squares, filled when in contact.
    (r.feet || []).forEach((p, i) => {
      const col = i === 0 ? COLORS.right : COLORS.left;
      ctx.lineWidth = 1.5; ctx.strokeStyle = col; ctx.fillStyle = col;
      const X = f.X(p[0]) - 4, Y = f.Y(p[1]) - 4;
      if (r.contact && r.contact[i]) ctx.fillRect(X, Y, 8, 8); else ctx.strokeRect(X, Y, 8, 8);
    });
    // Goal
    const g = s.goal;
    if (g && g.waypoints) {
      ctx.strokeStyle = COLORS.goal; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]); ctx.beginPath();
      g.waypoints.forEach((wp, k) => (k ? ctx.lineTo(f.X(wp.point[0]), f.Y(wp.point[1])) : ctx.moveTo(f.X(wp.point[0]), f.Y(wp.point[1]))));
      ctx.stroke(); ctx.setLineDash([]);
      const e = g.waypoints[g.waypoints.length - 1].point;
      cross(ctx, f.X(e[0]), f.Y(e[1]), 6, COLORS.goal);
    } else if (g && g.point) {
      cross(ctx, f.X(g.point[0]), f.Y(g.point[1]), 7, COLORS.goal);
      if (g.velocity) arrow(ctx, f.X(g.point[0]), f.Y(g.point[1]), f.X(g.point[0] + g.velocity[0] * 2), f.Y(g.point[1] + g.velocity[1] * 2), COLORS.goal);
    }
    // CoM and its velocity (where it goes in 0.5 s)
    if (r.com) {
      const vel = r.com_velocity || [0, 0, 0];
      arrow(ctx, f.X(r.com[0]), f.Y(r.com[1]), f.X(r.com[0] + vel[0] * 0.5), f.Y(r.com[1] + vel[1] * 0.5), COLORS.ink);
      ctx.lineWidth = 1.5;
      dot(ctx, f.X(r.com[0]), f.Y(r.com[1]), 6, '#fff', COLORS.ink);
      dot(ctx, f.X(r.com[0]), f.Y(r.com[1]), 2.5, COLORS.ink);
    }
    ctx.restore();
  }

  $('topview').addEventListener('click', (e) => {
    const f = topView.frame;
    if (!f) return;
    const rect = e.currentTarget.getBoundingClientRect();
    const px = e.clientX - rect.left, py = e.clientY - rect.top;
    if (px < f.pad.l || px > f.pad.l + f.pw || py < f.pad.t || py > f.pad.t + f.ph) return;
    const x = Math.round(f.invX(px) * 100) / 100, y = Math.round(f.invY(py) * 100) / 100;
    act('goal-error', 'PUT', 'api/v1/goal', { point: [x, y] }).then((r) => {
      if (r.ok) setText('goal-point', goalText(r.data));
    });
  });

  // ---- side and front views --------------------------------------------------------

  const sideCenters = { 0: null, 1: null };

  function drawSide(canvasId, ax) {
    const c = $(canvasId);
    const { ctx, w, h } = setupCanvas(c);
    const s = latest;
    const r = (s && s.robot) || {};
    const com = r.com || [0, 0, 0.85];
    const SPAN = 1.6;
    let cc = sideCenters[ax];
    if (cc === null || Math.abs(com[ax] - cc) > SPAN * 0.25) cc = sideCenters[ax] = Math.round(com[ax] * 10) / 10;
    const zc = 0.65;
    const f = frame(w, h, [cc - SPAN / 2, cc + SPAN / 2], [zc - SPAN / 2, zc + SPAN / 2], true);
    axes(ctx, f, `${ax ? 'y' : 'x'} (m)`, 'z (m)');
    if (!s) return;
    clip(ctx, f);
    // Ground under the robot, along this view's axis.
    const other = 1 - ax;
    ctx.fillStyle = '#e4dccb'; ctx.strokeStyle = '#8a7a5a'; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(f.X(f.x0), f.Y(f.y0));
    const n = 80;
    for (let k = 0; k <= n; k++) {
      const a = f.x0 + (f.x1 - f.x0) * k / n;
      const p = [0, 0]; p[ax] = a; p[other] = com[other];
      let z = groundAt(p[0], p[1]);
      if (!Number.isFinite(z)) z = 0;
      ctx.lineTo(f.X(a), f.Y(z));
    }
    ctx.lineTo(f.X(f.x1), f.Y(f.y0)); ctx.closePath(); ctx.fill();
    // Stick figure: the server's skeleton, else the base and the feet.
    const segs = r.skeleton;
    ctx.lineCap = 'round';
    if (Array.isArray(segs) && segs.length) {
      ctx.strokeStyle = '#39424b'; ctx.lineWidth = 4;
      for (const sg of segs) {
        if (!Array.isArray(sg) || sg.length < 2) continue;
        ctx.beginPath(); ctx.moveTo(f.X(sg[0][ax]), f.Y(sg[0][2])); ctx.lineTo(f.X(sg[1][ax]), f.Y(sg[1][2])); ctx.stroke();
      }
      ctx.fillStyle = '#39424b';
      for (const sg of segs) if (Array.isArray(sg)) sg.forEach((p) => dot(ctx, f.X(p[ax]), f.Y(p[2]), 3, '#39424b'));
    } else if (r.base_position && r.feet) {
      ctx.lineWidth = 3;
      r.feet.forEach((p, i) => {
        ctx.strokeStyle = i === 0 ? COLORS.right : COLORS.left;
        ctx.beginPath(); ctx.moveTo(f.X(r.base_position[ax]), f.Y(r.base_position[2])); ctx.lineTo(f.X(p[ax]), f.Y(p[2])); ctx.stroke();
      });
      dot(ctx, f.X(r.base_position[ax]), f.Y(r.base_position[2]), 5, '#39424b');
    }
    (r.feet || []).forEach((p, i) => {
      const col = i === 0 ? COLORS.right : COLORS.left;
      ctx.lineWidth = 1.5;
      dot(ctx, f.X(p[ax]), f.Y(p[2]), 4, r.contact && r.contact[i] ? col : '#fff', col);
    });
    if (s.landing_target) cross(ctx, f.X(s.landing_target[ax]), f.Y(s.landing_target[2]), 4, COLORS.ink, 1.5);
    // CoM and its height target.
    if (Number.isFinite(r.com_height_target)) {
      ctx.strokeStyle = COLORS.pred; ctx.setLineDash([5, 3]); ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(f.X(com[ax] - 0.2), f.Y(r.com_height_target)); ctx.lineTo(f.X(com[ax] + 0.2), f.Y(r.com_height_target)); ctx.stroke();
      ctx.setLineDash([]);
    }
    ctx.lineWidth = 1.5;
    dot(ctx, f.X(com[ax]), f.Y(com[2]), 6, '#fff', COLORS.ink);
    dot(ctx, f.X(com[ax]), f.Y(com[2]), 2.5, COLORS.ink);
    ctx.restore();
  }

  // ---- time series (uPlot) -------------------------------------------------------------

  const PLOT_H = 110;
  const compact = (v) => (v == null ? '' : Math.abs(v) >= 1000 ? `${+(v / 1000).toPrecision(3)}k` : String(+v.toPrecision(4)));
  function timePlot(hostId, series, opts = {}) {
    const host = $(hostId);
    const u = new uPlot({
      width: Math.max(200, host.clientWidth), height: PLOT_H,
      scales: { x: { time: false }, y: opts.y || {} },
      series: [{ label: 't (s)', value: (_, v) => fmt(v, 2) }].concat(series.map((s) => ({
        label: s.label, stroke: s.color, width: 1.5, points: { show: false }, dash: s.dash, paths: s.step ? uPlot.paths.stepped({ align: 1 }) : undefined,
        value: (_, v) => fmt(v, s.digits ?? 1), spanGaps: true,
      }))),
      axes: [{ size: 28 }, { size: 52, values: (_, vals) => vals.map(compact) }],
      cursor: { drag: { x: false, y: false } },
      legend: { live: false },
    }, [[], ...series.map(() => [])], host);
    new ResizeObserver(() => u.setSize({ width: Math.max(200, host.clientWidth), height: PLOT_H })).observe(host);
    return u;
  }

  const plots = {
    height: timePlot('plot-height', [
      { label: 'CoM z', color: '#2160c4', digits: 3, key: 'z' },
      { label: 'target', color: '#7a3fc0', dash: [6, 4], digits: 3, key: 'zt' },
    ]),
    ticks: timePlot('plot-ticks', [
      { label: 'compute p50', color: '#237a3b', key: 'p50' },
      { label: 'compute p99', color: '#b86e00', key: 'p99' },
      { label: 'jitter p99', color: '#c4161c', key: 'jit' },
    ], { y: { distr: 3, log: 10 } }),
    planner: timePlot('plot-planner', [
      { label: 'last plan', color: '#7a3fc0', step: true, digits: 0, key: 'plan' },
    ], { y: { range: (_, lo, hi) => [0, Math.max(100, hi * 1.15)] } }),
  };
  const plotKeys = { height: ['z', 'zt'], ticks: ['p50', 'p99', 'jit'], planner: ['plan'] };

  function updatePlots() {
    const T = hist.t, tNow = T.last();
    let i0 = T.len;
    while (i0 > 0 && T.get(i0 - 1) >= tNow - HISTORY_S) i0--;
    const col = (ring) => {
      const out = new Array(T.len - i0);
      for (let i = i0; i < T.len; i++) { const v = ring.get(i); out[i - i0] = Number.isFinite(v) ? v : null; }
      return out;
    };
    const ts = col(T);
    for (const [name, keys] of Object.entries(plotKeys)) {
      const cols = keys.map((k) => col(hist[k]));
      if (name === 'ticks') cols.forEach((c) => c.forEach((v, i) => { if (!(v > 0)) c[i] = null; })); // log scale
      plots[name].setData([ts, ...cols]);
    }
  }

  // ---- the render loop -------------------------------------------------------------------

  // The status comes at 30 Hz; the drawings are redrawn at most 15 times a
  // second, the numbers and time plots 5 times (a browser that redraws all of
  // it at 30 Hz takes most of a core, which the control loop may need).
  const CANVAS_MS = 1000 / 15, SLOW_MS = 200;
  let renderMs = 0, lastCanvas = 0, lastSlow = 0, slowDirty = true;
  function render(now) {
    if (dirty && now - lastCanvas >= CANVAS_MS - 2) {
      dirty = false; slowDirty = true; lastCanvas = now;
      const t0 = performance.now();
      try {
        drawTop();
        drawSide('sideview', 0);
        drawSide('frontview', 1);
        drawPortrait('x');
        drawPortrait('y');
      } catch (e) {
        console.error(e);
      }
      renderMs = 0.9 * renderMs + 0.1 * (performance.now() - t0);
    }
    if (slowDirty && latest && now - lastSlow >= SLOW_MS) {
      slowDirty = false; lastSlow = now;
      try {
        updateText(latest);
        updatePlots();
      } catch (e) {
        console.error(e);
      }
    }
    requestAnimationFrame(render);
  }
  window.addEventListener('resize', () => { dirty = true; });

  // For tests and the console: the top view's pixel ↔ world map.
  window.pointfoot = {
    topToWorld(px, py) { const f = topView.frame; return f ? [f.invX(px), f.invY(py)] : null; },
    worldToTop(x, y) { const f = topView.frame; return f ? [f.X(x), f.Y(y)] : null; },
    latest: () => latest,
    renderMs: () => renderMs,
  };

  /** The robot picker: shown when the server has more than one robot;
   *  picking one reloads the page on it (plots and forms start afresh). */
  async function loadRobots() {
    const r = await api('GET', 'api/v1/robots');
    if (!r.ok || !Array.isArray(r.data) || r.data.length < 2) return;
    const pick = $('robot-picker');
    pick.textContent = '';
    const current = ROBOT || r.data[0].name;
    for (const robot of r.data) {
      const o = document.createElement('option');
      o.value = robot.name;
      o.textContent = `${robot.name} (${robot.phase}, ${robot.steps} steps${robot.estop ? ', E-STOP' : ''})`;
      o.selected = robot.name === current;
      pick.appendChild(o);
    }
    pick.hidden = false;
    pick.onchange = () => {
      const q = new URLSearchParams(location.search);
      q.set('robot', pick.value);
      location.search = q.toString();
    };
  }

  loadRobots();
  loadPlugins();
  openStream();
  requestAnimationFrame(render);
})();
