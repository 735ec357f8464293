// geomask's web page (SPEC section 7): pick or drop a mesh and an image (or an earlier
// upload), place pairs on the 3D view and the image, set the parameters, run, watch the
// stages, see the textured result with its metrics; an edit re-runs by itself. Everything
// goes through the public API (api.js): what the page does, a script can do.

import * as api from './api.js';
import { ImageView } from './imageview.js';
import { MeshView } from './meshview.js';
import { Pairs } from './pairs.js';
import { clearResult, showResult, showViewStats } from './report.js';
import { Runner } from './runner.js';
import { ParamForm } from './params.js';

const $ = (id) => document.getElementById(id);
const RERUN_PAUSE_MS = 450; // an edit waits this long for the next one before re-running
// A re-run on an edit asks for every artifact but initial.ply, which the page does not show:
// with the camera model the initial deformation is then not needed at all (SPEC section 3,
// stages_skipped "not needed"; 0.09 s of a moved pin on Igea 33K at 512²). Its downloads
// offer initial.ply through one more run with every output, as the Run button makes.
const LIVE_OUTPUTS = ['surface.ply', 'textured.obj', 'textured.ply', 'textured.glb', 'relief.ply', 'relief.glb'];

const state = { mesh: null, image: null, ranOnce: false, timer: 0, report: null, shown: null };

// ---- messages: API problems as title + detail, never a blank page ----
function showError(err, context) {
  const box = document.createElement('div');
  box.className = 'msg';
  const b = document.createElement('b');
  const p = err instanceof api.ApiError ? err.problem : null;
  b.textContent = `${context ? `${context}: ` : ''}${p ? err.title : 'Error'}`;
  box.append(b);
  const d = document.createElement('span');
  d.className = 'detail';
  d.textContent = p ? err.detail : String(err.message || err);
  box.append(d);
  const list = p && Array.isArray(p.errors) ? p.errors : [];
  const more = list.filter((e) => (e.detail || e.message || '') !== err.detail || e.pointer);
  if (more.length) {
    const ul = document.createElement('ul');
    for (const e of more.slice(0, 8)) {
      const item = document.createElement('li');
      item.textContent = `${e.pointer || ''}${e.pointer ? ': ' : ''}${e.detail || e.message || ''}`;
      ul.append(item);
    }
    box.append(ul);
  }
  markPointers(list);
  const close = document.createElement('button');
  close.type = 'button';
  close.textContent = '×';
  close.setAttribute('aria-label', 'Dismiss');
  close.addEventListener('click', () => box.remove());
  box.append(close);
  $('messages').prepend(box);
  while ($('messages').children.length > 4) $('messages').lastChild.remove();
  if (err && err.status === 401) $('api-key').focus();
}

function clearMessages() {
  $('messages').replaceChildren();
  pairs.bad.clear();
  form.markInvalid(null);
}

// A validation problem names /constraints/3/vertex or /params/omega: mark that entry.
function markPointers(list) {
  for (const e of list) {
    const m = /^\/constraints\/(\d+)/.exec(e.pointer || '');
    if (m && state.shown && state.shown.pairIds[+m[1]] !== undefined)
      pairs.bad.add(state.shown.pairIds[+m[1]]);
    const q = /^\/params\/([a-z_]+)/.exec(e.pointer || '');
    if (q) form.markInvalid(q[1]);
  }
  pairs.renderTable();
}

function setStatus(text) {
  $('status').textContent = text;
}

// ---- views ----
const meshView = new MeshView($('mesh-canvas'), $('mesh-labels'), {
  onPick: (v) => pairs.pickVertex(v),
});
const imageView = new ImageView($('image-canvas'), {
  onPick: (px, id) => (id ? pairs.select(id) : pairs.pickPixel(px)),
  onMove: (id, px) => pairs.move(id, px, false),
  onMoveEnd: (id, px) => pairs.move(id, px, true),
});
const pairs = new Pairs($('pair-table'), $('pair-hint'), (kind) => {
  const markers = pairs.markers();
  meshView.setMarkers(markers);
  imageView.setMarkers(markers);
  pairs.renderTable();
  if (kind === 'edit') edited('pairs');
});
const form = new ParamForm($('param-fields'), () => edited('parameters'));
const runner = new Runner({
  list: $('stages'),
  status: $('job-status'),
  cancelButton: $('cancel-button'),
  onDone: finished,
  onError: (e) => showError(e, 'the job'),
});

// ---- inputs ----
async function loadMesh(summary) {
  state.mesh = summary;
  $('mesh-info').textContent = `${summary.vertices} vertices, ${summary.faces} faces, genus ${summary.genus}, ` +
    `${summary.boundary_loops} boundary loop(s), ${summary.components} component(s) · ${summary.id.slice(0, 12)}`;
  $('mesh-warnings').replaceChildren(
    ...(summary.warnings || []).map((w) => Object.assign(document.createElement('li'), { textContent: w })),
  );
  setStatus('reading the mesh geometry…');
  const glb = await api.bytes(`/v1/meshes/${summary.id}/geometry`);
  await meshView.setGeometry(glb);
  $('mesh-hint').hidden = true;
  $('mesh-mode').disabled = true;
  $('mesh-surface').disabled = true;
  $('mesh-surface').checked = false;
  clearResult();
  pairs.onChange('view');
  setStatus(`mesh ${summary.id.slice(0, 12)}: ${summary.vertices} vertices`);
}

async function loadImage(summary, blob) {
  state.image = summary;
  $('image-info').textContent = `${summary.width} × ${summary.height} ${summary.format || ''} · ${summary.id.slice(0, 12)}`;
  if (!blob) blob = await (await api.call(`/v1/images/${summary.id}/content`)).blob();
  const bitmap = await createImageBitmap(blob);
  imageView.setImage(bitmap);
  $('image-hint').hidden = true;
  pairs.onChange('view');
  setStatus(`image ${summary.id.slice(0, 12)}: ${summary.width} × ${summary.height}`);
}

async function uploadFile(kind, file) {
  const bar = $(`${kind}-progress`);
  bar.hidden = false;
  bar.value = 0;
  setStatus(`uploading ${file.name} (${(file.size / 1048576).toFixed(1)} MiB)…`);
  try {
    const { doc } = await api.upload(`/v1/${kind === 'mesh' ? 'meshes' : 'images'}`, file, (f) => (bar.value = f));
    bar.value = 1;
    if (kind === 'mesh') await loadMesh(doc);
    else await loadImage(doc, file);
    refreshLists();
  } catch (e) {
    setStatus(`${file.name} was not accepted`);
    showError(e, `uploading ${file.name}`);
  } finally {
    bar.hidden = true;
  }
}

// The earlier uploads of this key (GET /v1/meshes, /v1/images), newest first.
async function refreshLists() {
  for (const [kind, path] of [['mesh', 'meshes'], ['image', 'images']]) {
    const sel = $(`${kind}-list`);
    try {
      const doc = await api.json(`/v1/${path}?page_size=50`);
      const items = doc[path] || [];
      const opts = items.map((u) => {
        const o = document.createElement('option');
        o.value = u.id;
        o.textContent = kind === 'mesh'
          ? `${u.vertices} v, ${u.faces} f · ${u.format} · ${u.id.slice(0, 8)}`
          : `${u.width} × ${u.height} ${u.format} · ${u.id.slice(0, 8)}`;
        o.summary = u;
        return o;
      });
      const head = document.createElement('option');
      head.value = '';
      head.textContent = items.length ? `earlier uploads (${items.length}${doc.next_page_token ? '+' : ''})…` : 'no earlier uploads';
      sel.replaceChildren(head, ...opts);
    } catch (e) {
      if (e.status === 401 || e.status === 403) showError(e, `listing ${path}`);
    }
  }
}

// ---- runs ----
function submission(live) {
  if (!state.mesh || !state.image) throw new Error('choose a mesh and an image first');
  const c = pairs.toJSON().constraints;
  if (c.length < 3) throw new Error(`at least 3 pairs are needed (${c.length} so far)`);
  const params = form.values();
  if (live) params.outputs = LIVE_OUTPUTS;
  return { mesh: state.mesh.id, image: state.image.id, constraints: c, params };
}

// live: a re-run on an edit (LIVE_OUTPUTS); otherwise every artifact.
async function run(why, live = false) {
  clearTimeout(state.timer);
  let sub;
  try {
    sub = submission(live);
  } catch (e) {
    setStatus(e.message);
    return;
  }
  clearMessages();
  if (!state.ranOnce) state.reveal = true; // the first result: bring it into view
  state.ranOnce = true;
  const pairIds = pairs.list.map((p) => p.id);
  try {
    const job = await runner.submit(sub, why);
    state.pending = { id: job.id, pairIds };
  } catch (e) {
    state.shown = { pairIds };
    showError(e, 'submitting the job');
  }
}

function edited(what) {
  if (!state.ranOnce || !$('live').checked) return;
  clearTimeout(state.timer);
  state.timer = setTimeout(() => run(`${what} changed`, true), RERUN_PAUSE_MS);
}

async function finished(job) {
  const pairIds = state.pending && state.pending.id === job.id ? state.pending.pairIds : [];
  state.shown = { id: job.id, pairIds };
  if (job.status === 'failed') {
    const p = job.error || {};
    showError(new api.ApiError(0, p), `job ${job.id} failed${p.stage ? ` in ${p.stage}` : ''}`);
    markPointers(Array.isArray(p.errors) ? p.errors : []);
    return;
  }
  if (job.status !== 'succeeded') return;
  try {
    const has = (n) => (job.artifacts || []).some((a) => a.name === n);
    const report = await api.json(`/v1/jobs/${job.id}/artifacts/report.json`);
    state.report = report;
    runner.timings(report);
    showResult(job, report, pairs, pairIds);
    if (has('textured.glb')) {
      const stats = await meshView.setResult(await api.bytes(`/v1/jobs/${job.id}/artifacts/textured.glb`));
      showViewStats(stats, report);
      $('mesh-mode').disabled = false;
    }
    $('mesh-surface').disabled = !has('surface.ply');
    if ($('mesh-surface').checked) await showSurface(true);
    pairs.onChange('view');
    if (state.reveal) $('result').scrollIntoView({ block: 'start' });
    state.reveal = false;
    const cov = report.metrics && report.metrics.coverage;
    setStatus(`job ${job.id} succeeded${typeof cov === 'number' ? `: coverage ${(cov * 100).toFixed(1)} %` : ''}`);
  } catch (e) {
    showError(e, `reading job ${job.id}'s result`);
  }
}

async function showSurface(on) {
  if (!on || !state.shown || !state.shown.id) return meshView.setSurface(null);
  const img = state.image;
  if (img && img.width * img.height > 4e6) {
    setStatus('the surface has over 4 million vertices: download surface.ply to look at it');
    return;
  }
  try {
    meshView.setSurface(await api.bytes(`/v1/jobs/${state.shown.id}/artifacts/surface.ply`));
  } catch (e) {
    showError(e, 'reading surface.ply');
  }
}

// ---- wiring ----
function wire() {
  const key = $('api-key');
  key.value = api.apiKey();
  key.addEventListener('change', () => {
    api.setApiKey(key.value.trim());
    clearMessages();
    refreshLists();
  });
  for (const kind of ['mesh', 'image'])
    $(`${kind}-file`).addEventListener('change', (e) => {
      const f = e.target.files[0];
      e.target.value = ''; // so that choosing the same file again uploads it again
      if (f) uploadFile(kind, f);
    });
  for (const kind of ['mesh', 'image'])
    $(`${kind}-list`).addEventListener('change', (e) => {
      const o = e.target.selectedOptions[0];
      if (!o || !o.summary) return;
      (kind === 'mesh' ? loadMesh(o.summary) : loadImage(o.summary)).catch((err) => showError(err, `loading the ${kind}`));
    });
  $('mesh-reset').addEventListener('click', () => meshView.resetView());
  $('mesh-shading').addEventListener('change', (e) => meshView.setFlat(e.target.value === 'flat'));
  $('mesh-edges').addEventListener('change', (e) => meshView.setEdges(e.target.checked));
  $('mesh-mode').addEventListener('change', (e) => meshView.setMode(e.target.value));
  $('mesh-surface').addEventListener('change', (e) => showSurface(e.target.checked));
  $('image-fit').addEventListener('click', () => imageView.fit());
  $('image-in').addEventListener('click', () => imageView.zoomBy(1.5));
  $('image-out').addEventListener('click', () => imageView.zoomBy(1 / 1.5));
  $('run-button').addEventListener('click', () => run());
  document.addEventListener('run-every-output', () => run('every output'));
  $('pairs-file').addEventListener('change', async (e) => {
    const f = e.target.files[0];
    e.target.value = '';
    if (!f) return;
    try {
      pairs.load(JSON.parse(await f.text()));
    } catch (err) {
      showError(err, `reading ${f.name}`);
    }
  });
  $('pairs-save').addEventListener('click', () => {
    const blob = new Blob([JSON.stringify(pairs.toJSON(), null, 1) + '\n'], { type: 'application/json' });
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = 'constraints.json';
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  });
  $('pairs-clear').addEventListener('click', () => pairs.clear());
  document.addEventListener('keydown', (e) => {
    if (e.key === 'Escape') pairs.cancelPending();
    if ((e.key === 'Delete' || e.key === 'Backspace') && pairs.selected && e.target === document.body)
      pairs.remove(pairs.selected);
  });
  document.addEventListener('api-error', (e) => showError(e.detail, 'download'));
  // drop files anywhere: by pane, else by type (an image, a .json of pairs, or a mesh)
  for (const pane of [$('mesh-pane'), $('image-pane'), document.body]) {
    pane.addEventListener('dragover', (e) => {
      e.preventDefault();
      if (pane !== document.body) pane.classList.add('drop');
    });
    pane.addEventListener('dragleave', () => pane.classList.remove('drop'));
    pane.addEventListener('drop', async (e) => {
      e.preventDefault();
      e.stopPropagation();
      pane.classList.remove('drop');
      for (const f of e.dataTransfer.files) {
        if (/\.json$/i.test(f.name)) pairs.load(JSON.parse(await f.text()));
        else if (pane.id === 'image-pane' || (pane.id !== 'mesh-pane' && /^image\//.test(f.type))) uploadFile('image', f);
        else uploadFile('mesh', f);
      }
    });
  }
}

async function start() {
  wire();
  setStatus('ready: choose a mesh and an image');
  try {
    const doc = await api.json('/v1/openapi.json');
    const schemas = (doc.components && doc.components.schemas) || {};
    form.build(schemas.Params);
    if (schemas.Stage && Array.isArray(schemas.Stage.enum)) runner.setStages(schemas.Stage.enum.filter(Boolean));
  } catch (e) {
    form.build(null);
    showError(e, 'reading the API description');
  }
  refreshLists();
}

start();
