// Running jobs: POST /v1/jobs, a progress bar per SPEC section 5 stage from the job's
// Server-Sent Events, cancel. A newer submission supersedes the one running: its stream is
// dropped and the job cancelled (POST /v1/jobs/{id}/cancel), so only the latest edit's
// result is shown.

import * as api from './api.js';

export const STAGES = [
  'load', 'deform_initial', 'geodesics_mesh', 'geodesics_image',
  'matching', 'deform_final', 'uv', 'write',
];

export class Runner {
  constructor({ list, status, cancelButton, onDone, onError }) {
    this.list = list;
    this.status = status;
    this.cancelButton = cancelButton;
    this.onDone = onDone; // (job, submission) for a finished job (any final status)
    this.onError = onError; // (error)
    this.current = null; // {id, abort, submission, t0}
    this.stages = STAGES.slice();
    cancelButton.addEventListener('click', () => this.cancel());
    this.reset();
  }

  setStages(names) {
    if (Array.isArray(names) && names.length) this.stages = names.slice();
    this.reset();
  }

  reset() {
    this.rows = new Map();
    const items = this.stages.map((s) => {
      const li = document.createElement('li');
      li.dataset.stage = s;
      const name = document.createElement('span');
      name.textContent = s;
      const bar = document.createElement('span');
      bar.className = 'bar';
      bar.append(document.createElement('i'));
      const t = document.createElement('span');
      t.className = 't';
      li.append(name, bar, t);
      this.rows.set(s, li);
      return li;
    });
    this.list.replaceChildren(...items);
  }

  running() {
    return !!this.current;
  }

  // Submit `submission` ({mesh, image, constraints, params}); the older job is cancelled.
  async submit(submission, why) {
    const older = this.current;
    this.current = null;
    if (older) {
      older.abort.abort();
      api.call(`/v1/jobs/${older.id}/cancel`, { method: 'POST' }).catch(() => {});
    }
    this.reset();
    this.status.textContent = why ? `submitting (${why})…` : 'submitting…';
    const job = await api.json('/v1/jobs', {
      method: 'POST',
      body: JSON.stringify(submission),
      type: 'application/json',
    });
    const run = { id: job.id, abort: new AbortController(), submission, t0: performance.now() };
    this.current = run;
    this.cancelButton.disabled = false;
    this.show(job);
    this.follow(run).catch((e) => {
      if (e.name !== 'AbortError' && this.current === run) this.onError(e);
    });
    return job;
  }

  async follow(run) {
    let final = null;
    await api.events(
      `/v1/jobs/${run.id}/events`,
      (name, job) => {
        if (this.current !== run) return;
        if (name === 'done') final = job;
        this.show(job);
      },
      run.abort.signal,
    );
    if (this.current !== run) return;
    // the stream ended without its final event (a proxy cut it): read the job instead
    if (!final) final = await api.json(`/v1/jobs/${run.id}?wait=60`);
    if (!['succeeded', 'failed', 'canceled'].includes(final.status)) return this.follow(run);
    this.current = null;
    this.cancelButton.disabled = true;
    this.show(final);
    this.onDone(final, run.submission);
  }

  async cancel() {
    const run = this.current;
    if (!run) return;
    this.cancelButton.disabled = true;
    try {
      await api.call(`/v1/jobs/${run.id}/cancel`, { method: 'POST' });
      this.status.textContent = `job ${run.id}: cancelling…`;
    } catch (e) {
      if (e.status !== 409) this.onError(e); // 409: it finished meanwhile
    }
  }

  show(job) {
    const at = this.stages.indexOf(job.stage);
    const doneAll = job.status === 'succeeded';
    this.stages.forEach((s, i) => {
      const li = this.rows.get(s);
      const bar = li.querySelector('.bar i');
      li.classList.toggle('done', doneAll || (at >= 0 && i < at));
      li.classList.toggle('failed', job.status === 'failed' && i === at);
      if (doneAll || (at >= 0 && i < at)) bar.style.width = ''; // full, by the stylesheet
      else if (i === at) bar.style.width = `${Math.round((job.progress || 0) * 100)}%`;
      else bar.style.width = '0';
    });
    const where = job.stage ? ` · ${job.stage} ${Math.round((job.progress || 0) * 100)} %` : '';
    this.status.textContent = `job ${job.id}: ${job.status}${where}`;
  }

  // After a run: each stage's seconds from report.json, and the stages that did not run
  // (report.json stages_skipped): "kept" when their results were taken from the kept state
  // of an earlier run (after a change of ω or σ alone, every stage before deform_final),
  // "not needed" when nothing the job asked for reads them (the camera model's initial
  // deformation when initial.ply is not asked for, as on a re-run on an edit).
  timings(report) {
    const t = (report && report.timings) || {};
    const skipped = new Set((report && report.stages_skipped) || []);
    const why = (report && report.stages_skipped_reasons) || {};
    for (const s of this.stages) {
      const li = this.rows.get(s);
      const unneeded = skipped.has(s) && why[s] === 'not needed';
      li.classList.toggle('kept', skipped.has(s) && !unneeded);
      li.classList.toggle('unneeded', unneeded);
      if (skipped.has(s)) li.classList.remove('done');
      li.querySelector('.t').textContent = unneeded
        ? 'not needed'
        : skipped.has(s)
          ? 'kept'
          : typeof t[s] === 'number'
            ? seconds(t[s])
            : '';
      li.title = unneeded
        ? 'not run: nothing this job asked for reads it (the camera model needs no initial surface unless initial.ply is asked for)'
        : skipped.has(s)
          ? 'not recomputed: taken from the previous run on this mesh and image'
          : '';
    }
  }
}

export function seconds(s) {
  return s < 1 ? `${(s * 1000).toFixed(s < 0.01 ? 1 : 0)} ms` : `${s.toFixed(2)} s`;
}
