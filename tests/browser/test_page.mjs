// The web page (SPEC section 7) in a real browser: Debian's Chromium, headless, driven over
// the DevTools protocol (playwright-core, the system browser), against a real geomaskd on a
// free loopback port with an API key. A person's session, step by step, with a screenshot
// of each step in the output folder:
//
//   01 the page, empty; its headers (CSP allowing only itself, media types, ETag)
//   02 an upload without the key: the API's 401 problem shown; the key typed in
//   03 the example mesh and image uploaded through the file pickers
//   04 the 12 example pairs placed by clicking where the camera shows each vertex and where
//      the image view shows each pixel (positions computed here from the published camera
//      and view transform: no page function is called)
//   05 the image view zoomed in far enough for its pixel grid
//   06 run, the result: the textured mesh drawn (canvas pixels differ from the background
//      and carry the texture's colours), the metrics table shows the report's coverage, the
//      model's figures mark the isometry's spread as a bound (the camera ran first)
//   07 checkerboard, 08 flipped / cracks highlighted, 09 the deformed image surface
//   10 a pin dragged on the image: a new job by itself, which reports cache hits
//   11 ω changed: another job, only deform_final re-run; the four stages before it "kept"
//   12 a broken mesh upload: the API's problem title and detail shown
//   13 1280×720 and 14 a phone-sized window: no panel overlaps another
//   15 reloaded: the key kept (sessionStorage), the earlier uploads listed
//
// usage: node tests/browser/test_page.mjs --geomaskd BIN --geomask BIN --out DIR
// Exit 0 when every check passed, 1 otherwise, 77 (skipped) without Chromium or the npm
// packages. The last line is "N passed, M failed".

import { spawn, execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';

const args = Object.fromEntries(
  process.argv.slice(2).reduce((acc, a, i, all) => (a.startsWith('--') ? [...acc, [a.slice(2), all[i + 1]]] : acc), []),
);
const CHROMIUM = process.env.GM_CHROMIUM || '/usr/bin/chromium';
const out = args.out || 'browser-out';
const KEY = 'page-test-token-0123456789';
const TIMEOUT = 180000; // sanitizer builds run jobs 5-20x slower
let passed = 0, failed = 0;

function check(ok, what, detail = '') {
  if (ok) passed++;
  else failed++;
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? ` — ${detail}` : ''}`);
  return ok;
}

if (!existsSync(CHROMIUM)) {
  console.log(`skipped: no ${CHROMIUM} (tools/deps.sh installs chromium)`);
  process.exit(77);
}
let chromium, THREE, decodePNG;
try {
  ({ chromium } = await import('playwright-core'));
  THREE = await import('three');
  ({ decodePNG } = await import('../../tools/viewers/png.mjs'));
} catch (e) {
  console.log(`skipped: npm packages missing (tools/deps.sh runs npm ci): ${e.message}`);
  process.exit(77);
}

rmSync(out, { recursive: true, force: true });
mkdirSync(out, { recursive: true });
const tmp = mkdtempSync(join(out, 'tmp-'));
execFileSync(args.geomask, ['example', '--out', join(tmp, 'ex')], { stdio: 'ignore' });
const example = JSON.parse(readFileSync(join(tmp, 'ex/face.json'), 'utf8')).constraints;
const objText = readFileSync(join(tmp, 'ex/face.obj'), 'utf8');
const positions = objText.split('\n').filter((l) => l.startsWith('v ')).map((l) => l.split(/\s+/).slice(1, 4).map(Number));
const texture = decodePNG(readFileSync(join(tmp, 'ex/face.png')));
const badMesh = join(tmp, 'broken.obj');
writeFileSync(badMesh, 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n');

// ---- the daemon ----
const daemonLog = join(out, 'geomaskd.log');
const daemon = spawn(
  args.geomaskd,
  ['--listen', '127.0.0.1:0', '--data', join(tmp, 'var'), '--api-key', `page:${KEY}`, '--workers', '2'],
  { stdio: ['ignore', 'ignore', 'pipe'], env: { ...process.env, OMP_THREAD_LIMIT: '1', OPENBLAS_NUM_THREADS: '1' } },
);
let logText = '';
daemon.stderr.on('data', (d) => (logText += d));
const port = await new Promise((resolve, reject) => {
  const t = setInterval(() => {
    const m = /msg="?listening"? .*port=(\d+)/.exec(logText);
    if (m) {
      clearInterval(t);
      resolve(Number(m[1]));
    }
  }, 50);
  daemon.on('exit', (c) => reject(new Error(`geomaskd exited (${c}):\n${logText}`)));
  setTimeout(() => reject(new Error(`geomaskd did not start:\n${logText}`)), 60000);
});
const base = `http://127.0.0.1:${port}`;
const authed = (path, opts = {}) => fetch(base + path, { ...opts, headers: { ...(opts.headers || {}), Authorization: `Bearer ${KEY}` } });

// ---- the browser ----
const flags = ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync'];
const context = await chromium.launchPersistentContext(join(tmp, 'profile'), {
  executablePath: CHROMIUM, headless: true, args: flags, viewport: { width: 1280, height: 720 },
});
const page = context.pages()[0] || (await context.newPage());
const pageErrors = [];
page.on('pageerror', (e) => pageErrors.push(e.message));
page.on('console', (m) => {
  // resource errors are the API's answers the page shows (401, 422): not the page's faults
  if (m.type() === 'error' && !/Failed to load resource/.test(m.text())) pageErrors.push(m.text());
});
let step = 0;
async function shot(name, opts = {}) {
  step++;
  const file = join(out, `${String(step).padStart(2, '0')}-${name}.png`);
  await page.screenshot({ path: file, ...opts });
  return file;
}
const text = async (sel) => ((await page.textContent(sel)) || '').trim();

// Where the camera shows vertex v: the page's published camera, projected here.
async function vertexOnScreen(v) {
  const canvas = page.locator('#mesh-canvas');
  const cam = JSON.parse(await canvas.getAttribute('data-camera'));
  const box = await canvas.boundingBox();
  const c = new THREE.PerspectiveCamera(cam.fov, box.width / box.height, cam.near, cam.far);
  c.position.fromArray(cam.position);
  c.up.fromArray(cam.up);
  c.lookAt(new THREE.Vector3().fromArray(cam.target));
  c.updateMatrixWorld();
  const p = new THREE.Vector3(...positions[v]).project(c);
  return [box.x + ((p.x + 1) / 2) * box.width, box.y + ((1 - p.y) / 2) * box.height];
}

// Where the image view shows pixel position (x, y).
async function pixelOnScreen(x, y) {
  const canvas = page.locator('#image-canvas');
  const view = JSON.parse(await canvas.getAttribute('data-view'));
  const box = await canvas.boundingBox();
  return [box.x + view.x0 + x * view.scale, box.y + view.y0 + y * view.scale];
}

async function tableRows() {
  return page.$$eval('#pair-table tbody tr', (rows) => rows.map((r) => [...r.cells].map((c) => c.textContent.trim())));
}

async function waitJob(previous) {
  await page.waitForFunction(
    (prev) => {
      const s = document.getElementById('job-status').textContent;
      const m = /^job (\S+): (succeeded|failed|canceled)/.exec(s);
      return m && m[1] !== prev && document.getElementById('result-run').textContent.includes(m[1]);
    },
    previous || '',
    { timeout: TIMEOUT },
  );
  const m = /^job (\S+): (\S+)/.exec(await text('#job-status'));
  return { id: m[1], status: m[2] };
}

// Canvas pixels that differ from the view's background, and their mean chromaticity.
async function meshPixels() {
  const png = decodePNG(await page.locator('#mesh-canvas').screenshot());
  const { width, height, channels, data } = png;
  const bg = [0x1d, 0x21, 0x27];
  let n = 0, sr = 0, sg = 0, red = 0;
  for (let i = 0; i < width * height; i++) {
    const r = data[i * channels], g = data[i * channels + 1], b = data[i * channels + 2];
    if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) < 24) continue;
    const s = r + g + b || 1;
    n++;
    sr += r / s;
    sg += g / s;
    if (r / s > 0.5 && r > 90) red++;
  }
  return { fraction: n / (width * height), chroma: [sr / n, sg / n], red };
}

function textureChroma() {
  // the texture's own colours where the face is drawn (not its blue background)
  const { width, height, channels, data } = texture;
  let n = 0, sr = 0, sg = 0;
  for (let i = 0; i < width * height; i++) {
    const r = data[i * channels], g = data[i * channels + 1], b = data[i * channels + 2];
    if (b >= r) continue;
    const s = r + g + b || 1;
    n++;
    sr += r / s;
    sg += g / s;
  }
  return [sr / n, sg / n];
}

async function noOverlap(label) {
  // what is seen of each: a card is clipped by the panel when the panel scrolls
  const boxes = await page.$$eval('#mesh-pane, #image-pane, #panel > .card, header', (els) =>
    els.map((e) => {
      let r = e.getBoundingClientRect();
      const clip = e.parentElement.id === 'panel' ? e.parentElement.getBoundingClientRect() : null;
      if (clip && getComputedStyle(e.parentElement).overflowY !== 'visible') {
        const top = Math.max(r.top, clip.top), bottom = Math.min(r.bottom, clip.bottom);
        r = { left: r.left, top, width: r.width, height: Math.max(0, bottom - top) };
      }
      return { id: e.id || e.tagName, x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height };
    }),
  );
  const bad = [];
  for (let i = 0; i < boxes.length; i++)
    for (let j = i + 1; j < boxes.length; j++) {
      const a = boxes[i], b = boxes[j];
      const ix = Math.min(a.x + a.w, b.x + b.w) - Math.max(a.x, b.x);
      const iy = Math.min(a.y + a.h, b.y + b.h) - Math.max(a.y, b.y);
      if (ix > 0.5 && iy > 0.5) bad.push(`${a.id}/${b.id}`);
    }
  const wide = await page.evaluate(() => document.documentElement.scrollWidth - innerWidth);
  // the views stay usable
  const tiny = boxes.filter((b) => /pane/.test(b.id) && (b.w < 300 || b.h < 250)).map((b) => b.id);
  check(!bad.length && wide <= 0 && !tiny.length, `${label}: nothing overlaps, nothing sticks out`,
    `overlaps [${bad}], ${wide} px too wide, views too small [${tiny}]`);
}

try {
  // 01 the page and its headers
  const res = await page.goto(base + '/');
  const h = res.headers();
  check(res.status() === 200 && /^text\/html/.test(h['content-type']), 'GET / is the page', `${res.status()} ${h['content-type']}`);
  check(/default-src 'none'/.test(h['content-security-policy'] || '') && /script-src 'self' 'sha256-/.test(h['content-security-policy']),
    'the page has a CSP allowing only itself', h['content-security-policy']);
  const js = await fetch(`${base}/ui/vendor/three/build/three.module.js`);
  const etag = js.headers.get('etag');
  check(js.status === 200 && /^text\/javascript/.test(js.headers.get('content-type')) && etag,
    'three.js is served from the embedded npm package, with a media type and an ETag', `${js.status} ${js.headers.get('content-type')} ${etag}`);
  const again = await fetch(`${base}/ui/vendor/three/build/three.module.js`, { headers: { 'If-None-Match': etag } });
  check(again.status === 304, 'If-None-Match answers 304', String(again.status));
  await page.waitForFunction(() => /ready/.test(document.getElementById('status').textContent), null, { timeout: 30000 });
  await shot('empty');

  // 02 without the key: the API's 401 shown as its problem
  const unauth = await (await fetch(`${base}/v1/meshes`, { method: 'POST', body: 'x' })).json();
  await page.setInputFiles('#mesh-file', join(tmp, 'ex/face.obj'));
  await page.waitForSelector('#messages .msg', { timeout: 30000 });
  const msg401 = await text('#messages');
  check(msg401.includes(unauth.title) && msg401.includes(unauth.detail), 'an upload without the key shows the 401 problem',
    `${JSON.stringify(msg401)} vs ${unauth.title}: ${unauth.detail}`);
  await shot('unauthorized');
  await page.fill('#api-key', KEY);
  await page.press('#api-key', 'Enter');
  await page.locator('#api-key').dispatchEvent('change');

  // 03 the inputs, through the file pickers
  await page.setInputFiles('#mesh-file', join(tmp, 'ex/face.obj'));
  await page.waitForFunction(() => /5697 vertices/.test(document.getElementById('mesh-info').textContent), null, { timeout: 60000 });
  await page.setInputFiles('#image-file', join(tmp, 'ex/face.png'));
  await page.waitForFunction(() => /512 × 512/.test(document.getElementById('image-info').textContent), null, { timeout: 60000 });
  await page.waitForTimeout(300);
  check((await text('#messages')) === '', 'the key clears the error and both uploads are accepted', await text('#messages'));
  await shot('inputs');

  // 04 the 12 pairs, clicked where the views show them
  for (const [i, c] of example.entries()) {
    const [vx, vy] = await vertexOnScreen(c.vertex);
    await page.mouse.click(vx, vy);
    const [px, py] = await pixelOnScreen(c.pixel[0], c.pixel[1]);
    await page.mouse.click(px, py);
    const rows = await tableRows();
    const row = rows[i] || [];
    const [gx, gy] = (row[2] || '').split(',').map(Number);
    check(rows.length === i + 1 && Number(row[1]) === c.vertex && Math.hypot(gx - c.pixel[0], gy - c.pixel[1]) < 0.75,
      `pair ${i + 1}: vertex ${c.vertex} and pixel (${c.pixel}) picked by clicking`, JSON.stringify(row));
  }
  await shot('pairs');
  // zoomed in on pair 3's pixel: the pixel grid shows; then back
  const [zx, zy] = await pixelOnScreen(example[2].pixel[0], example[2].pixel[1]);
  await page.mouse.move(zx, zy);
  for (let k = 0; k < 6; k++) await page.mouse.wheel(0, -400);
  await page.waitForTimeout(300);
  const zoom = JSON.parse(await page.getAttribute('#image-canvas', 'data-view')).scale;
  check(zoom >= 8, 'the image view zooms in around the cursor, far enough for the pixel grid', `${zoom.toFixed(1)} screen px per pixel`);
  await shot('image-zoom');
  await page.click('#image-fit');

  // 05 run and the result
  await page.click('#run-button');
  const first = await waitJob('');
  check(first.status === 'succeeded', 'the job succeeded', first.status);
  const report = await (await authed(`/v1/jobs/${first.id}/artifacts/report.json`)).json();
  await page.waitForTimeout(500);
  await shot('result');
  const px = await meshPixels();
  const tc = textureChroma();
  const dc = Math.hypot(px.chroma[0] - tc[0], px.chroma[1] - tc[1]);
  check(px.fraction > 0.15, 'the textured mesh is drawn (canvas differs from the background)', `${(px.fraction * 100).toFixed(1)} % of the canvas`);
  check(dc < 0.03 && px.red > 50, "the mesh shows the texture's colours",
    `mean chromaticity ${px.chroma.map((x) => x.toFixed(3))} vs the texture's ${tc.map((x) => x.toFixed(3))}, ${px.red} lip-red pixels`);
  const cov = await text('#metrics tr[data-metric=coverage] td:nth-child(2)');
  check(cov === `${(report.metrics.coverage * 100).toFixed(1)} %`, 'the metrics table shows the coverage', `${cov} (report: ${report.metrics.coverage})`);
  const modelTitle = (await page.getAttribute('#result-model', 'title')) || '';
  check(report.model.used === 'camera' && report.model.isometry.spread_is_lower_bound === true && /spread ≥ /.test(modelTitle),
    "the camera ran first and the model's figures say the isometry's spread is a bound", `${report.model.used}; ${modelTitle.split('\n').find((l) => l.startsWith('isometry')) || modelTitle}`);

  // 06, 07 the other looks
  await page.selectOption('#mesh-mode', 'checker');
  await page.waitForTimeout(300);
  await shot('checker');
  const chk = await meshPixels();
  check(Math.hypot(chk.chroma[0] - tc[0], chk.chroma[1] - tc[1]) > 0.03, 'the checkerboard replaces the texture', chk.chroma.map((x) => x.toFixed(3)).join(', '));
  await page.selectOption('#mesh-mode', 'problems');
  await page.waitForTimeout(300);
  await shot('problems');
  check(/flipped triangles/.test(await text('#result-view')), 'flipped and crack triangles are counted', await text('#result-view'));
  await page.selectOption('#mesh-mode', 'texture');
  await page.check('#mesh-surface');
  let surf = px; // surface.ply is fetched and parsed: look until it shows (20 s at most)
  for (let k = 0; k < 40 && surf.fraction <= px.fraction + 0.05; k++) {
    await page.waitForTimeout(500);
    surf = await meshPixels();
  }
  check(surf.fraction > px.fraction + 0.05, 'the deformed image surface shows over the mesh', `${(surf.fraction * 100).toFixed(1)} % of the canvas drawn (mesh alone ${(px.fraction * 100).toFixed(1)} %)`);
  await shot('surface');
  await page.uncheck('#mesh-surface');

  // 08 a pin moved on the image: a new job by itself, with cache hits
  const c0 = example[0];
  const [sx, sy] = await pixelOnScreen(c0.pixel[0], c0.pixel[1]);
  const [ex, ey] = await pixelOnScreen(c0.pixel[0] + 6, c0.pixel[1] + 4);
  await page.mouse.move(sx, sy);
  await page.mouse.down();
  for (let k = 1; k <= 8; k++) await page.mouse.move(sx + ((ex - sx) * k) / 8, sy + ((ey - sy) * k) / 8);
  await page.mouse.up();
  const moved = await waitJob(first.id);
  const hits = Number(await page.getAttribute('#result-run', 'data-cache-hits'));
  const movedReport = await (await authed(`/v1/jobs/${moved.id}/artifacts/report.json`)).json();
  check(moved.status === 'succeeded' && moved.id !== first.id, 'the moved pin ran a new job by itself', `${first.id} -> ${moved.id} ${moved.status}`);
  check(hits > 0 && hits === movedReport.cache.hits, 'the new job reports cache hits, and the page shows them', `${hits} shown, ${movedReport.cache.hits} in report.json`);
  const row0 = (await tableRows())[0];
  check(Math.abs(Number(row0[2].split(',')[0]) - (c0.pixel[0] + 6)) < 0.75, 'the table shows the moved pixel', row0[2]);
  // a re-run on an edit asks for every artifact but initial.ply: the camera model then
  // skips the initial deformation, the stage bar says so, and the downloads offer it
  const movedJob = await (await authed(`/v1/jobs/${moved.id}`)).json();
  const movedNames = (movedJob.artifacts || []).map((a) => a.name);
  const movedReasons = movedReport.stages_skipped_reasons || {};
  const initialRow = await text('#stages li[data-stage=deform_initial] .t');
  check(!movedNames.includes('initial.ply') && movedNames.includes('textured.glb') && movedNames.includes('surface.ply'),
    'the re-run on the moved pin made every artifact but initial.ply', `[${movedNames}]`);
  check(movedReport.model.used === 'camera' && movedReasons.deform_initial === 'not needed' && initialRow === 'not needed',
    'the camera model skipped the initial deformation, and the page says it was not needed', `${movedReport.model.used}; reason ${movedReasons.deform_initial}; shown "${initialRow}"`);
  check(await page.isVisible('#make-initial'), 'the downloads offer initial.ply by a run with every artifact', await text('#downloads'));
  await shot('moved');

  // 09 ω alone: another job, which takes every stage before deform_final from the kept
  // state of the moved-pin job (SPEC section 2); the page's bars say "kept" for them
  await page.fill('#param-omega', '2');
  await page.locator('#param-omega').dispatchEvent('change');
  const omega = await waitJob(moved.id);
  const omegaReport = await (await authed(`/v1/jobs/${omega.id}/artifacts/report.json`)).json();
  const skipped = omegaReport.stages_skipped || [];
  const keptStages = ['deform_initial', 'geodesics_mesh', 'geodesics_image', 'matching'];
  const shownKept = await page.$$eval('#stages li.kept, #stages li.unneeded', (l) => l.map((e) => `${e.dataset.stage}:${e.querySelector('.t').textContent}`));
  // deform_initial was not needed by the moved-pin job this one takes its stages from
  const omegaReasons = omegaReport.stages_skipped_reasons || {};
  const expectShown = keptStages.map((s) => `${s}:${omegaReasons[s] === 'not needed' ? 'not needed' : 'kept'}`);
  check(omega.status === 'succeeded' && omegaReport.params.omega === 2, 'ω = 2 ran a job with omega 2', `${omega.status} ${omegaReport.params.omega}`);
  check(JSON.stringify(skipped) === JSON.stringify(keptStages), 'ω alone re-ran only the final deformation (report stages_skipped)', `[${skipped}]`);
  check(JSON.stringify(shownKept) === JSON.stringify(expectShown) && omegaReasons.geodesics_mesh === 'kept',
    'the page shows those stages as kept (the initial deformation as not needed)', `shown [${shownKept}], report [${skipped}] ${JSON.stringify(omegaReasons)}`);
  await shot('omega');

  // 09a initial.ply on demand: a run with every artifact, the initial deformation run
  await page.click('#make-initial');
  const full = await waitJob(omega.id);
  const fullJob = await (await authed(`/v1/jobs/${full.id}`)).json();
  const fullReport = await (await authed(`/v1/jobs/${full.id}/artifacts/report.json`)).json();
  const fullNames = (fullJob.artifacts || []).map((a) => a.name);
  await page.waitForFunction(() => document.querySelector('#downloads a[download="initial.ply"]'), null, { timeout: 30000 }).catch(() => {});
  check(full.status === 'succeeded' && fullNames.includes('initial.ply') && !(fullReport.stages_skipped || []).includes('deform_initial') &&
    (await page.$$('#downloads a[download="initial.ply"]')).length === 1 && !(await page.isVisible('#make-initial')),
  'the button ran a job with initial.ply (its initial deformation run), now offered for download', `${full.status} [${fullNames}] skipped [${fullReport.stages_skipped}]`);

  // 09b the relief parameters show from the OpenAPI document with their tooltips; a relief
  // amplitude runs a job whose relief.ply and relief.glb are offered as downloads
  for (const n of ['relief_amplitude', 'relief_scale', 'relief_subdivide']) {
    const tip = await page.getAttribute(`#param-${n}`, 'title');
    check(!!tip && tip.includes('Default:'), `the ${n} field shows, with its tooltip`, tip);
  }
  await page.fill('#param-relief_amplitude', '2');
  await page.locator('#param-relief_amplitude').dispatchEvent('change');
  const relief = await waitJob(full.id);
  const reliefJob = await (await authed(`/v1/jobs/${relief.id}`)).json();
  const names = (reliefJob.artifacts || []).map((a) => a.name);
  await page.waitForFunction(() => document.querySelector('#downloads a[download="relief.glb"]'), null, { timeout: 30000 }).catch(() => {});
  const links = await page.$$eval('#downloads a', (l) => l.map((e) => e.textContent));
  check(relief.status === 'succeeded' && names.includes('relief.ply') && names.includes('relief.glb'),
    'relief_amplitude 2 ran a job with relief.ply and relief.glb', `${relief.status} [${names}]`);
  check(links.includes('relief.ply') && links.includes('relief.glb'), 'the page offers relief.ply and relief.glb for download', `[${links}]`);
  await page.fill('#param-relief_amplitude', '0');

  // 10 a broken upload: the API's words
  const bad = await (await authed('/v1/meshes', { method: 'POST', body: readFileSync(badMesh) })).json();
  await page.setInputFiles('#mesh-file', badMesh);
  await page.waitForFunction((t) => document.getElementById('messages').textContent.includes(t), bad.title, { timeout: 30000 });
  const msgBad = await text('#messages .msg');
  check(msgBad.includes(bad.title) && msgBad.includes(bad.detail), 'a broken mesh shows the problem title and detail', `${msgBad} vs ${bad.title}: ${bad.detail}`);
  await shot('bad-upload');

  // 11, 12 the layouts
  await noOverlap('1280×720');
  await shot('desktop');
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForTimeout(500);
  await noOverlap('390×844 (phone)');
  await shot('phone', { fullPage: true });
  await page.setViewportSize({ width: 1280, height: 720 });

  // 13 reloaded: the key is kept for the tab, the uploads are listed
  await page.reload();
  await page.waitForFunction(() => document.querySelectorAll('#mesh-list option').length > 1, null, { timeout: 30000 });
  check((await page.inputValue('#api-key')) === KEY, 'the key is kept in sessionStorage');
  const listed = await page.$$eval('#mesh-list option', (o) => o.map((e) => e.value).filter(Boolean));
  const mine = await (await authed('/v1/meshes')).json();
  check(listed.length === mine.meshes.length && listed[0] === mine.meshes[0].id, 'earlier uploads are listed (GET /v1/meshes)', `${listed.length} listed`);
  await page.selectOption('#mesh-list', listed[0]);
  await page.waitForFunction(() => /vertices/.test(document.getElementById('mesh-info').textContent), null, { timeout: 30000 });
  await page.selectOption('#image-list', { index: 1 });
  await page.waitForFunction(() => /×/.test(document.getElementById('image-info').textContent), null, { timeout: 30000 });
  await page.waitForTimeout(300);
  await shot('reloaded');
  check(pageErrors.length === 0, 'no script errors on the page', pageErrors.join(' | '));
} catch (e) {
  check(false, 'the session ran to its end', e.stack || String(e));
  await shot('failure').catch(() => {});
} finally {
  await context.close().catch(() => {});
  daemon.kill('SIGTERM');
  await new Promise((r) => (daemon.exitCode !== null ? r() : daemon.on('exit', r)));
  writeFileSync(daemonLog, logText);
  if (!failed && !process.env.GMD_KEEP) rmSync(tmp, { recursive: true, force: true });
}
console.log(`screenshots: ${out}`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
