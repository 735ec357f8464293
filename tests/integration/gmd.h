/*
 * Integration-test helpers (header-only: tests/CMakeLists.txt builds each test_*.c alone and
 * links libcurl only into integration tests). Starts the real geomaskd from the build tree
 * on a free loopback port with a fresh data directory, waits for /readyz, and talks to it
 * with libcurl; makes test inputs from tests/support/synth.h (a bent image plane: mesh,
 * PNG and constraints with known answers).
 *
 * The daemon's stderr goes to <data>/daemon.log, printed when a test fails; the daemon is
 * killed if the test process dies (PR_SET_PDEATHSIG).
 */
#ifndef GM_TEST_GMD_H
#define GM_TEST_GMD_H

#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <curl/curl.h>
#include <jansson.h>

#include <geomask/image.h>
#include <geomask/mesh.h>
#include <geomask/sink.h>

#include "harness.h"
#include "synth.h"

#define GMD_BINARY GM_BINARY_DIR "/server/geomaskd"
/* Sanitizer builds run the engine 5-20x slower: be patient, never flaky. */
#define GMD_TIMEOUT_S 300.0

typedef struct gmd {
    pid_t pid;
    int port;
    char data[512];
    char base[64];
    char *argv[64];
    int argc;
    const char *const *env; /* NULL-terminated, applied in the child last: "NAME=value" sets,
                               "NAME" unsets (e.g. the OMP_THREAD_LIMIT set below) */
} gmd;

static inline double gmd_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static inline void gmd_sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* A port nobody listens on right now. */
static inline int gmd_free_port(void)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    int port = -1;
    if (fd >= 0 && bind(fd, (struct sockaddr *)&a, sizeof a) == 0 &&
        getsockname(fd, (struct sockaddr *)&a, &len) == 0)
        port = ntohs(a.sin_port);
    if (fd >= 0)
        close(fd);
    return port;
}

/* A fresh data directory under the test's temp dir. */
static inline void gmd_fresh_dir(gmd *d, const char *name)
{
    snprintf(d->data, sizeof d->data, "%s/%s", gmt_tmpdir(), name);
    char cmd[700];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", d->data);
    if (system(cmd) != 0)
        fprintf(stderr, "gmd: cannot clear %s\n", d->data);
    mkdir(d->data, 0755);
}

/* ---- HTTP ---- */

typedef struct gmd_resp {
    long status;
    char *body;
    size_t len;
    char headers[16384];
    size_t hlen;
    double seconds;
    curl_off_t uploaded; /* request body bytes curl sent */
    CURLcode rc;
} gmd_resp;

static inline size_t gmd_body_cb(char *p, size_t size, size_t n, void *user)
{
    gmd_resp *r = user;
    size_t add = size * n;
    char *nb = realloc(r->body, r->len + add + 1);
    if (!nb)
        return 0;
    memcpy(nb + r->len, p, add);
    r->body = nb;
    r->len += add;
    nb[r->len] = 0;
    return add;
}

static inline size_t gmd_header_cb(char *p, size_t size, size_t n, void *user)
{
    gmd_resp *r = user;
    size_t add = size * n;
    /* keep only the last response's headers (a 100 Continue comes first) */
    if (add > 5 && !strncmp(p, "HTTP/", 5))
        r->hlen = 0;
    if (r->hlen + add < sizeof r->headers) {
        memcpy(r->headers + r->hlen, p, add);
        r->hlen += add;
        r->headers[r->hlen] = 0;
    }
    return add;
}

static inline void gmd_resp_free(gmd_resp *r)
{
    free(r->body);
    memset(r, 0, sizeof *r);
}

/* Value of a response header (case-insensitive) into buf, or NULL. */
static inline const char *gmd_header(const gmd_resp *r, const char *name, char *buf, size_t cap)
{
    size_t nl = strlen(name);
    for (const char *line = r->headers; line && *line;) {
        const char *end = strstr(line, "\r\n");
        if (!end)
            break;
        if ((size_t)(end - line) > nl && !strncasecmp(line, name, nl) && line[nl] == ':') {
            const char *v = line + nl + 1;
            while (*v == ' ')
                v++;
            size_t vl = (size_t)(end - v);
            if (vl >= cap)
                vl = cap - 1;
            memcpy(buf, v, vl);
            buf[vl] = 0;
            return buf;
        }
        line = end + 2;
    }
    return NULL;
}

typedef struct gmd_opts {
    const char *const *headers; /* NULL-terminated "Name: value" */
    int chunked;                /* send the body with Transfer-Encoding: chunked */
    long timeout_ms;            /* 0: GMD_TIMEOUT_S */
} gmd_opts;

typedef struct gmd_reader {
    const unsigned char *p;
    size_t left;
} gmd_reader;

static inline size_t gmd_read_cb(char *buf, size_t size, size_t n, void *user)
{
    gmd_reader *rd = user;
    size_t take = size * n < rd->left ? size * n : rd->left;
    memcpy(buf, rd->p, take);
    rd->p += take;
    rd->left -= take;
    return take;
}

static inline int gmd_request_ex(const gmd *d, const char *method, const char *path,
                                 const void *body, size_t len, const gmd_opts *o, gmd_resp *r)
{
    memset(r, 0, sizeof *r);
    CURL *c = curl_easy_init();
    if (!c)
        return -1;
    char url[512];
    snprintf(url, sizeof url, "%s%s", d->base, path);
    struct curl_slist *hl = NULL;
    int typed = 0;
    for (const char *const *h = o && o->headers ? o->headers : NULL; h && *h; h++) {
        hl = curl_slist_append(hl, *h);
        typed |= !strncasecmp(*h, "Content-Type:", 13);
    }
    /* job bodies are JSON (the daemon answers 415 to curl's default form type) */
    if (!typed && !strcmp(method, "POST") && !strncmp(path, "/v1/jobs", 8))
        hl = curl_slist_append(hl, "Content-Type: application/json");
    gmd_reader rd = {body, len};
    curl_easy_setopt(c, CURLOPT_URL, url);
    curl_easy_setopt(c, CURLOPT_CUSTOMREQUEST, method);
    curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, gmd_body_cb);
    curl_easy_setopt(c, CURLOPT_WRITEDATA, r);
    curl_easy_setopt(c, CURLOPT_HEADERFUNCTION, gmd_header_cb);
    curl_easy_setopt(c, CURLOPT_HEADERDATA, r);
    curl_easy_setopt(c, CURLOPT_TIMEOUT_MS,
                     o && o->timeout_ms ? o->timeout_ms : (long)(GMD_TIMEOUT_S * 1000));
    curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
    if (!strcmp(method, "HEAD"))
        curl_easy_setopt(c, CURLOPT_NOBODY, 1L);
    if (body && o && o->chunked) {
        hl = curl_slist_append(hl, "Transfer-Encoding: chunked");
        curl_easy_setopt(c, CURLOPT_UPLOAD, 1L);
        curl_easy_setopt(c, CURLOPT_READFUNCTION, gmd_read_cb);
        curl_easy_setopt(c, CURLOPT_READDATA, &rd);
    } else if (body || !strcmp(method, "POST")) {
        curl_easy_setopt(c, CURLOPT_POSTFIELDS, body ? body : "");
        curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)len);
    }
    curl_easy_setopt(c, CURLOPT_HTTPHEADER, hl);
    double t0 = gmd_now();
    r->rc = curl_easy_perform(c);
    r->seconds = gmd_now() - t0;
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &r->status);
    curl_easy_getinfo(c, CURLINFO_SIZE_UPLOAD_T, &r->uploaded);
    curl_slist_free_all(hl);
    curl_easy_cleanup(c);
    return r->rc == CURLE_OK ? 0 : -1;
}

static inline int gmd_request(const gmd *d, const char *method, const char *path, const void *body,
                              size_t len, gmd_resp *r)
{
    return gmd_request_ex(d, method, path, body, len, NULL, r);
}

/* GET and parse the JSON body; NULL when not JSON. *status gets the HTTP status. */
static inline json_t *gmd_get_json(const gmd *d, const char *path, long *status)
{
    gmd_resp r;
    gmd_request(d, "GET", path, NULL, 0, &r);
    if (status)
        *status = r.status;
    json_t *j = r.body ? json_loadb(r.body, r.len, 0, NULL) : NULL;
    gmd_resp_free(&r);
    return j;
}

static inline json_t *gmd_resp_json(const gmd_resp *r)
{
    return r->body ? json_loadb(r->body, r->len, 0, NULL) : NULL;
}

/* The problem "type" of an answer, "" when it is none. */
static inline const char *gmd_problem_type(const gmd_resp *r, char *buf, size_t cap)
{
    buf[0] = 0;
    json_t *j = gmd_resp_json(r);
    const char *t = json_string_value(json_object_get(j, "type"));
    if (t)
        snprintf(buf, cap, "%s", t);
    json_decref(j);
    return buf;
}

/* ---- the daemon ---- */

/* Print the end of the daemon's log (called when a case fails). */
static inline void gmd_dump_log(const gmd *d)
{
    char cmd[700];
    snprintf(cmd, sizeof cmd, "tail -n 40 '%s/daemon.log' >&2", d->data);
    if (system(cmd) != 0)
        fprintf(stderr, "gmd: no log\n");
}

static inline int gmd_alive(gmd *d)
{
    if (d->pid <= 0)
        return 0;
    int status;
    pid_t p = waitpid(d->pid, &status, WNOHANG);
    if (p == d->pid) {
        d->pid = -1;
        return 0;
    }
    return 1;
}

/* Exec geomaskd with `extra` args (NULL-terminated); returns the pid. */
static inline pid_t gmd_spawn(gmd *d, const char *const *extra)
{
    d->argc = 0;
    d->argv[d->argc++] = (char *)GMD_BINARY;
    static char listen[64];
    snprintf(listen, sizeof listen, "127.0.0.1:%d", d->port);
    const char *base[] = {"--listen", listen,        "--data", d->data, "--workers",
                          "2",        "--log-level", "debug",  NULL};
    for (const char *const *a = base; *a; a++)
        d->argv[d->argc++] = (char *)*a;
    for (const char *const *a = extra; a && *a && d->argc < 62; a++)
        d->argv[d->argc++] = (char *)*a;
    d->argv[d->argc] = NULL;
    char log[600];
    snprintf(log, sizeof log, "%s/daemon.log", d->data);
    pid_t pid = fork();
    if (pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        /* as deployed (docs/SERVICE.md): the workers are the parallelism, not OpenMP's or
         * OpenBLAS's pools (which ThreadSanitizer cannot see into either) */
        setenv("OMP_NUM_THREADS", "1", 0);
        setenv("OMP_THREAD_LIMIT", "1", 0); /* CHOLMOD asks num_threads(4) explicitly */
        setenv("OPENBLAS_NUM_THREADS", "1", 0);
        for (const char *const *e = d->env; e && *e; e++) {
            const char *eq = strchr(*e, '=');
            char name[128];
            size_t n = eq ? (size_t)(eq - *e) : strlen(*e);
            snprintf(name, sizeof name, "%.*s", (int)n, *e);
            if (eq)
                setenv(name, eq + 1, 1);
            else
                unsetenv(name);
        }
        int fd = open(log, O_WRONLY | O_CREAT | O_APPEND, 0644);
        if (fd >= 0) {
            dup2(fd, STDERR_FILENO);
            dup2(fd, STDOUT_FILENO);
            close(fd);
        }
        execv(GMD_BINARY, d->argv);
        _exit(127);
    }
    return pid;
}

/* Wait until /readyz answers 200; 0, or -1 when the daemon died or timed out. */
static inline int gmd_wait_ready(gmd *d)
{
    double until = gmd_now() + GMD_TIMEOUT_S;
    while (gmd_now() < until) {
        if (!gmd_alive(d))
            return -1;
        gmd_resp r;
        gmd_opts o = {NULL, 0, 5000};
        gmd_request_ex(d, "GET", "/readyz", NULL, 0, &o, &r);
        long st = r.status;
        gmd_resp_free(&r);
        if (st == 200)
            return 0;
        gmd_sleep_ms(20);
    }
    return -1;
}

/* Run at exit before the temp tree goes (pg.h stops its cluster there). */
static void (*gmd_cleanup_hook)(void);

/* The temp tree goes at exit unless GMD_KEEP is set (failing cases print the log). */
static inline void gmd_atexit(void)
{
    if (gmd_cleanup_hook)
        gmd_cleanup_hook();
    if (getenv("GMD_KEEP"))
        return;
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", gmt_tmpdir());
    if (system(cmd) != 0)
        fprintf(stderr, "gmd: cannot remove %s\n", gmt_tmpdir());
}

/* Start on the port in d->port (0: pick one) with the data in d->data. 0 or -1. */
static inline int gmd_start(gmd *d, const char *const *extra)
{
    static int curl_ready;
    if (!curl_ready) {
        curl_global_init(CURL_GLOBAL_DEFAULT);
        atexit(gmd_atexit);
        curl_ready = 1;
    }
    if (!d->port)
        d->port = gmd_free_port();
    snprintf(d->base, sizeof d->base, "http://127.0.0.1:%d", d->port);
    d->pid = gmd_spawn(d, extra);
    if (d->pid < 0 || gmd_wait_ready(d)) {
        fprintf(stderr, "gmd: geomaskd did not become ready\n");
        gmd_dump_log(d);
        return -1;
    }
    return 0;
}

/* Wait for the process; its exit status (-1 killed by a signal, -2 timeout). */
static inline int gmd_wait_exit(gmd *d, double timeout_s)
{
    double until = gmd_now() + timeout_s;
    while (d->pid > 0 && gmd_now() < until) {
        int status;
        pid_t p = waitpid(d->pid, &status, WNOHANG);
        if (p == d->pid) {
            d->pid = -1;
            return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        }
        gmd_sleep_ms(10);
    }
    return d->pid > 0 ? -2 : -1;
}

/* SIGTERM and wait: the exit status (0 after a clean shutdown). */
static inline int gmd_stop(gmd *d)
{
    if (d->pid <= 0)
        return -1;
    kill(d->pid, SIGTERM);
    int rc = gmd_wait_exit(d, GMD_TIMEOUT_S);
    if (rc == -2) {
        kill(d->pid, SIGKILL);
        gmd_wait_exit(d, 10);
    }
    return rc;
}

static inline void gmd_kill9(gmd *d)
{
    if (d->pid > 0) {
        kill(d->pid, SIGKILL);
        gmd_wait_exit(d, 30);
    }
}

/* Run geomaskd to completion (modes such as --schema); stdout into *out (malloc'd). */
static inline int gmd_run_capture(const char *const *args, char **out)
{
    int fds[2];
    if (pipe(fds))
        return -1;
    pid_t pid = fork();
    if (pid == 0) {
        dup2(fds[1], STDOUT_FILENO);
        close(fds[0]);
        close(fds[1]);
        execv(GMD_BINARY, (char *const *)args);
        _exit(127);
    }
    close(fds[1]);
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    ssize_t k;
    while (buf && (k = read(fds[0], buf + n, cap - n - 1)) > 0) {
        n += (size_t)k;
        if (n + 1 == cap) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb)
                break;
            buf = nb;
        }
    }
    close(fds[0]);
    if (buf)
        buf[n] = 0;
    int status = 0;
    waitpid(pid, &status, 0);
    if (out)
        *out = buf;
    else
        free(buf);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* ---- test inputs ---- */

typedef struct gmd_case {
    gmt_synth s;
    char *obj; /* the mesh as OBJ text */
    size_t obj_len;
    gm_membuf png; /* the image as PNG */
    char mesh_id[65], image_id[65];
} gmd_case;

/* A cylinder-arc case: size² image, about `points` vertices (quads), k constraints. */
static inline int gmd_case_make(int64_t size, size_t points, size_t k, unsigned seed, gmd_case *c)
{
    memset(c, 0, sizeof *c);
    gmt_synth_params p = {GMT_CYLINDER, size, 1, k, points, 4.0, seed, 100.0};
    if (gmt_synth_make(&p, &c->s))
        return -1;
    size_t nv = gm_mesh_vertex_count(c->s.mesh), nf = gm_mesh_face_count(c->s.mesh);
    const double *pos = gm_mesh_positions(c->s.mesh);
    const uint32_t *off = gm_mesh_face_offsets(c->s.mesh), *idx = gm_mesh_face_indices(c->s.mesh);
    size_t cap = 64 + nv * 80 + nf * 64, n = 0;
    c->obj = malloc(cap);
    if (!c->obj)
        return -1;
    n += (size_t)snprintf(c->obj + n, cap - n, "# gmd test mesh\n");
    for (size_t v = 0; v < nv; v++)
        n += (size_t)snprintf(c->obj + n, cap - n, "v %.9g %.9g %.9g\n", pos[3 * v], pos[3 * v + 1],
                              pos[3 * v + 2]);
    for (size_t f = 0; f < nf; f++) {
        n += (size_t)snprintf(c->obj + n, cap - n, "f");
        for (uint32_t i = off[f]; i < off[f + 1]; i++)
            n += (size_t)snprintf(c->obj + n, cap - n, " %u", idx[i] + 1);
        n += (size_t)snprintf(c->obj + n, cap - n, "\n");
    }
    c->obj_len = n;
    gm_sink sink = gm_membuf_sink(&c->png);
    return gm_image_write_png(c->s.image, &sink, NULL) == GM_OK ? 0 : -1;
}

static inline void gmd_case_free(gmd_case *c)
{
    gmt_synth_free(&c->s);
    free(c->obj);
    gm_membuf_free(&c->png);
}

/* POST bytes to /v1/meshes or /v1/images; the id into id[65]; the HTTP status. */
static inline long gmd_upload(const gmd *d, const char *route, const void *data, size_t n,
                              char id[65])
{
    gmd_resp r;
    gmd_request(d, "POST", route, data, n, &r);
    json_t *j = gmd_resp_json(&r);
    const char *s = json_string_value(json_object_get(j, "id"));
    snprintf(id, 65, "%s", s ? s : "");
    json_decref(j);
    long st = r.status;
    gmd_resp_free(&r);
    return st;
}

/* Upload the case's mesh and image. 0 or -1. */
static inline int gmd_case_upload(const gmd *d, gmd_case *c)
{
    long a = gmd_upload(d, "/v1/meshes", c->obj, c->obj_len, c->mesh_id);
    long b = gmd_upload(d, "/v1/images", c->png.data, c->png.size, c->image_id);
    return (a == 200 || a == 201) && (b == 200 || b == 201) ? 0 : -1;
}

/* The body of a job submission with the case's constraints; `moved` >= 0 replaces that
 * constraint's vertex by `vertex`. Caller frees. */
/* Params for a job that must run long enough to be caught running (cancel, kill -9, a disk
 * filling up, the queue's limits): the paper's geodesic path with the direct solver. With
 * the defaults the synthetic cylinders take the isometric model and multigrid, and finish
 * before a test can act on them. */
#define GMD_SLOW "{\"model\": \"geodesic\", \"solver\": \"direct\"}"

static inline char *gmd_job_body(const gmd_case *c, long moved, int64_t vertex,
                                 const char *params_json)
{
    json_t *arr = json_array();
    for (size_t i = 0; i < c->s.k; i++) {
        const gm_constraint *q = &c->s.constraints[i];
        json_array_append_new(arr, json_pack("{s:I, s:[f, f]}", "vertex",
                                             (json_int_t)((long)i == moved ? vertex : q->vertex),
                                             "pixel", q->x, q->y));
    }
    json_t *doc =
        json_pack("{s:s, s:s, s:o}", "mesh", c->mesh_id, "image", c->image_id, "constraints", arr);
    if (params_json)
        json_object_set_new(doc, "params", json_loads(params_json, 0, NULL));
    char *text = json_dumps(doc, JSON_COMPACT | JSON_REAL_PRECISION(17));
    json_decref(doc);
    return text;
}

/* A vertex for moving constraint i: the n-th (n >= 1) vertex after it that lies on a face
 * and is no constraint's. */
static inline int64_t gmd_other_vertex(const gmd_case *c, size_t i, int n)
{
    size_t nv = gm_mesh_vertex_count(c->s.mesh);
    int64_t v = c->s.constraints[i].vertex;
    while (n > 0) {
        v = (v + 1) % (int64_t)nv;
        int used = !gm_mesh_vertex_in_face(c->s.mesh, (size_t)v);
        for (size_t q = 0; q < c->s.k && !used; q++)
            used = c->s.constraints[q].vertex == v;
        if (!used)
            n--;
    }
    return v;
}

/* POST /v1/jobs; the job id into id[40]; the HTTP status. */
static inline long gmd_submit(const gmd *d, const char *body, char id[40])
{
    gmd_resp r;
    gmd_request(d, "POST", "/v1/jobs", body, strlen(body), &r);
    json_t *j = gmd_resp_json(&r);
    const char *s = json_string_value(json_object_get(j, "id"));
    snprintf(id, 40, "%s", s ? s : "");
    if (r.status != 202)
        fprintf(stderr, "gmd: submit -> %ld %.300s\n", r.status, r.body ? r.body : "");
    json_decref(j);
    long st = r.status;
    gmd_resp_free(&r);
    return st;
}

/* Long-poll the job until it is finished (or the timeout); its final JSON (caller decrefs). */
static inline json_t *gmd_wait_job(gmd *d, const char *id)
{
    double until = gmd_now() + GMD_TIMEOUT_S;
    char path[512];
    snprintf(path, sizeof path, "/v1/jobs/%.200s?wait=30", id);
    while (gmd_now() < until) {
        json_t *j = gmd_get_json(d, path, NULL);
        const char *st = json_string_value(json_object_get(j, "status"));
        if (st && (!strcmp(st, "succeeded") || !strcmp(st, "failed") || !strcmp(st, "canceled")))
            return j;
        json_decref(j);
        if (!st && !gmd_alive(d))
            return NULL; /* the daemon died: the test fails now, not at the timeout */
        if (!st)
            gmd_sleep_ms(50);
    }
    return NULL;
}

/* Poll until the job's status is `want` (10 ms steps); 0, or -1 when it went past it. */
static inline int gmd_wait_status(gmd *d, const char *id, const char *want)
{
    double until = gmd_now() + GMD_TIMEOUT_S;
    char path[512];
    snprintf(path, sizeof path, "/v1/jobs/%.200s", id);
    while (gmd_now() < until) {
        json_t *j = gmd_get_json(d, path, NULL);
        const char *st = json_string_value(json_object_get(j, "status"));
        int hit = st && !strcmp(st, want);
        int past =
            st && (!strcmp(st, "succeeded") || !strcmp(st, "failed") || !strcmp(st, "canceled"));
        json_decref(j);
        if (hit)
            return 0;
        if (past || (!st && !gmd_alive(d)))
            return -1;
        gmd_sleep_ms(10);
    }
    return -1;
}

/* Files under dir (recursive), for "nothing left behind" checks. */
static inline long gmd_count_files(const char *dir)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "find '%s' -type f 2>/dev/null | wc -l", dir);
    FILE *p = popen(cmd, "r");
    long n = -1;
    if (p) {
        if (fscanf(p, "%ld", &n) != 1)
            n = -1;
        pclose(p);
    }
    return n;
}

/* Send raw request bytes on a new connection and read the answer until the server closes
 * or `timeout_ms` passes; the bytes read into out[cap] (NUL-terminated), their count, or -1
 * when no connection could be made. For framing that libcurl would not send. */
static inline long gmd_raw(const gmd *d, const char *req, size_t len, char *out, size_t cap,
                           int timeout_ms)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)d->port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a) != 0) {
        if (fd >= 0)
            close(fd);
        return -1;
    }
    if (send(fd, req, len, MSG_NOSIGNAL) < 0) {
        close(fd);
        return -1;
    }
    size_t n = 0;
    double until = gmd_now() + timeout_ms / 1000.0;
    while (n + 1 < cap && gmd_now() < until) {
        struct pollfd p = {fd, POLLIN, 0};
        if (poll(&p, 1, 50) <= 0)
            continue;
        ssize_t k = recv(fd, out + n, cap - 1 - n, 0);
        if (k <= 0)
            break;
        n += (size_t)k;
    }
    out[n] = 0;
    close(fd);
    return (long)n;
}

/* A stored file changed by one digit, its length kept (the first '3' after byte 20 becomes
 * '4'): what a tampered blob looks like. 0, or -1 when the file cannot be read, has no such
 * digit or cannot be written back. */
static inline int gmd_tamper_digit(const char *path)
{
    size_t n = 0;
    unsigned char *bytes = gmt_read_file(path, &n);
    unsigned char *digit = bytes && n > 20 ? memchr(bytes + 20, '3', n - 20) : NULL;
    int ok = digit != NULL;
    if (digit)
        *digit = '4';
    FILE *f = ok ? fopen(path, "wb") : NULL;
    ok = f && fwrite(bytes, 1, n, f) == n;
    if (f && fclose(f) != 0)
        ok = 0;
    free(bytes);
    return ok ? 0 : -1;
}

#endif
