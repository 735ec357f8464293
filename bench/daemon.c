/*
 * bench/daemon.h: the moved-pin job through a real geomaskd. The daemon and the HTTP calls
 * are the integration tests' (tests/integration/gmd.h: the binary of this build, a free
 * loopback port, no API key on loopback, the daemon killed if this process dies, its temp
 * tree removed at exit); here the directory also goes as soon as the daemon has stopped.
 */
#define _DEFAULT_SOURCE /* timegm */
#include "daemon.h"

#include <stdarg.h>
#include <time.h>

#include <geomask/sink.h>

#include "api_params.h"
#include "gmd.h"
#include "util.h"

/* The first failure's message into out->error; returns 1. */
__attribute__((format(printf, 2, 3))) static int fail(bench_daemon_figures *out, const char *fmt,
                                                      ...)
{
    if (!out->error[0]) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(out->error, sizeof out->error, fmt, ap);
        va_end(ap);
    }
    return 1;
}

/* "2026-12-20T21:04:05.123Z" -> ms since the epoch; -1 when null or not a timestamp. */
static double stamp_ms(const json_t *v)
{
    const char *s = json_string_value(v);
    struct tm tm;
    int ms = 0;
    memset(&tm, 0, sizeof tm);
    if (!s || sscanf(s, "%d-%d-%dT%d:%d:%d.%dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
                     &tm.tm_min, &tm.tm_sec, &ms) != 7)
        return -1;
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    return (double)timegm(&tm) * 1e3 + ms;
}

static double realtime_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec * 1e3 + 1e-6 * (double)ts.tv_nsec;
}

/* The job body: the constraints, and the parameters that differ from the daemon's
 * defaults (what the web page sends: web/params.js values()); threads are the server's. */
static char *job_body(const char *mesh, const char *image, const gm_constraint *con, size_t k,
                      const gm_params *p)
{
    json_t *arr = json_array();
    for (size_t i = 0; i < k; i++)
        json_array_append_new(arr, json_pack("{s:I, s:[f, f]}", "vertex", (json_int_t)con[i].vertex,
                                             "pixel", con[i].x, con[i].y));
    gm_params def;
    gm_params_init(&def);
    json_t *mine = api_params_to_json(p), *dj = api_params_to_json(&def), *params = json_object();
    const char *key;
    json_t *v;
    json_object_foreach(mine, key, v)
    {
        if (strcmp(key, "threads") != 0 && !json_equal(v, json_object_get(dj, key)))
            json_object_set(params, key, v);
    }
    json_decref(mine);
    json_decref(dj);
    json_t *doc = json_pack("{s:s, s:s, s:o, s:o}", "mesh", mesh, "image", image, "constraints",
                            arr, "params", params);
    char *text = doc ? json_dumps(doc, JSON_COMPACT | JSON_REAL_PRECISION(17)) : NULL;
    json_decref(doc);
    return text;
}

/* GET a JSON document; NULL on failure. *seconds (optional) gets the request's time. */
static json_t *get_json(const gmd *d, const char *path, double *seconds)
{
    gmd_resp r;
    gmd_request(d, "GET", path, NULL, 0, &r);
    json_t *j = r.status == 200 && r.body ? json_loadb(r.body, r.len, 0, NULL) : NULL;
    if (seconds)
        *seconds = r.seconds;
    gmd_resp_free(&r);
    return j;
}

static double timing(const json_t *job, const char *stage)
{
    return json_number_value(json_object_get(json_object_get(job, "timings"), stage));
}

/* Submit, then long-poll until final. The job's final JSON (caller decrefs), or NULL. */
static json_t *run_job(gmd *d, const char *body, bench_daemon_job *j, bench_daemon_figures *out)
{
    memset(j, 0, sizeof *j);
    char id[40], path[128];
    double t0 = bench_now();
    if (gmd_submit(d, body, id) != 202) {
        fail(out, "POST /v1/jobs was not accepted (see above)");
        return NULL;
    }
    j->post = bench_now() - t0;
    snprintf(path, sizeof path, "/v1/jobs/%s?wait=30", id);
    json_t *job = NULL;
    const char *st = NULL;
    while (bench_now() - t0 < GMD_TIMEOUT_S) {
        json_decref(job);
        job = get_json(d, path, NULL);
        st = json_string_value(json_object_get(job, "status"));
        if (st && (!strcmp(st, "succeeded") || !strcmp(st, "failed") || !strcmp(st, "canceled")))
            break;
        if (!st && !gmd_alive(d))
            break;
        if (!st)
            gmd_sleep_ms(5);
    }
    j->wall = bench_now() - t0;
    double seen = realtime_ms();
    if (!st || strcmp(st, "succeeded") != 0) {
        fail(out, "a job did not succeed: %s", st ? st : "no answer");
        if (job) {
            char *text = json_dumps(json_object_get(job, "error"), JSON_COMPACT);
            fprintf(stderr, "bench daemon: job %s: %s: %.400s\n", id, st, text ? text : "");
            free(text);
        }
        json_decref(job);
        gmd_dump_log(d);
        return NULL;
    }
    double created = stamp_ms(json_object_get(job, "created_at")),
           started = stamp_ms(json_object_get(job, "started_at")),
           finished = stamp_ms(json_object_get(job, "finished_at"));
    j->queued = 1e-3 * (started - created);
    j->run = 1e-3 * (finished - started);
    j->seen = 1e-3 * (seen - finished);
    j->job_total = timing(job, "total");
    j->write = timing(job, "write");
    j->load = timing(job, "load");
    for (int s = 0; s < GM_STAGE_COUNT; s++)
        j->seconds[s] = timing(job, gm_stage_name((gm_stage)s));
    j->ok = 1;
    return job;
}

/* report.json's previous_used and stages_skipped, and the seconds to fetch it and
 * textured.glb (what the page reads after a run: web/app.js finished()). */
static void read_report(const gmd *d, const json_t *job, bench_daemon_job *j, double *fetch)
{
    const char *id = json_string_value(json_object_get(job, "id"));
    char path[160];
    double s1 = 0, s2 = 0;
    snprintf(path, sizeof path, "/v1/jobs/%s/artifacts/report.json", id ? id : "");
    json_t *rep = get_json(d, path, &s1);
    j->previous_used = json_is_true(json_object_get(rep, "previous_used"));
    size_t i;
    json_t *v;
    json_array_foreach(json_object_get(rep, "stages_skipped"), i, v)
    {
        for (int s = 0; s < GM_STAGE_COUNT; s++)
            if (json_string_value(v) && !strcmp(json_string_value(v), gm_stage_name((gm_stage)s)))
                j->skipped |= 1u << s;
    }
    json_decref(rep);
    gmd_resp r;
    snprintf(path, sizeof path, "/v1/jobs/%s/artifacts/textured.glb", id ? id : "");
    gmd_request(d, "GET", path, NULL, 0, &r);
    s2 = r.status == 200 ? r.seconds : 0;
    gmd_resp_free(&r);
    if (fetch)
        *fetch = s1 + s2;
}

static void artifact_names(const json_t *job, char *buf, size_t cap)
{
    size_t i, n = 0;
    json_t *a;
    buf[0] = 0;
    json_array_foreach(json_object_get(job, "artifacts"), i, a)
    {
        const char *name = json_string_value(json_object_get(a, "name"));
        if (name && n < cap)
            n += (size_t)snprintf(buf + n, cap - n, "%s%s", n ? " " : "", name);
    }
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Upload the mesh and the image; 0 or 1 with out->error set. */
static int upload(gmd *d, const bench_daemon_case *c, char mesh[65], char image[65],
                  bench_daemon_figures *out)
{
    size_t n = 0;
    unsigned char *b = bench_read_file(c->mesh_path, &n);
    long st = b ? gmd_upload(d, "/v1/meshes", b, n, mesh) : 0;
    free(b);
    if (st != 200 && st != 201)
        return fail(out, "uploading the mesh failed (%s)", c->mesh_path);
    gm_membuf png;
    memset(&png, 0, sizeof png);
    if (c->resampled) {
        gm_sink sink = gm_membuf_sink(&png);
        st = gm_image_write_png(c->resampled, &sink, NULL) == GM_OK
                 ? gmd_upload(d, "/v1/images", png.data, png.size, image)
                 : 0;
        gm_membuf_free(&png);
    } else {
        b = bench_read_file(c->image_path, &n);
        st = b ? gmd_upload(d, "/v1/images", b, n, image) : 0;
        free(b);
    }
    if (st != 200 && st != 201)
        return fail(out, "uploading the image failed (%s)", c->image_path);
    return 0;
}

/* The jobs on a running daemon: first, moved, then the pin moved on along the walk. */
static int jobs(gmd *d, const bench_daemon_case *c, bench_daemon_figures *out)
{
    char mesh[65], image[65];
    if (upload(d, c, mesh, image, out))
        return 1;
    char *first = job_body(mesh, image, c->first, c->k, c->params),
         *moved = job_body(mesh, image, c->moved, c->k, c->moved_params);
    int rc = 1;
    json_t *job = NULL;
    double walls[32];
    int n = 0;
    if (!first || !moved) {
        fail(out, "cannot build the job bodies");
        goto done;
    }
    if (!(job = run_job(d, first, &out->cold, out)))
        goto done;
    read_report(d, job, &out->cold, NULL);
    artifact_names(job, out->outputs, sizeof out->outputs);
    json_decref(job);
    if (!(job = run_job(d, moved, &out->moved, out)))
        goto done;
    read_report(d, job, &out->moved, &out->fetch);
    artifact_names(job, out->moved_outputs, sizeof out->moved_outputs);
    json_decref(job);
    job = NULL;
    walls[n++] = out->moved.wall;
    for (int r = 1; r <= c->repeats && n < 32; r++) {
        bench_daemon_job j;
        char *body = job_body(mesh, image, c->moved + (size_t)r * c->k, c->k, c->moved_params);
        if (!body) {
            fail(out, "cannot build the job bodies");
            goto done;
        }
        job = run_job(d, body, &j, out);
        free(body);
        if (!job)
            goto done;
        json_decref(job);
        job = NULL;
        walls[n++] = j.wall;
    }
    qsort(walls, (size_t)n, sizeof walls[0], cmp_double);
    out->n_moved = n;
    out->moved_min = walls[0];
    out->moved_median = n % 2 ? walls[n / 2] : 0.5 * (walls[n / 2 - 1] + walls[n / 2]);
    rc = 0;
done:
    free(first);
    free(moved);
    return rc;
}

int bench_daemon_moved_pin(const bench_daemon_case *c, bench_daemon_figures *out)
{
    memset(out, 0, sizeof *out);
    out->moved_median = out->moved_min = out->fetch = NAN;
    gm_params def;
    gm_params_init(&def);
    out->default_outputs = c->params->outputs == def.outputs;
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "daemon");
    char threads[16];
    snprintf(threads, sizeof threads, "%d", c->engine_threads);
    /* as deployed (info logging, two workers: gmd_spawn's), the engine threads the
     * in-process rows use */
    const char *args[] = {"--engine-threads", threads, "--log-level", "info", NULL};
    int rc = 1;
    if (gmd_start(&d, args) != 0)
        fail(out, "geomaskd did not start (the log is above)");
    else
        rc = jobs(&d, c, out);
    if (d.pid > 0 && gmd_stop(&d) != 0 && !rc)
        rc = fail(out, "geomaskd did not stop cleanly");
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", gmt_tmpdir());
    if (system(cmd) != 0)
        fprintf(stderr, "bench daemon: cannot remove %s\n", gmt_tmpdir());
    return rc;
}
