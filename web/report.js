// The result panel from a finished job and its report.json (SPEC sections 3 and 4): the
// model that ran, the metrics (every numeric entry of `metrics`, and of `metrics_matched`
// when the report has it), timings, cache use, the stages kept state made unnecessary,
// warnings, outlier constraints, and a download link per artifact. The report is read
// generically: members this page does not know are still shown, missing ones are skipped.

import * as api from './api.js';
import { seconds } from './runner.js';

const $ = (id) => document.getElementById(id);

// SPEC section 3, for the tooltips; fractions are shown as percentages.
const METRICS = {
  coverage: ['coverage', 'matched vertices / vertices that belong to a face', 'pct'],
  constraint_residual: ['constraint residual', 'max over user constraints of |p̂ − v| / diag'],
  fit_mean: ['fit, mean', 'distance from each matched vertex to the final surface at its match, / diag'],
  fit_p95: ['fit, 95th pct', 'as fit, mean: its 95th percentile'],
  uv_flipped: ['uv flipped', 'faces whose uv triangle is oriented against the majority', 'pct'],
  uv_degenerate: ['uv degenerate', 'faces with a zero-area uv triangle', 'pct'],
  conformal_mean: ['conformal, mean', 'σ1/σ2 of the 3D → uv map per triangle (1 = angles kept)'],
  conformal_p95: ['conformal, 95th pct', 'as conformal, mean: its 95th percentile'],
  area_p5: ['area, 5th pct', "a triangle's share of uv area over its share of 3D area"],
  area_p95: ['area, 95th pct', "a triangle's share of uv area over its share of 3D area"],
  cracks: ['cracks', 'edges whose uv length / 3D length exceeds 4 × the median', 'pct'],
  shared_pixels: ['shared pixels', 'pixels matched by more than one vertex', 'int'],
};

function fmt(v, kind) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return v === null ? '—' : String(v);
  if (kind === 'pct') return `${(v * 100).toFixed(v < 0.001 && v > 0 ? 3 : 1)} %`;
  if (kind === 'int' || Number.isInteger(v)) return String(v);
  return Math.abs(v) >= 1e-3 && Math.abs(v) < 1e4 ? v.toPrecision(4) : v.toExponential(2);
}

function li(text, cls) {
  const e = document.createElement('li');
  e.textContent = text;
  if (cls) e.className = cls;
  return e;
}

function metricsTable(report) {
  const all = report.metrics || {}, matched = report.metrics_matched;
  $('metrics-matched-head').hidden = !matched;
  const keys = Object.keys(all).filter((k) => typeof all[k] === 'number' || all[k] === null);
  const rows = keys.map((k) => {
    const [label, tip, kind] = METRICS[k] || [k.replace(/_/g, ' '), '', ''];
    const tr = document.createElement('tr');
    tr.dataset.metric = k;
    const a = document.createElement('td');
    a.textContent = label;
    if (tip) a.title = tip;
    const b = document.createElement('td');
    b.textContent = fmt(all[k], kind);
    tr.append(a, b);
    if (matched) {
      const c = document.createElement('td');
      c.textContent = fmt(matched[k], kind);
      tr.append(c);
    }
    return tr;
  });
  if (Array.isArray(all.mismatch_pairs)) {
    const tr = document.createElement('tr');
    tr.dataset.metric = 'mismatch_pairs';
    const a = document.createElement('td');
    a.textContent = 'mismatch pairs';
    a.title = 'constraint pairs whose distance ratio left mismatch_ratio (SPEC section 2.3)';
    const b = document.createElement('td');
    b.textContent = String(all.mismatch_pairs.length);
    tr.append(a, b);
    if (matched) tr.append(document.createElement('td'));
    rows.push(tr);
  }
  $('metrics').tBodies[0].replaceChildren(...rows);
}

function modelLine(report) {
  const m = report.model;
  if (!m || typeof m !== 'object') {
    $('result-model').textContent = '';
    return;
  }
  const figures = [];
  for (const [k, v] of Object.entries(m)) {
    if (k === 'used' || k === 'requested') continue;
    if (typeof v === 'number') figures.push(`${k.replace(/_/g, ' ')} ${fmt(v)}`);
    else if (v && typeof v === 'object' && !Array.isArray(v)) {
      // a camera that passed first leaves the isometry's spread as a lower bound (SPEC 2.7)
      const bound = (a) => a === 'spread' && v.spread_is_lower_bound === true;
      const inner = Object.entries(v)
        .filter(([, x]) => typeof x === 'number' || typeof x === 'string')
        .map(([a, x]) => `${a.replace(/_/g, ' ')} ${bound(a) ? '≥ ' : ''}${typeof x === 'number' ? fmt(x) : x}`);
      if (inner.length) figures.push(`${k}: ${inner.join(', ')}`);
    }
  }
  $('result-model').textContent = `Model: ${m.used || '?'}${m.requested ? ` (asked: ${m.requested})` : ''}`;
  $('result-model').title = figures.join('\n');
}

function runLine(job, report) {
  const parts = [];
  const t = report.timings || {};
  if (typeof t.total === 'number') parts.push(`ran in ${seconds(t.total)}`);
  const svc = report.service || {};
  if (typeof svc.queue_seconds === 'number') parts.push(`queued ${seconds(svc.queue_seconds)}`);
  const c = report.cache;
  const line = $('result-run');
  line.dataset.cacheHits = c && typeof c.hits === 'number' ? c.hits : '';
  if (c) parts.push(`cache: ${c.hits} hit${c.hits === 1 ? '' : 's'}, ${c.misses} miss${c.misses === 1 ? '' : 'es'}`);
  const reused = svc.from_cache
    ? Object.entries(svc.from_cache).filter(([, v]) => v === true).map(([k]) => k.replace(/_/g, ' '))
    : [];
  if (reused.length) parts.push(`reused: ${reused.join(', ')}`);
  const skipped = Array.isArray(report.stages_skipped) ? report.stages_skipped : [];
  const why = report.stages_skipped_reasons || {};
  const kept = skipped.filter((s) => why[s] !== 'not needed');
  const unneeded = skipped.filter((s) => why[s] === 'not needed');
  if (kept.length)
    parts.push(`kept state: ${kept.length} stage${kept.length === 1 ? '' : 's'} skipped (${kept.join(', ')})`);
  if (unneeded.length) parts.push(`not needed: ${unneeded.join(', ')}`);
  line.textContent = `Job ${job.id} ${parts.join(' · ')}`;
}

function downloads(job) {
  const items = (job.artifacts || []).map((a) => {
    const e = document.createElement('li');
    const link = document.createElement('a');
    link.href = a.url;
    link.textContent = a.name;
    link.download = a.name;
    link.addEventListener('click', (ev) => {
      if (!api.apiKey()) return; // a plain link works without a key
      ev.preventDefault();
      api.download(a.url, a.name).catch((err) => link.dispatchEvent(new CustomEvent('api-error', { bubbles: true, detail: err })));
    });
    e.append(link, ` ${(a.size / 1024).toFixed(a.size < 10240 ? 1 : 0)} KiB`);
    return e;
  });
  // a re-run on an edit leaves initial.ply out (app.js LIVE_OUTPUTS): offer it by a run
  // that makes every artifact
  if (!(job.artifacts || []).some((a) => a.name === 'initial.ply')) {
    const e = document.createElement('li');
    const b = document.createElement('button');
    b.type = 'button';
    b.id = 'make-initial';
    b.textContent = 'initial.ply';
    b.title = 'Not made by a re-run on an edit: run again with every artifact';
    b.addEventListener('click', () => b.dispatchEvent(new CustomEvent('run-every-output', { bubbles: true })));
    e.append(b, ' not made by a re-run on an edit: click to run again with every artifact');
    items.push(e);
  }
  $('downloads').replaceChildren(...items);
}

// Shows a finished job; `pairIds` are the ids of the pairs it was submitted with, in
// order, for marking its outlier constraints.
export function showResult(job, report, pairs, pairIds) {
  $('result-empty').hidden = true;
  $('result-body').hidden = false;
  modelLine(report);
  runLine(job, report);
  metricsTable(report);
  $('result-warnings').replaceChildren(...(report.warnings || []).map((w) => li(String(w))));
  pairs.outliers.clear();
  const outl = (report.outlier_constraints || []).map((o) => {
    const id = pairIds[o.constraint];
    if (id !== undefined) pairs.outliers.set(id, o);
    const n = pairs.indexOf(id) + 1;
    return li(
      `pair ${n > 0 ? n : o.constraint + 1} (vertex ${o.vertex}): distances disagree with ` +
        `${o.disagreeing} of ${o.compared} others${o.dropped ? ', dropped' : ', kept'}`,
    );
  });
  $('result-outliers').replaceChildren(...outl);
  downloads(job);
}

export function showViewStats(stats, report) {
  const m = (report && report.metrics) || {};
  if (!stats) {
    $('result-view').textContent = '';
    return;
  }
  const pct = (n, d) => (d ? `${((100 * n) / d).toFixed(2)} %` : '0 %');
  $('result-view').textContent =
    `Highlighted: ${stats.flipped} flipped triangles (${pct(stats.flipped, stats.triangles)}), ` +
    `${stats.cracks} crack edges (${pct(stats.cracks, stats.edges)})` +
    (typeof m.uv_flipped === 'number' ? ` — the report's uv flipped: ${fmt(m.uv_flipped, 'pct')}` : '');
}

export function clearResult() {
  $('result-empty').hidden = false;
  $('result-body').hidden = true;
}
