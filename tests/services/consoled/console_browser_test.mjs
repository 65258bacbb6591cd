// Browser test of the web console (docs/console.md): a small emulated pass (aosat emulate,
// ingest, check: one injected temperature anomaly in the catalogue; reconstruct: grain tracks;
// twin: the penetrometer experiment in the DEM twin) replayed on loopback DDS by `aosat replay
// --loop` into aosat-consoled, with the stored results, the page driven in Debian's chromium
// (headless) by puppeteer-core. Checks: the page loads with its plots; samples are on screen
// within 1 s of their publication (DDS source timestamp to the frame that drew them); the
// reconstructed tracks are drawn over a camera frame (pixels of the overlay at the tracks' own
// image coordinates); the twin view draws the residual curve and force against depth; pause,
// seek, resume, speed and range move the playback as asked; an anomaly acknowledged on the page
// reaches the catalogue (SQLite, read back with `aosat anomalies --json`); frame times in the
// browser and the daemon's RSS over 30 s at 10x with images (peak growth < 15 %). Screenshots and a
// metrics JSON go to the artefact folder.
// Skips (exit 77) only when chromium or puppeteer-core is missing and CI is not "true".
// Usage: node console_browser_test.mjs BUILD_DIR SOURCE_DIR ARTEFACT_DIR
//   (env: AOSAT_EXE another build's aosat, AOSAT_CHROMIUM, AOSAT_KEEP_TEST_FILES=1 keeps the pass)
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { createRequire } from 'node:module';

const [buildDir, sourceDir, artefacts] = process.argv.slice(2);
const CHROMIUM = process.env.AOSAT_CHROMIUM || '/usr/bin/chromium';
const underCi = process.env.CI === 'true';
const webModules = path.join(sourceDir, 'services/consoled/web/node_modules');
function skipOrFail(why) {
  if (underCi) { console.error('FAIL (CI=true, browser tests must run): ' + why); process.exit(1); }
  console.log('SKIP: ' + why + ' (install: deploy/install_deps.sh)'); process.exit(77);
}
if (!fs.existsSync(CHROMIUM)) skipOrFail('no chromium at ' + CHROMIUM);
let puppeteer;
try {
  puppeteer = createRequire(path.join(webModules, 'x.js'))('puppeteer-core');
} catch (e) { skipOrFail('puppeteer-core not installed in ' + webModules); }

const aosat = process.env.AOSAT_EXE || path.join(buildDir, 'services/aosat/aosat');
const consoled = path.join(buildDir, 'services/consoled/aosat-consoled');
const webRoot = path.join(buildDir, 'services/consoled/web');
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'aosat-console-browser-'));
fs.mkdirSync(artefacts, { recursive: true });
const children = [];
const t0 = Date.now();
const elapsed = () => ((Date.now() - t0) / 1000).toFixed(1) + ' s';
const results = { checks: [] };
let failed = false;
function check(ok, what, detail = '') {
  results.checks.push({ ok: !!ok, what, detail });
  console.log('[' + elapsed() + '] ' + (ok ? 'ok   ' : 'FAIL ') + what + (detail ? ': ' + detail : ''));
  if (!ok) failed = true;
  return ok;
}
function run(args, what) {
  const r = spawnSync(args[0], args.slice(1), { cwd: tmp, encoding: 'utf8', timeout: 60000 });
  if (r.status !== 0) throw new Error(what + ' failed (' + r.status + '): ' + r.stderr);
  return r.stdout;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
function rssKb(pid) {
  const m = /VmRSS:\s+(\d+)/.exec(fs.readFileSync('/proc/' + pid + '/status', 'utf8'));
  return m ? Number(m[1]) : NaN;
}
function pct(a, p) { const s = [...a].sort((x, y) => x - y); return s.length ? s[Math.min(s.length - 1, Math.floor(p * s.length))] : NaN; }

async function main() {
  // ---- a 20 s pass with images at 1 Hz and one anomaly (HK avionics +40 degC, 5 .. 12 s) ----
  fs.writeFileSync(path.join(tmp, 'emulator.toml'), [
    '[pass]', 'seed = 3', 'duration_s = 20.0', 'recorded_s = 20.0', 'playback_age_s = 30.0',
    'spin_cmd_at_s = -25.0', 'spin_cmd_rpm = 0.3', 'image_rate_hz = 1.0',
    '[anomalies]', 'hk_temp_channel = 4', 'hk_temp_offset_c = 40.0', 'hk_temp_from_s = 5.0',
    'hk_temp_to_s = 12.0', ''].join('\n'));
  run([aosat, 'emulate', '--out', 'pass.cadu', '--config', 'emulator.toml', '--quiet'], 'aosat emulate');
  run([aosat, 'ingest', 'pass.cadu', '--out', 'pass.h5', '--catalogue', 'cat.sqlite', '--quiet'], 'aosat ingest');
  const checked = JSON.parse(run([aosat, 'check', 'pass.h5', '--catalogue', 'cat.sqlite', '--json'], 'aosat check'));
  check(checked.anomalies.length >= 1, 'the emulated pass has an anomaly to acknowledge', checked.anomalies.length + ' anomalies');
  // The stored results the replay republishes: tracks and bed profiles, and one twin run of the
  // penetrometer experiment (preview preset, one bed made in this test's folder: a test never
  // writes outside it, and a fresh machine is what CI is).
  let tr = Date.now();
  run([aosat, 'reconstruct', 'pass.h5'], 'aosat reconstruct');
  results.reconstruct_s = (Date.now() - tr) / 1000;
  const experiments = JSON.parse(run([aosat, 'experiments', 'pass.h5', '--json'], 'aosat experiments'));
  const pen = experiments.passes.flatMap((p) => p.experiments).find((e) => e.kind === 2);
  check(pen, 'the emulated pass has a penetrometer experiment for the twin', JSON.stringify(experiments).slice(0, 200));
  tr = Date.now();
  run([aosat, 'twin', '--pass', 'pass.h5', '--experiment', String(pen.experiment_id), '--preset', 'preview',
       '--ensemble', '1', '--region-half-width', '0.015', '--threads', '1', '--bed-library', 'beds',
       '--quiet'], 'aosat twin');
  results.twin_s = (Date.now() - tr) / 1000;
  console.log('pass made, reconstructed (' + results.reconstruct_s + ' s) and twinned (' + results.twin_s + ' s) in ' + elapsed());

  // ---- consoled and replay on a private loopback domain ----
  const domain = 1 + (process.pid % 200);
  const ddsTable = '[dds]\ndomain_id = ' + domain + '\ncyclone_config = "' +
                   path.join(sourceDir, 'deploy/cyclonedds-loopback.xml') + '"\n';
  fs.writeFileSync(path.join(tmp, 'consoled.toml'),
    '[console]\nport = 0\nweb_root = "' + webRoot + '"\ncatalogue = "cat.sqlite"\n' +
    'catalogue_poll_s = 0.5\npush_period_ms = 100\n[health]\nperiod_ms = 500\n' + ddsTable);
  fs.writeFileSync(path.join(tmp, 'playback.toml'), '[playback]\nack_timeout_s = 5\nstatus_period_ms = 100\n' + ddsTable);
  const daemon = spawn(consoled, [path.join(tmp, 'consoled.toml')], { cwd: tmp, stdio: ['ignore', 'pipe', 'pipe'] });
  children.push(daemon);
  let daemonErr = '';
  daemon.stderr.on('data', (d) => { daemonErr += d; });
  const url = await new Promise((resolve, reject) => {
    let out = '';
    daemon.stdout.on('data', (d) => {
      out += d; const m = /listening on (http:\/\/\S+)/.exec(out); if (m) resolve(m[1]);
    });
    daemon.on('exit', (c) => reject(new Error('aosat-consoled exited ' + c + ': ' + daemonErr)));
    setTimeout(() => reject(new Error('aosat-consoled did not start: ' + daemonErr)), 10000);
  });
  check(/^http:\/\/127\.0\.0\.1:\d+\/$/.test(url), 'consoled binds to loopback', url);

  const browser = await puppeteer.launch({
    executablePath: CHROMIUM, headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--no-first-run'] });
  children.push({ kill: () => browser.close().catch(() => {}) });
  const page = await browser.newPage();
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
  await page.setViewport({ width: 1400, height: 1100 });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => document.querySelectorAll('#plots .uplot').length >= 3, { timeout: 10000 });
  check(true, 'the page loads with its plots (PEN, IMU_A, HK)');
  await page.screenshot({ path: path.join(artefacts, 'console_01_loaded.png') });

  // ---- replay at 1x: samples on screen within 1 s of publication ----
  const replay = spawn(aosat, ['replay', 'pass.h5', '--loop', '--speed', '1',
                               '--config', 'playback.toml'], { cwd: tmp, stdio: ['ignore', 'pipe', 'pipe'] });
  children.push(replay);
  let replayErr = ''; replay.stderr.on('data', (d) => { replayErr += d; });
  await page.waitForFunction(() => window.aosatMetrics.latency_ms.length > 50 && window.aosatMetrics.cursor != null,
                             { timeout: 15000 });
  await page.evaluate(() => { window.aosatMetrics.latency_ms.length = 0; });
  await sleep(2000);
  const lat = await page.evaluate(() => window.aosatMetrics.latency_ms.slice());
  results.latency_ms = { n: lat.length, p50: pct(lat, 0.5), p95: pct(lat, 0.95), max: Math.max(...lat) };
  check(lat.length > 100 && Math.max(...lat) < 1000, 'samples appear within 1 s of publication (1x)',
        JSON.stringify(results.latency_ms));
  await page.screenshot({ path: path.join(artefacts, 'console_02_live_1x.png') });

  // ---- the reconstructed tracks drawn over a camera frame: overlay pixels at the track points ----
  // For every frame on the page whose camera has tracks: the overlay canvas covers the image
  // (same box, same pixel size), and the overlay is green at the first point of each track
  // (/api/tracks, image coordinates) and clear far from every track.
  const overlay = () => page.evaluate(async () => {
    const out = [];
    for (const el of document.querySelectorAll('.frame')) {
      const img = el.querySelector('img'), cv = el.querySelector('canvas');
      if (!img.complete || !img.naturalWidth) continue;
      const tracks = await fetch('/api/tracks?camera=' + el.dataset.camera).then((r) => r.json());
      if (!tracks.length) continue;
      const ctx = cv.getContext('2d');
      const px = ctx.getImageData(0, 0, cv.width, cv.height).data;
      const green = (x, y) => { let n = 0; for (let dy = -2; dy <= 2; dy++) for (let dx = -2; dx <= 2; dx++) {
        const i = 4 * (Math.round(y + dy) * cv.width + Math.round(x + dx));
        if (px[i + 3] > 0 && px[i + 1] > 200 && px[i] < 80) n++; } return n; };
      let total = 0; for (let i = 3; i < px.length; i += 4) if (px[i] > 0) total++;
      const a = img.getBoundingClientRect(), b = cv.getBoundingClientRect();
      const hits = tracks.filter((t) => t.u_px.length > 1 && green(t.u_px[0], t.v_px[0]) > 0).length;
      const drawable = tracks.filter((t) => t.u_px.length > 1).length;
      out.push({ camera: Number(el.dataset.camera), tracks: tracks.length, drawable, hits, painted: total,
                 same_box: Math.abs(a.left - b.left) < 1 && Math.abs(a.top - b.top) < 1 &&
                           Math.abs(a.width - b.width) < 1 && Math.abs(a.height - b.height) < 1,
                 same_size: cv.width === img.naturalWidth && cv.height === img.naturalHeight,
                 corner_clear: green(2, 2) === 0 || tracks.some((t) => t.u_px.some((u, i) => u < 6 && t.v_px[i] < 6)) });
    }
    return out;
  });
  // Every frame with tracks (a track arriving after its frame is drawn on the next update).
  let frames = [];
  const allDrawn = (fs) => fs.some((f) => f.hits > 0) &&
    fs.every((f) => f.hits === f.drawable && f.same_box && f.same_size && f.corner_clear);
  for (let i = 0; i < 30 && !allDrawn(frames); i++) { frames = await overlay(); if (!allDrawn(frames)) await sleep(300); }
  results.track_overlay = frames;
  const drawn = frames.find((f) => f.hits > 0);
  check(allDrawn(frames),
        'reconstructed tracks are drawn over the camera frames (overlay green at every track start, clear elsewhere)',
        JSON.stringify(frames));
  if (drawn) {
    const el = await page.$('.frame[data-camera="' + drawn.camera + '"]');
    await el.screenshot({ path: path.join(artefacts, 'console_05_tracks_cam' + drawn.camera + '.png') });
  }

  // ---- the twin view: residual curve and force against depth ----
  await page.waitForFunction(() => Number(document.getElementById('twin-residual').dataset.points) > 0 &&
                                   Number(document.getElementById('force-depth').dataset.points) > 0,
                             { timeout: 15000 }).catch(() => {});
  // Paused (and what was in flight drained), redrawn from a fresh /api/twin, then compared with
  // the console's answer right after: the same points.
  await page.click('#btn-pause');
  await page.waitForFunction(() => document.getElementById('state').dataset.state === 'paused', { timeout: 3000 });
  await sleep(500);
  const twin = await page.evaluate(async () => {
    await window.aosatRefreshTwin();
    const v = await fetch('/api/twin').then((r) => r.json());
    const el = document.getElementById('twin-residual');
    const shown = v.series.find((s) => s.name === document.getElementById('twin-series').value);
    // The residual's stroke (#2ca02c) on the uPlot canvas, and both curves on the force-depth one.
    const count = (cv, rgb) => { if (!cv) return 0; const d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
      let n = 0; for (let i = 0; i < d.length; i += 4) if (Math.abs(d[i] - rgb[0]) < 30 && Math.abs(d[i + 1] - rgb[1]) < 30 && Math.abs(d[i + 2] - rgb[2]) < 30 && d[i + 3] > 0) n++;
      return n; };
    const fd = document.getElementById('force-depth');
    return { series: v.series.map((s) => s.name + ':' + s.points), runs: v.runs.length,
             shown: shown && shown.name, shown_points: shown && shown.points, page_points: Number(el.dataset.points),
             residual_px: count(el.querySelector('canvas'), [0x2c, 0xa0, 0x2c]),
             fd_points: Number(fd.dataset.points), fd_server: v.force_depth.depth_m.length,
             fd_observed_px: count(fd, [0x1f, 0x77, 0xb4]), fd_twin_px: count(fd, [0xd6, 0x27, 0x28]),
             taxels: Number(document.getElementById('taxel-map').dataset.drawn),
             profiles: Number(document.getElementById('bed-profiles').dataset.drawn) };
  });
  results.twin_view = twin;
  const close = (page_n, server_n) => page_n > 0 && page_n === server_n;
  check(twin.shown === 'pen_force' && close(twin.page_points, twin.shown_points) && twin.residual_px > 50,
        'the twin view draws the pen_force residual curve (observed - twin) from the replayed TwinObservable', JSON.stringify(twin));
  check(close(twin.fd_points, twin.fd_server) && twin.fd_observed_px > 20 && twin.fd_twin_px > 20,
        'force against depth is drawn, observed and twin', JSON.stringify({ n: twin.fd_points, obs: twin.fd_observed_px, twin: twin.fd_twin_px }));
  check(twin.taxels === 142, 'the taxel map draws all 142 taxels of the SKIN scan', String(twin.taxels));
  const twinPanel = await page.$('#twin-panel');
  await twinPanel.screenshot({ path: path.join(artefacts, 'console_06_twin.png') });
  await page.click('#btn-resume');
  await page.waitForFunction(() => document.getElementById('state').dataset.state === 'playing', { timeout: 3000 });

  // ---- pause holds the cursor; seek moves it; resume moves on ----
  const cursor = () => page.evaluate(() => Number(document.getElementById('cursor-time').dataset.cursor));
  await page.click('#btn-pause');
  await page.waitForFunction(() => document.getElementById('state').dataset.state === 'paused', { timeout: 3000 });
  const c1 = await cursor(); await sleep(400); const c2 = await cursor();
  check(c1 === c2, 'pause holds the time cursor', c1 + ' then ' + c2);
  const status = await page.evaluate(() => fetch('/api/replay').then((r) => r.json()));
  const target = status[0].from + 0.25 * (status[0].to - status[0].from);
  await page.evaluate((t) => fetch('/api/replay', { method: 'POST', headers: { 'Content-Type': 'application/json' },
                                                  body: JSON.stringify({ command: 'seek', t }) }), target);
  await page.waitForFunction((t) => Math.abs(Number(document.getElementById('cursor-time').dataset.cursor) - t) < 0.05,
                             { timeout: 3000 }, target).catch(() => {});
  const c3 = await cursor();
  check(Math.abs(c3 - target) < 0.05, 'seek moves the time cursor to the target', 'target ' + target.toFixed(3) + ', cursor ' + c3.toFixed(3));
  await page.click('#btn-resume');
  await sleep(1000);
  const c4 = await cursor();
  check(c4 - c3 > 0.5 && c4 - c3 < 1.5, 'resume: the cursor advances at 1x', (c4 - c3).toFixed(3) + ' s in 1 s');

  // ---- 10x with images: frame time in the page, daemon RSS ----
  await page.select('#speed', '10');
  await page.waitForFunction(() => document.getElementById('state').textContent.includes('10x'), { timeout: 3000 });
  await page.evaluate(() => { window.aosatMetrics.frame_ms.length = 0; window.aosatMetrics.latency_ms.length = 0;
                              window.aosatMetrics.image_latency_ms.length = 0; });
  // The cursor's rate between two playback statuses (their own wall-clock stamps) 1 s apart that
  // did not wrap (the range loops every few seconds at 10x), the median of those pairs. RSS twice
  // a second for RSS_WINDOW_S, the pass looping at 10x with its images, tracks, profiles and twin
  // samples the whole time.
  const RSS_WINDOW_S = 30;
  const stamp = () => page.evaluate(() => [window.aosatMetrics.cursor, window.aosatMetrics.cursor_utc_ms]);
  const rss = [];
  const rates = [];
  for (let i = 0; i < RSS_WINDOW_S; i++) {
    const [c5, w5] = await stamp();
    await sleep(500); rss.push(rssKb(daemon.pid));
    await sleep(500); rss.push(rssKb(daemon.pid));
    const [c6, w6] = await stamp();
    if (c6 > c5 && w6 > w5) rates.push((c6 - c5) / ((w6 - w5) / 1000));
    if (i === 15) await page.screenshot({ path: path.join(artefacts, 'console_07_10x_mid_rss_window.png') });
  }
  const rate = pct(rates, 0.5);
  const m10 = await page.evaluate(() => ({ frames: window.aosatMetrics.frame_ms.slice(),
                                            lat: window.aosatMetrics.latency_ms.slice(),
                                            img: window.aosatMetrics.image_latency_ms.slice() }));
  check(rate > 9.5 && rate < 10.5, 'speed 10x: the cursor advances 10 s a second (within 5 %)', rate.toFixed(2) + ' x');
  results.frame_ms = { n: m10.frames.length, p50: pct(m10.frames, 0.5), p95: pct(m10.frames, 0.95), max: Math.max(...m10.frames) };
  results.latency_10x_ms = { n: m10.lat.length, p50: pct(m10.lat, 0.5), p95: pct(m10.lat, 0.95), max: Math.max(...m10.lat) };
  results.image_latency_ms = { n: m10.img.length, p50: pct(m10.img, 0.5), max: Math.max(...m10.img) };
  results.rss_kb = rss;
  // Responsive: half the frames within 50 ms (20 fps), 95 % within 250 ms. The suite shares 2 cores
  // with the daemon, the replay and other tests, so single long frames are the machine's (the
  // maximum is reported, not asserted).
  check(m10.frames.length > 40 && results.frame_ms.p50 < 50 && results.frame_ms.p95 < 250,
        'the page stays responsive at 10x (frame time p50 < 50 ms, p95 < 250 ms)',
        JSON.stringify(results.frame_ms));
  check(m10.lat.length > 0 && results.latency_10x_ms.max < 1000, 'samples within 1 s of publication at 10x', JSON.stringify(results.latency_10x_ms));
  check(m10.img.length > 0, 'camera frames arrive on the page', JSON.stringify(results.image_latency_ms));
  // Flat: the pass (about 50 s) loops every 5 s at 10x, and RSS moves between plateaus 30-50 %
  // apart within a round (JSON views built and freed, images, per-thread malloc arenas of the
  // HTTP threads). Neither peak against peak at 5 % nor median against median held on a flat
  // daemon: the median of a half is whichever plateau it caught (+18.7 % in one CI run whose
  // peaks differed by 6.3 %). What a leak does that the plateaus do not is raise the ceiling, so
  // the highest RSS of the second 15 s is compared with the highest of the first (after a 5 s
  // warm-up: one round filling every ring and view), at 15 %: peaks differed by -4 % to +6.3 %
  // over this session's runs, loaded or not. Flatness over hours is the soak bench's
  // (consoled in bench/results/soak_bench.txt: +4.0 % over 50 passes), not this window's.
  const warm = 10, half = Math.floor(rss.length / 2);
  const peak1 = Math.max(...rss.slice(warm, half)), peak2 = Math.max(...rss.slice(half));
  results.rss_peak_growth_pct = 100 * (peak2 - peak1) / peak1;
  results.rss_median_growth_pct = 100 * (pct(rss.slice(half), 0.5) - pct(rss.slice(warm, half), 0.5)) / pct(rss.slice(warm, half), 0.5);
  results.rss_growth_pct = results.rss_peak_growth_pct;
  results.rss_swing_pct = 100 * (Math.max(...rss.slice(warm)) - Math.min(...rss.slice(warm))) / Math.min(...rss.slice(warm));
  check(results.rss_peak_growth_pct < 15, 'daemon memory flat over ' + RSS_WINDOW_S + ' s at 10x with images (peak RSS growth < 15 %)',
        results.rss_peak_growth_pct.toFixed(2) + ' % (median ' + results.rss_median_growth_pct.toFixed(1) + ' %, swing ' +
        results.rss_swing_pct.toFixed(1) + ' %); kB: ' + rss.join(' '));
  await page.screenshot({ path: path.join(artefacts, 'console_03_10x.png') });

  // ---- acknowledge an anomaly on the page: it reaches the catalogue ----
  await page.waitForSelector('#anomalies button.ack', { timeout: 5000 });
  const id = await page.$eval('#anomalies tbody tr', (tr) => tr.dataset.id);
  await page.type('#operator', 'browser-test');
  // Clicked in the page in one step: the table is rebuilt whenever the list changes.
  await page.evaluate((id) => document.querySelector('#anomalies tr[data-id="' + id + '"] button.ack').click(), id);
  await page.waitForFunction((id) => { const tr = document.querySelector('#anomalies tr[data-id="' + id + '"]');
                                       return tr && tr.textContent.includes('by browser-test'); }, { timeout: 5000 }, id);
  const listed = JSON.parse(run([aosat, 'anomalies', 'cat.sqlite', '--json'], 'aosat anomalies'));
  const row = listed.anomalies.find((a) => a.id === id);
  check(row && row.acknowledged && row.acknowledged_by === 'browser-test',
        'the acknowledgement reaches the SQLite catalogue', id + ' ' + JSON.stringify(row && { a: row.acknowledged, by: row.acknowledged_by }));
  await page.screenshot({ path: path.join(artefacts, 'console_04_acknowledged.png'), fullPage: true });

  // ---- a range command from the page: the playback plays that span only ----
  const before = await page.evaluate(() => fetch('/api/replay').then((r) => r.json()));
  const whole = before[0];
  const from = whole.from + 0.25 * (whole.to - whole.from), to = whole.from + 0.5 * (whole.to - whole.from);
  await page.evaluate((f, t) => fetch('/api/replay', { method: 'POST', headers: { 'Content-Type': 'application/json' },
                                                     body: JSON.stringify({ command: 'range', from: f, to: t }) }), from, to);
  await page.waitForFunction((f, t) => { const r = window.aosatMetrics; return r.cursor >= f - 0.05 && r.cursor <= t + 0.05 &&
                                                                            /\//.test(document.getElementById('range').textContent); },
                             { timeout: 5000 }, from, to).catch(() => {});
  const ranged = (await page.evaluate(() => fetch('/api/replay').then((r) => r.json())))[0];
  check(ranged.from >= from - 0.001 && ranged.to <= to + 0.001 && ranged.total < whole.total && ranged.total > 0,
        'a range command from the page narrows the playback to that span',
        JSON.stringify({ asked: [from, to], got: [ranged.from, ranged.to], total: [whole.total, ranged.total] }));
  await page.click('#btn-full-range');
  await page.waitForFunction((n) => fetch('/api/replay').then((r) => r.json()).then((s) => s[0].total === n),
                             { timeout: 5000, polling: 200 }, whole.total).catch(() => {});
  const back = (await page.evaluate(() => fetch('/api/replay').then((r) => r.json())))[0];
  check(back.total === whole.total, '"Whole pass" restores the full range', back.total + ' of ' + whole.total);

  // ---- stop the playback from the page; SIGTERM the daemon ----
  await page.click('#btn-stop');
  const replayRc = await new Promise((r) => { replay.on('exit', (c) => r(c)); setTimeout(() => r('timeout'), 8000); });
  check(replayRc === 0, 'the Stop button ends aosat replay (exit 0)', String(replayRc) + ' ' + replayErr.slice(-300));
  check(pageErrors.length === 0, 'no errors in the page', pageErrors.join(' | '));
  await browser.close();
  daemon.kill('SIGTERM');
  const daemonRc = await new Promise((r) => { daemon.on('exit', (c) => r(c)); setTimeout(() => r('timeout'), 8000); });
  check(daemonRc === 0, 'aosat-consoled stops on SIGTERM (exit 0)', String(daemonRc));
}

main().catch((e) => { check(false, 'browser test ran to the end', String(e && e.stack || e)); })
  .finally(() => {
    for (const c of children) { try { c.kill('SIGKILL'); } catch (e) { /* gone */ } }
    results.elapsed_s = (Date.now() - t0) / 1000;
    fs.writeFileSync(path.join(artefacts, 'console_browser_metrics.json'), JSON.stringify(results, null, 2));
    console.log('metrics: ' + JSON.stringify({ latency_ms: results.latency_ms, latency_10x_ms: results.latency_10x_ms,
                                              frame_ms: results.frame_ms, image_latency_ms: results.image_latency_ms,
                                              rss_kb: results.rss_kb, rss_growth_pct: results.rss_growth_pct,
                                              reconstruct_s: results.reconstruct_s, twin_s: results.twin_s,
                                              elapsed_s: results.elapsed_s }));
    console.log('artefacts: ' + artefacts);
    if (!process.env.AOSAT_KEEP_TEST_FILES) fs.rmSync(tmp, { recursive: true, force: true });
    else console.log('kept test files: ' + tmp);
    process.exit(failed ? 1 : 0);
  });
