// AOSAT+ console front end (services/consoled, docs/console.md). Times on every view are Unix
// seconds (UTC) as the daemon sends them; one shared x range (zoom) and two shared cursors:
// the hover cursor (uPlot sync) and the playback cursor (ReplayStatus), drawn on every plot and
// on the timeline. Live data arrive by server-sent events (/api/live); everything else is JSON.
'use strict';

const MAX_POINTS = 20000;             // per plotted stream, client side
const metrics = { latency_ms: [], image_latency_ms: [], frame_ms: [], updates: 0,
                  rows: 0, cursor: null, state: null, last_update_ms: 0 };
window.aosatMetrics = metrics;         // read by the browser tests
const pushBounded = (a, x, n = 5000) => { a.push(x); if (a.length > n) a.splice(0, a.length - n); };

const $ = (id) => document.getElementById(id);
const fmtUtc = (t) => (t == null ? '-' : new Date(t * 1000).toISOString().replace('T', ' ').replace('Z', ''));
let streams = [];                      // /api/streams
const buffers = {};                    // stream -> {t: [], cols: {name: []}}
const plots = [];                      // {stream, fields, u, el}
let zoom = null;                       // [min, max] shared by all plots, null = follow data
let replay = null;                     // status of the playback shown
let timeline = { coverage: [], events: [], experiments: [], losses: [], anomalies: [] };
let source = null;
let drawPending = false;
const newRows = [];                    // published_ms of rows not drawn yet

async function api(path, opts) {
  const r = await fetch(path, opts);
  const body = await r.json().catch(() => ({ error: r.statusText }));
  if (!r.ok) throw new Error(body.error || r.statusText);
  return body;
}
function post(path, obj) {
  return api(path, { method: 'POST', headers: { 'Content-Type': 'application/json' },
                     body: JSON.stringify(obj) });
}

// ---- telemetry plots ------------------------------------------------------------------------
function columnsOf(name) {
  const s = streams.find((x) => x.name === name);
  return s ? s.columns : [];
}
function cursorPlugin() {
  return { hooks: { draw: [(u) => {
    if (!replay) return;
    const x = u.valToPos(replay.cursor, 'x', true);
    if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) return;
    const c = u.ctx; c.save(); c.strokeStyle = '#d22'; c.lineWidth = 2;
    c.beginPath(); c.moveTo(x, u.bbox.top); c.lineTo(x, u.bbox.top + u.bbox.height); c.stroke();
    c.restore();
  }] } };
}
function plotData(p) {
  const b = buffers[p.stream];
  if (!b) return [[]].concat(p.fields.map(() => []));
  return [b.t].concat(p.fields.map((f) => b.cols[f] || []));
}
function addPlot(stream, fields) {
  if (!window.uPlot) return;
  const cols = columnsOf(stream);
  const units = fields.map((f) => (cols.find((c) => c.name === f) || {}).unit || '1');
  const el = document.createElement('div'); el.className = 'plot';
  el.dataset.stream = stream;
  const title = document.createElement('div'); title.className = 'title';
  title.textContent = stream + ': ' + fields.map((f, i) => f + ' [' + units[i] + ']').join(', ');
  const close = document.createElement('span'); close.className = 'close'; close.textContent = 'x';
  title.appendChild(close); el.appendChild(title);
  $('plots').appendChild(el);
  const colors = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b'];
  const p = { stream, fields, el };
  const opts = {
    width: Math.max(300, $('plots').clientWidth - 20), height: 190,
    tzDate: (ts) => uPlot.tzDate(new Date(ts * 1e3), 'Etc/UTC'),
    cursor: { sync: { key: 'aosat', setSeries: false }, drag: { x: true, y: false } },
    scales: { x: { time: true } },
    axes: [{}, { label: [...new Set(units)].join(', '), size: 60 }],
    series: [{ label: 'UTC' }].concat(fields.map((f, i) => ({
      label: f + ' [' + units[i] + ']', stroke: colors[i % colors.length], width: 1,
      points: { show: false } }))),
    plugins: [cursorPlugin()],
    hooks: { setSelect: [(u) => {
      if (u.select.width < 3) return;
      const min = u.posToVal(u.select.left, 'x'), max = u.posToVal(u.select.left + u.select.width, 'x');
      u.setSelect({ width: 0, height: 0 }, false);
      setZoom([min, max]);
    }] },
  };
  p.u = new uPlot(opts, plotData(p), el);
  el.addEventListener('dblclick', () => setZoom(null));
  close.onclick = () => { p.u.destroy(); el.remove(); plots.splice(plots.indexOf(p), 1); reconnect(); };
  plots.push(p);
  ensureBuffer(stream);
  reconnect();
}
// A stream's rows on the page: filled by the live stream, which starts every connection with the
// history the console holds (so a reconnect starts the buffers afresh, never twice).
function ensureBuffer(stream) {
  if (!buffers[stream]) buffers[stream] = { t: [], cols: {} };
}
function clearBuffers() {
  for (const name in buffers) buffers[name] = { t: [], cols: {} };
}
function setZoom(z) {
  zoom = z;
  for (const p of plots) {
    if (z) p.u.setScale('x', { min: z[0], max: z[1] });
    else p.u.setData(plotData(p), true);
  }
  drawTimeline();
}
// New rows of one stream, in arrival order; merged so t stays ascending (uPlot needs it).
function appendRows(name, u) {
  const b = buffers[name];
  if (!b) return;
  const n = u.t.length;
  for (let i = 0; i < n; i++) {
    const t = u.t[i];
    let at = b.t.length;
    while (at > 0 && b.t[at - 1] > t) at--;
    b.t.splice(at, 0, t);
    for (const c in u.columns) {
      if (!b.cols[c]) b.cols[c] = new Array(b.t.length - 1).fill(null);
      b.cols[c].splice(at, 0, u.columns[c][i]);
    }
    newRows.push(u.published_ms[i]);
  }
  if (b.t.length > MAX_POINTS) {
    const drop = b.t.length - MAX_POINTS;
    b.t.splice(0, drop);
    for (const c in b.cols) b.cols[c].splice(0, drop);
  }
  metrics.rows += n;
}
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => {
    drawPending = false;
    for (const p of plots) {
      p.u.setData(plotData(p), !zoom);
      if (zoom) p.u.setScale('x', { min: zoom[0], max: zoom[1] });
    }
    drawTimeline();
    // Publication (DDS source timestamp) to on screen, for every row drawn in this frame.
    const now = Date.now();
    for (const pub of newRows) pushBounded(metrics.latency_ms, now - pub);
    if (newRows.length) $('latency').textContent = 'latency ' + (now - newRows[newRows.length - 1]).toFixed(0) + ' ms';
    newRows.length = 0;
  });
}

// ---- timeline -------------------------------------------------------------------------------
function timeRange() {
  if (zoom) return zoom;
  if (replay && replay.to > replay.from) return [replay.from, replay.to];
  let lo = Infinity, hi = -Infinity;
  for (const [t] of timeline.coverage) { lo = Math.min(lo, t); hi = Math.max(hi, t + 1); }
  return lo < hi ? [lo, hi] : null;
}
function drawTimeline() {
  const cv = $('timeline');
  const w = cv.clientWidth; if (cv.width !== w) cv.width = w;
  const c = cv.getContext('2d'); c.clearRect(0, 0, cv.width, cv.height);
  const r = timeRange(); if (!r) return;
  const x = (t) => ((t - r[0]) / (r[1] - r[0])) * (cv.width - 80) + 75;
  const rows = ['coverage', 'losses', 'experiments', 'events', 'anomalies'];
  c.font = '11px sans-serif'; c.fillStyle = '#445';
  rows.forEach((n, i) => c.fillText(n, 2, 20 + i * 24));
  const maxCov = Math.max(1, ...timeline.coverage.map((b) => b[1]));
  c.fillStyle = '#4a7';
  for (const [t, n] of timeline.coverage) c.fillRect(x(t), 26 - 14 * n / maxCov, Math.max(1, x(t + 1) - x(t)), 14 * n / maxCov);
  c.fillStyle = '#c33';
  for (const l of timeline.losses) if (l.t != null) c.fillRect(x(l.t) - 1, 32, 3, 16);
  for (const e of timeline.experiments) {
    const a = x(e.start), b = x(e.stop != null ? e.stop : r[1]);
    c.fillStyle = '#88c'; c.fillRect(a, 56, Math.max(2, b - a), 16);
    c.fillStyle = '#fff'; c.fillText(e.id + ' ' + e.kind_name, a + 2, 68);
  }
  c.fillStyle = '#333';
  for (const e of timeline.events) c.fillRect(x(e.t), 80, 1, 16);
  for (const a of timeline.anomalies) {
    c.fillStyle = a.acknowledged ? '#bbb' : a.severity === 'critical' ? '#d22' : '#e90';
    const s = x(a.start), e = x(a.stop); c.fillRect(s, 104, Math.max(3, e - s), 16);
  }
  if (replay) {
    const cx = x(replay.cursor); c.strokeStyle = '#d22'; c.lineWidth = 2;
    c.beginPath(); c.moveTo(cx, 0); c.lineTo(cx, cv.height); c.stroke();
  }
}
function refreshTimeline() {
  return api('/api/timeline').then((t) => {
    timeline = t;
    const tot = Object.entries(t.loss_totals || {}).filter(([, v]) => v > 0);
    $('loss-totals').textContent = tot.length ? 'losses: ' + tot.map(([k, v]) => k + ' ' + v).join(', ')
                                              : 'losses: none';
    drawTimeline();
  }).catch((e) => notice(e.message));
}

// ---- frames and tracks ----------------------------------------------------------------------
const frames = {};
function frameTile(cam) {
  if (frames[cam]) return frames[cam];
  const el = document.createElement('div'); el.className = 'frame'; el.dataset.camera = cam;
  const img = document.createElement('img'); img.alt = 'camera ' + cam;
  const cv = document.createElement('canvas');
  const label = document.createElement('div'); label.className = 'label';
  el.append(img, cv, label); $('frames').appendChild(el);
  frames[cam] = { el, img, cv, label, published: 0 };
  img.onload = () => {
    const f = frames[cam];
    pushBounded(metrics.image_latency_ms, Date.now() - f.published);
    cv.width = img.naturalWidth; cv.height = img.naturalHeight;
    drawTracks(cam);
  };
  return frames[cam];
}
function showImage(im) {
  const f = frameTile(im.camera);
  f.published = im.published_ms;
  f.img.src = im.url;
  f.label.textContent = 'cam ' + im.camera + ' #' + im.image_no + ' ' + fmtUtc(im.t);
  f.el.dataset.imageNo = im.image_no;
}
function drawTracks(cam) {
  api('/api/tracks?camera=' + cam).then((tracks) => {
    const f = frames[cam]; const c = f.cv.getContext('2d');
    c.clearRect(0, 0, f.cv.width, f.cv.height); c.strokeStyle = '#0f0'; c.lineWidth = 1;
    for (const tr of tracks) {
      c.beginPath();
      tr.u_px.forEach((u, i) => (i ? c.lineTo(u, tr.v_px[i]) : c.moveTo(u, tr.v_px[i])));
      c.stroke();
    }
  }).catch(() => {});
}

// ---- twin against telemetry, taxels, bed profiles --------------------------------------------
// Views of /api/twin, /api/taxels and /api/bed_profiles, fetched when the live stream says they
// changed (at most every 500 ms; the taxel map follows the playback cursor once a second).
let twinPlot = null, twinPlotSeries = null, twinView = null;
metrics.twin = { residual_points: 0, force_depth_points: 0, taxels_drawn: 0, profiles_drawn: 0 };
function throttled(fn, ms) {
  let pending = false, last = 0;
  return () => {
    if (pending) return;
    pending = true;
    setTimeout(() => { pending = false; last = Date.now(); fn(); }, Math.max(0, last + ms - Date.now()));
  };
}
// Axes and a mapping for a plain canvas chart; returns [xpx, ypx] or null without a range.
function canvasAxes(cv, xr, yr, xlabel, ylabel) {
  const c = cv.getContext('2d'); c.clearRect(0, 0, cv.width, cv.height);
  const L = 56, R = 10, T = 10, B = 34, w = cv.width - L - R, h = cv.height - T - B;
  c.strokeStyle = '#889'; c.strokeRect(L, T, w, h);
  c.fillStyle = '#445'; c.font = '11px sans-serif';
  if (!(xr[1] > xr[0]) || !(yr[1] > yr[0])) { c.fillText('no data yet', L + 8, T + 18); return null; }
  const xpx = (x) => L + (x - xr[0]) / (xr[1] - xr[0]) * w;
  const ypx = (y) => T + h - (y - yr[0]) / (yr[1] - yr[0]) * h;
  for (let i = 0; i <= 4; i++) {
    const xv = xr[0] + (xr[1] - xr[0]) * i / 4, yv = yr[0] + (yr[1] - yr[0]) * i / 4;
    c.fillText(xv.toPrecision(3), xpx(xv) - 12, T + h + 14);
    c.fillText(yv.toPrecision(3), 2, ypx(yv) + 4);
  }
  c.fillText(xlabel, L + w / 2 - 30, cv.height - 4);
  c.save(); c.translate(10, T + h / 2 + 30); c.rotate(-Math.PI / 2); c.fillText(ylabel, 0, 0); c.restore();
  return [xpx, ypx, c];
}
function extent(arrays) {
  let lo = Infinity, hi = -Infinity;
  for (const a of arrays) for (const v of a) if (v != null && Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (lo === hi) { lo -= 1e-9 + Math.abs(lo) * 0.05; hi += 1e-9 + Math.abs(hi) * 0.05; }
  return [lo, hi];
}
function polyline(c, xpx, ypx, xs, ys, color) {
  c.strokeStyle = color; c.lineWidth = 1.5; c.beginPath();
  let pen = false;
  for (let i = 0; i < xs.length; i++) {
    if (xs[i] == null || ys[i] == null) { pen = false; continue; }
    if (pen) c.lineTo(xpx(xs[i]), ypx(ys[i])); else c.moveTo(xpx(xs[i]), ypx(ys[i]));
    pen = true;
  }
  c.stroke();
}
function drawForceDepth(fd) {
  const cv = $('force-depth');
  const ax = canvasAxes(cv, extent([fd.depth_m, fd.twin_depth_m]), extent([fd.observed_n, fd.twin_n]),
                        'depth (rod extension) [m]', 'force [N]');
  metrics.twin.force_depth_points = ax ? fd.depth_m.length : 0;
  cv.dataset.points = metrics.twin.force_depth_points;
  if (!ax) return;
  const [xpx, ypx, c] = ax;
  polyline(c, xpx, ypx, fd.depth_m, fd.observed_n, '#1f77b4');
  polyline(c, xpx, ypx, fd.twin_depth_m, fd.twin_n, '#d62728');
}
function drawTwinSeries() {
  if (!twinView || !window.uPlot) return;
  const name = $('twin-series').value;
  const s = twinView.series.find((x) => x.name === name);
  const el = $('twin-residual');
  if (!s) { if (twinPlot) { twinPlot.destroy(); twinPlot = null; } el.dataset.points = 0; metrics.twin.residual_points = 0; return; }
  const data = [s.t, s.observed, s.twin, s.residual];
  if (!twinPlot || twinPlotSeries !== name) {
    if (twinPlot) twinPlot.destroy();
    twinPlotSeries = name;
    twinPlot = new uPlot({
      width: Math.max(300, $('twin-panel').clientWidth - 30), height: 200,
      tzDate: (ts) => uPlot.tzDate(new Date(ts * 1e3), 'Etc/UTC'),
      cursor: { sync: { key: 'aosat', setSeries: false } },
      scales: { x: { time: true }, r: {} },
      axes: [{}, { label: name + ' [' + s.unit + ']', size: 70, values: (u, ticks) => ticks.map((v) => +v.toPrecision(3)) },
             { scale: 'r', side: 1, label: 'residual [' + s.unit + ']', size: 70, grid: { show: false },
               values: (u, ticks) => ticks.map((v) => +v.toPrecision(3)) }],
      series: [{ label: 'UTC' },
               { label: 'observed', stroke: '#1f77b4', width: 1, points: { show: false } },
               { label: 'twin', stroke: '#d62728', width: 1, points: { show: false } },
               { label: 'residual', stroke: '#2ca02c', width: 1.5, scale: 'r', points: { show: false } }],
      plugins: [cursorPlugin()],
    }, data, el);
  } else {
    twinPlot.setData(data);
  }
  el.dataset.points = s.t.length;
  el.dataset.rms = s.rms_residual;
  metrics.twin.residual_points = s.t.length;
}
function refreshTwinNow() {
  const e = $('twin-experiment').value;
  return api('/api/twin' + (e ? '?experiment=' + e : '')).then((v) => {
    twinView = v;
    const es = $('twin-experiment'), have = new Set([...es.options].map((o) => o.value));
    for (const x of v.experiments) {
      if (have.has(String(x.id))) continue;
      const o = document.createElement('option'); o.value = x.id; o.textContent = x.id + ' ' + x.kind_name; es.appendChild(o);
    }
    const ss = $('twin-series'), names = v.series.map((s) => s.name);
    if ([...ss.options].map((o) => o.value).join() !== names.join()) {
      const keep = ss.value; ss.innerHTML = '';
      for (const n of names) { const o = document.createElement('option'); o.value = o.textContent = n; ss.appendChild(o); }
      ss.value = names.includes(keep) ? keep : names.includes('pen_force') ? 'pen_force' : names[0] || '';
    }
    $('twin-runs').textContent = v.runs.length
      ? v.runs.map((r) => 'experiment ' + r.experiment_id + ' ' + r.run_name + ' (' + r.preset + '): ' +
                          (r.ok ? r.message : 'failed: ' + r.message)).join('; ')
      : 'no twin run heard yet';
    drawTwinSeries();
    drawForceDepth(v.force_depth);
  }).catch((err) => { $('twin-runs').textContent = err.message; });
}
const refreshTwin = throttled(refreshTwinNow, 500);
window.aosatRefreshTwin = refreshTwinNow;  // the browser test redraws before it compares
// Floor taxels as a 12 x 11 map seen from above (x right, y up), the -Y wall's column below it
// (x right, z up); fill: observed normal force; an inner square: the twin's where published.
function drawTaxels(v) {
  const cv = $('taxel-map'), c = cv.getContext('2d'); c.clearRect(0, 0, cv.width, cv.height);
  const floor = v.taxels.filter((t) => t.surface === 'floor'), wall = v.taxels.filter((t) => t.surface !== 'floor');
  const vals = v.taxels.flatMap((t) => [t.observed_n, t.twin_n]).filter((x) => x != null);
  const hi = Math.max(1e-6, ...vals.map(Math.abs));
  const colour = (f) => { const k = Math.min(1, Math.abs(f) / hi); return 'rgb(' + Math.round(30 + 225 * k) + ',' + Math.round(60 + 160 * k) + ',' + Math.round(160 - 130 * k) + ')'; };
  const px = 16, x0 = 30, y0 = 20;
  const cell = (t, X, Y) => {
    c.fillStyle = t.observed_n == null ? '#ddd' : colour(t.observed_n); c.fillRect(X, Y, px - 1, px - 1);
    if (t.twin_n != null) { c.fillStyle = colour(t.twin_n); c.fillRect(X + 4, Y + 4, px - 9, px - 9); }
  };
  let drawn = 0;
  for (const t of floor) { cell(t, x0 + Math.round((t.x_m + 0.055) / 0.01) * px, y0 + Math.round((0.05 - t.y_m) / 0.01) * px); drawn++; }
  const wy = y0 + 11 * px + 12;
  for (const t of wall) { cell(t, x0 + 12 * px + 16, wy - Math.round((t.z_m + 0.155) / 0.01) * px); drawn++; }
  c.fillStyle = '#445'; c.font = '11px sans-serif';
  c.fillText('floor (z = -0.16 m), +x right, +y up', x0, 12);
  c.fillText('-Y wall', x0 + 12 * px + 8, wy + 28);
  c.fillText('max |F| ' + hi.toPrecision(3) + ' N' + (v.t ? '  scan ' + fmtUtc(v.t) : ''), x0, cv.height - 6);
  metrics.twin.taxels_drawn = v.t == null ? 0 : drawn;
  cv.dataset.drawn = metrics.twin.taxels_drawn;
  $('taxel-note').textContent = v.twin_available ? 'inner squares: the twin'
    : 'the twin published no taxel forces (taxel_normal_force[i]) for this pass: observed only';
}
const refreshTaxels = throttled(() => api('/api/taxels' + (replay ? '?t=' + replay.cursor : ''))
  .then(drawTaxels).catch(() => {}), 1000);
function drawProfiles(list) {
  const newest = {};
  for (const p of list) newest[p.laser] = p;
  const shown = Object.values(newest);
  const cv = $('bed-profiles');
  const ax = canvasAxes(cv, extent(shown.map((p) => p.s_m)), extent(shown.map((p) => p.height_m)),
                        'along the sheet (laser 1: y, laser 2: x) [m]', 'z_B [m]');
  metrics.twin.profiles_drawn = ax ? shown.length : 0;
  cv.dataset.drawn = metrics.twin.profiles_drawn;
  if (!ax) return;
  const [xpx, ypx, c] = ax;
  for (const p of shown) {
    polyline(c, xpx, ypx, p.s_m, p.height_m, p.laser === 1 ? '#9467bd' : '#ff7f0e');
    c.fillStyle = p.laser === 1 ? '#9467bd' : '#ff7f0e';
    c.fillText('laser ' + p.laser + ' #' + p.image_no + ' ' + fmtUtc(p.t), 64 + (p.laser - 1) * 230, 24);
  }
}
const refreshProfiles = throttled(() => api('/api/bed_profiles').then(drawProfiles).catch(() => {}), 500);

// A track can arrive after its camera's newest frame (the tracker publishes a track when it ends).
const redrawTracks = throttled(() => { for (const cam in frames) if (frames[cam].cv.width) drawTracks(cam); }, 500);

// ---- anomalies ------------------------------------------------------------------------------
function refreshAnomalies() {
  return api('/api/anomalies').then((r) => {
    const body = $('anomalies').querySelector('tbody'); body.innerHTML = '';
    if (r.catalogue_error) notice(r.catalogue_error);
    for (const a of r.anomalies) {
      const tr = document.createElement('tr');
      tr.className = a.severity + (a.acknowledged ? ' acked' : ''); tr.dataset.id = a.id;
      const where = a.stream ? a.stream + (a.field ? '.' + a.field : '') : '';
      for (const v of [a.id, a.severity, a.rule, where, fmtUtc(a.start), a.message]) {
        const td = document.createElement('td'); td.textContent = v; tr.appendChild(td);
      }
      const td = document.createElement('td');
      if (a.acknowledged) td.textContent = 'by ' + a.acknowledged_by;
      else {
        const b = document.createElement('button'); b.textContent = 'Acknowledge'; b.className = 'ack';
        b.onclick = () => acknowledge(a.id); td.appendChild(b);
      }
      tr.appendChild(td); body.appendChild(tr);
    }
  }).then(refreshTimeline).catch((e) => notice(e.message));
}
function acknowledge(id) {
  const by = $('operator').value.trim();
  if (!by) { $('anomaly-msg').textContent = 'enter your name first'; return; }
  post('/api/anomalies/ack', { id, by }).then((r) => {
    $('anomaly-msg').textContent = id + ': ' + r.message;
    refreshAnomalies();
  }).catch((e) => { $('anomaly-msg').textContent = id + ': ' + e.message; });
}

// ---- replay controls ------------------------------------------------------------------------
function command(cmd, extra = {}) {
  const body = Object.assign({ command: cmd }, extra);
  if (replay) body.pass_id = replay.pass_id;
  return post('/api/replay', body).then((r) => { $('replay-msg').textContent = cmd + ': ' + r.message; })
    .catch((e) => { $('replay-msg').textContent = cmd + ': ' + e.message; });
}
function showReplay() {
  if (!replay) return;
  $('state').textContent = 'replay ' + replay.source_pass + ' ' + replay.state + ' ' +
                           (replay.speed ? replay.speed + 'x' : 'max') +
                           (replay.arrival_order ? ' (arrival order: cursor on ERT)' : '');
  $('state').dataset.state = replay.state;
  $('cursor-time').textContent = fmtUtc(replay.cursor);
  $('cursor-time').dataset.cursor = replay.cursor;
  $('range').textContent = fmtUtc(replay.from) + ' .. ' + fmtUtc(replay.to) + '  ' +
                           replay.delivered + '/' + replay.total;
  if (document.activeElement !== $('seek') && replay.to > replay.from)
    $('seek').value = Math.round(1000 * (replay.cursor - replay.from) / (replay.to - replay.from));
  metrics.cursor = replay.cursor; metrics.cursor_utc_ms = replay.t_utc_ms; metrics.state = replay.state;
}

// ---- live updates ---------------------------------------------------------------------------
function notice(text) { const n = $('notice'); n.hidden = !text; n.textContent = text || ''; }
function reconnect() {
  if (source) source.close();
  clearBuffers();
  const names = [...new Set(plots.map((p) => p.stream))];
  source = new EventSource('/api/live?streams=' + names.map(encodeURIComponent).join(','));
  source.addEventListener('update', (ev) => {
    const u = JSON.parse(ev.data);
    metrics.updates++; metrics.last_update_ms = Date.now();
    $('link').textContent = 'live';
    $('pass').textContent = 'pass ' + (u.pass_id == null ? '-' : u.pass_id);
    const shown = u.replays.find((r) => r.pass_id === u.pass_id) || u.replays[u.replays.length - 1];
    // The console clears its rings when the cursor goes back (seek, loop); so does the page.
    if (shown && replay && shown.pass_id === replay.pass_id && shown.cursor < replay.cursor - 0.5) clearBuffers();
    if (shown) { replay = shown; showReplay(); }
    for (const name in u.streams) appendRows(name, u.streams[name]);
    for (const im of u.images) showImage(im);
    for (const e of u.events) {
      const li = document.createElement('li'); li.textContent = fmtUtc(e.t) + ' ' + e.stream + ' ' + e.text;
      $('events').prepend(li);
      while ($('events').children.length > 200) $('events').lastChild.remove();
    }
    if (u.anomalies_changed) refreshAnomalies();
    if (u.twin_changed) refreshTwin();
    if (u.profiles_changed) refreshProfiles();
    if (u.tracks_changed) redrawTracks();
    if (u.counts && u.counts.SKIN) refreshTaxels();
    if (u.events.length) refreshTimeline();
    scheduleDraw();
  });
  source.onerror = () => { $('link').textContent = 'reconnecting'; };
}

// ---- set-up ---------------------------------------------------------------------------------
function frameLoop(last) {
  requestAnimationFrame((now) => {
    if (last) pushBounded(metrics.frame_ms, now - last, 2000);
    frameLoop(now);
  });
}
async function init() {
  if (!window.uPlot) notice('uPlot is missing: the front end was built without npm ci (docs/console.md)');
  streams = await api('/api/streams');
  const sel = $('stream-select');
  for (const s of streams) { const o = document.createElement('option'); o.value = o.textContent = s.name; sel.appendChild(o); }
  const fillFields = () => {
    const f = $('field-select'); f.innerHTML = '';
    for (const c of columnsOf(sel.value)) {
      const o = document.createElement('option'); o.value = c.name; o.textContent = c.name + ' [' + c.unit + ']';
      f.appendChild(o);
    }
    if (f.options.length) f.options[0].selected = true;
  };
  sel.onchange = fillFields;
  sel.value = 'PEN'; fillFields();
  $('btn-add-plot').onclick = () => {
    const fields = [...$('field-select').selectedOptions].map((o) => o.value);
    if (fields.length) addPlot(sel.value, fields);
  };
  $('btn-reset-zoom').onclick = () => setZoom(null);
  $('btn-pause').onclick = () => command('pause');
  $('btn-resume').onclick = () => command('resume');
  $('btn-step').onclick = () => command('step');
  $('btn-stop').onclick = () => command('stop');
  $('speed').onchange = () => command('speed', { speed: Number($('speed').value) });
  $('seek').onchange = () => {
    if (!replay) return;
    command('seek', { t: replay.from + (replay.to - replay.from) * $('seek').value / 1000 });
  };
  $('btn-zoom-seek').onclick = () => { if (zoom) command('seek', { t: zoom[0] }); };
  $('btn-zoom-range').onclick = () => { if (zoom) command('range', { from: zoom[0], to: zoom[1] }); };
  // The whole pass: a range wider than any pass, which the playback clamps to its own.
  $('btn-full-range').onclick = () => command('range', { from: 0, to: 4102444800 });
  $('twin-experiment').onchange = refreshTwinNow;
  $('twin-series').onchange = drawTwinSeries;
  $('timeline').onclick = (ev) => {
    const r = timeRange(); if (!r || !replay) return;
    const cv = $('timeline'); const px = ev.offsetX * cv.width / cv.clientWidth;
    command('seek', { t: r[0] + (px - 75) / (cv.width - 80) * (r[1] - r[0]) });
  };
  const params = new URLSearchParams(location.search);
  const initial = (params.get('plots') || 'PEN:force_n,position_mm;IMU_A:gyro[2];HK:temp_c[4]').split(';');
  for (const spec of initial) {
    const [stream, fields] = spec.split(':');
    if (streams.find((s) => s.name === stream) && fields) addPlot(stream, fields.split(','));
  }
  if (!plots.length) reconnect();
  api('/api/images').then((list) => { for (const im of list) showImage(im); }).catch(() => {});
  refreshAnomalies();
  refreshTwinNow(); refreshProfiles(); refreshTaxels();
  setInterval(refreshTimeline, 2000);
  window.addEventListener('resize', () => { for (const p of plots) p.u.setSize({ width: Math.max(300, $('plots').clientWidth - 20), height: 190 }); drawTimeline(); });
  frameLoop(0);
}
init().catch((e) => notice('console: ' + e.message));
