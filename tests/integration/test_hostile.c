/*
 * Hostile input and bad days (issue 13), against the real daemon: every error body is valid
 * problem+json whatever bytes came in; a job's wrong members are all reported at once;
 * ranges are checked where inputs enter; request framing two parsers could read apart is
 * refused before the body; duplicated vertices are warned about and can be welded; stored
 * bytes are verified (a tampered blob is a 500, quarantined, never served); memory
 * admission refuses a job that cannot fit and makes running jobs wait for memory; a full
 * disk answers 507 with Retry-After and /readyz fails below min_free_space (on a small
 * tmpfs, as root: skipped, saying why, otherwise).
 */
#include <dirent.h>
#include <sys/mount.h>

#include <geomask/pipeline.h>

#include "gmd.h"

static gmd d;
static gmd_case c;

/* The answer is a problem document: valid JSON whose status is the HTTP status. */
static json_t *problem(const gmd_resp *r, long status, const char *slug)
{
    CHECK_MSG(r->status == status, "status %ld, want %ld: %.300s", r->status, status,
              r->body ? r->body : "");
    char ct[128];
    CHECK_STR_EQ(gmd_header(r, "Content-Type", ct, sizeof ct), "application/problem+json");
    json_t *j = gmd_resp_json(r);
    CHECK_MSG(j != NULL, "not JSON (%zu bytes): %.200s", r->len, r->body ? r->body : "");
    CHECK_EQ_INT(json_integer_value(json_object_get(j, "status")), status);
    if (slug) {
        char want[128];
        snprintf(want, sizeof want, "urn:geomask:problem:%s", slug);
        CHECK_STR_EQ(json_string_value(json_object_get(j, "type")), want);
    }
    return j;
}

static int has_pointer(json_t *j, const char *ptr)
{
    size_t i;
    json_t *e;
    json_array_foreach(json_object_get(j, "errors"), i, e)
    {
        const char *p = json_string_value(json_object_get(e, "pointer"));
        if (p && !strcmp(p, ptr))
            return 1;
    }
    return 0;
}

static void test_start(void)
{
    gmd_fresh_dir(&d, "hostile");
    CHECK(gmd_case_make(64, 500, 5, 7, &c) == 0);
    const char *args[] = {"--workers", "1", NULL};
    CHECK(gmd_start(&d, args) == 0);
    CHECK(gmd_case_upload(&d, &c) == 0);
}

/* Item 5: invalid UTF-8 in the path, a key cut inside a character, bytes in a body. */
static void test_problem_bodies_valid(void)
{
    char key[200] = "/v1/jobs/";
    memset(key + 9, 'a', 79);
    strcpy(key + 88, "%C3%A9");
    static const char *const paths[] = {"/v1/jobs/%ff%fe", "/%ff%fe/%c0%80", "/v1/meshes/%ed%a0%80",
                                        NULL};
    for (int i = 0; paths[i]; i++) {
        gmd_resp r;
        gmd_request(&d, "GET", paths[i], NULL, 0, &r);
        json_decref(problem(&r, 404, "not-found"));
        gmd_resp_free(&r);
    }
    gmd_resp r;
    gmd_request(&d, "GET", key, NULL, 0, &r);
    CHECK(r.status >= 400);
    json_decref(problem(&r, r.status, NULL));
    gmd_resp_free(&r);
    /* a member name with bytes that are no UTF-8 */
    const char body[] = "{\"mesh\": \"x\", \"\xff\xfe\": 1}";
    gmd_request(&d, "POST", "/v1/jobs", body, sizeof body - 1, &r);
    json_decref(problem(&r, 400, "invalid-json"));
    gmd_resp_free(&r);
    char idem[] = "Idempotency-Key: \xc3";
    const char *h[] = {idem, NULL};
    gmd_opts o = {h, 0, 0};
    char *job = gmd_job_body(&c, -1, 0, NULL);
    gmd_request_ex(&d, "POST", "/v1/jobs", job, strlen(job), &o, &r);
    json_decref(problem(&r, 422, "validation"));
    gmd_resp_free(&r);
    free(job);
}

/* Issue 12 item 5: every wrong member at once, each with its pointer. */
static void test_all_errors_at_once(void)
{
    char body[768];
    snprintf(body, sizeof body,
             "{\"mesh\": \"abc\", \"image\": \"%s\", \"constraints\": [{\"vertex\": 0, \"pixel\": "
             "[1, 1]}, {\"vertex\": 1, \"pixel\": [5, 1]}, {\"vertex\": 2, \"pixel\": [1, 5]}], "
             "\"params\": {\"omega\": -1, \"sigma\": -2, \"geodesics\": \"dijkstra\", \"solver\": "
             "\"fast\", \"model\": 3, \"uv_solve\": \"lscm\", \"weld\": \"yes\"}, \"extra\": 1}",
             c.image_id);
    gmd_resp r;
    gmd_request(&d, "POST", "/v1/jobs", body, strlen(body), &r);
    json_t *j = problem(&r, 422, "validation");
    /* the parameters of issues 8, 9 and 13 (solver, model, uv_solve, weld) as well */
    static const char *const want[] = {
        "/mesh",          "/params/omega", "/params/sigma",    "/params/geodesics",
        "/params/solver", "/params/model", "/params/uv_solve", "/params/weld",
        "/extra"};
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++)
        CHECK_MSG(has_pointer(j, want[i]), "no %s in %.900s", want[i], r.body);
    CHECK_EQ_INT(json_array_size(json_object_get(j, "errors")), 9);
    CHECK(strstr(json_string_value(json_object_get(j, "detail")), "8 more") != NULL);
    json_decref(j);
    gmd_resp_free(&r);
}

/* Item 6: values that passed and failed later are refused where they enter. */
static void test_ranges_at_entry(void)
{
    static const char *const params[][2] = {{"{\"threshold\": 1e308}", "/params/threshold"},
                                            {"{\"omega\": 1e308}", "/params/omega"},
                                            {"{\"sigma\": 1e308}", "/params/sigma"},
                                            {"{\"heat_time\": 1e300}", "/params/heat_time"},
                                            {"{\"grid_step\": 17}", "/params/grid_step"}};
    for (size_t i = 0; i < sizeof params / sizeof params[0]; i++) {
        char *body = gmd_job_body(&c, -1, 0, params[i][0]);
        gmd_resp r;
        gmd_request(&d, "POST", "/v1/jobs", body, strlen(body), &r);
        json_t *j = problem(&r, 422, "validation");
        CHECK_MSG(has_pointer(j, params[i][1]), "%s: %.300s", params[i][0], r.body);
        json_decref(j);
        gmd_resp_free(&r);
        free(body);
    }
    /* a 1 x 1 and a 2 x 40 image: stored, they would fail every job */
    int64_t sizes[2][2] = {{1, 1}, {2, 40}};
    for (int i = 0; i < 2; i++) {
        gm_image *img = gmt_test_image(sizes[i][0], sizes[i][1]);
        gm_membuf png;
        memset(&png, 0, sizeof png);
        gm_sink sink = gm_membuf_sink(&png);
        CHECK(img && gm_image_write_png(img, &sink, NULL) == GM_OK);
        gmd_resp r;
        gmd_request(&d, "POST", "/v1/images", png.data, png.size, &r);
        json_decref(problem(&r, 422, "unsupported-input"));
        gmd_resp_free(&r);
        gm_membuf_free(&png);
        gm_image_free(img);
    }
}

/* Item 7: framing refused before the body, as problem+json; non-JSON job bodies 415. */
static void test_framing(void)
{
    char out[8192];
    static const char *const reqs[] = {
        "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        "Content-Length: 1\r\nContent-Length: 5\r\n\r\n{}{}{",
        "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 5\r\n\r\n{}{}{",
        "POST /v1/meshes HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n\r\nabc",
        "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nTransfer-Encoding: chunked\r\n"
        "\r\n2\r\n{}\r\n0\r\n\r\n",
    };
    for (size_t i = 0; i < sizeof reqs / sizeof reqs[0]; i++) {
        double t0 = gmd_now();
        long n = gmd_raw(&d, reqs[i], strlen(reqs[i]), out, sizeof out, 5000);
        double dt = gmd_now() - t0;
        CHECK_MSG(n > 0 && !strncmp(out, "HTTP/1.1 400", 12), "request %zu: %.200s", i, out);
        CHECK_MSG(strstr(out, "application/problem+json") && strstr(out, "invalid-request"),
                  "request %zu: %.400s", i, out);
        CHECK_MSG(dt < 3.0, "request %zu answered after %.1f s", i, dt);
        /* one status line: nothing after our answer on this connection */
        CHECK_MSG(!strstr(out + 12, "HTTP/1."), "request %zu: two answers: %.600s", i, out);
    }
    static const char *const types[] = {"Content-Type: text/plain",
                                        "Content-Type: application/x-www-form-urlencoded"};
    for (int i = 0; i < 2; i++) {
        const char *h[] = {types[i], NULL};
        gmd_opts o = {h, 0, 0};
        char *body = gmd_job_body(&c, -1, 0, NULL);
        gmd_resp r;
        gmd_request_ex(&d, "POST", "/v1/jobs", body, strlen(body), &o, &r);
        json_decref(problem(&r, 415, "unsupported-media-type"));
        gmd_resp_free(&r);
        free(body);
    }
    const char *h[] = {"Content-Type: application/json; charset=utf-8", NULL};
    gmd_opts o = {h, 0, 0};
    char *body = gmd_job_body(&c, -1, 0, "{\"outputs\": [\"report.json\"]}");
    gmd_resp r;
    gmd_request_ex(&d, "POST", "/v1/jobs", body, strlen(body), &o, &r);
    CHECK_MSG(r.status == 202, "%ld %.300s", r.status, r.body);
    gmd_resp_free(&r);
    free(body);
}

/* The case's mesh with every face on its own copies of its corners (the first use of a
 * vertex keeps it, so the constraints stay valid), as OBJ. */
static char *soup_obj(size_t *len)
{
    const gm_mesh *m = c.s.mesh;
    size_t nv = gm_mesh_vertex_count(m), nf = gm_mesh_face_count(m);
    const double *pos = gm_mesh_positions(m);
    const uint32_t *off = gm_mesh_face_offsets(m), *idx = gm_mesh_face_indices(m);
    size_t cap = 64 + (nv + off[nf]) * 80 + nf * 64, n = 0;
    char *obj = malloc(cap);
    unsigned char *used = calloc(nv, 1);
    uint32_t next = (uint32_t)nv;
    for (size_t v = 0; v < nv; v++)
        n += (size_t)snprintf(obj + n, cap - n, "v %.17g %.17g %.17g\n", pos[3 * v], pos[3 * v + 1],
                              pos[3 * v + 2]);
    for (size_t f = 0; f < nf; f++) {
        uint32_t corner[64];
        for (uint32_t i = off[f]; i < off[f + 1] && i - off[f] < 64; i++) {
            uint32_t v = idx[i];
            if (!used[v]) {
                used[v] = 1;
                corner[i - off[f]] = v;
                continue;
            }
            n += (size_t)snprintf(obj + n, cap - n, "v %.17g %.17g %.17g\n", pos[3 * v],
                                  pos[3 * v + 1], pos[3 * v + 2]);
            corner[i - off[f]] = next++;
        }
        n += (size_t)snprintf(obj + n, cap - n, "f");
        for (uint32_t i = 0; i < off[f + 1] - off[f]; i++)
            n += (size_t)snprintf(obj + n, cap - n, " %u", corner[i] + 1);
        n += (size_t)snprintf(obj + n, cap - n, "\n");
    }
    free(used);
    *len = n;
    return obj;
}

static double coverage_of(const char *id)
{
    json_t *j = gmd_wait_job(&d, id);
    CHECK_STR_EQ(json_string_value(json_object_get(j, "status")), "succeeded");
    json_t *m = json_object_get(json_object_get(j, "metrics"), "metrics");
    double cov = json_number_value(json_object_get(m, "coverage"));
    json_decref(j);
    return cov;
}

/* Item 9: duplicated vertices are warned about at upload; params.weld joins them. */
static void test_duplicate_vertices(void)
{
    size_t n = 0;
    char *obj = soup_obj(&n);
    gmd_resp r;
    gmd_request(&d, "POST", "/v1/meshes", obj, n, &r);
    CHECK_EQ_INT(r.status, 201);
    json_t *j = gmd_resp_json(&r);
    CHECK(json_integer_value(json_object_get(j, "duplicate_vertices")) > 0);
    json_t *w0 = json_array_get(json_object_get(j, "warnings"), 0);
    CHECK_MSG(w0 && strstr(json_string_value(w0), "share a position"), "%.400s", r.body);
    gmd_case soup = c;
    snprintf(soup.mesh_id, sizeof soup.mesh_id, "%s", json_string_value(json_object_get(j, "id")));
    json_decref(j);
    gmd_resp_free(&r);
    free(obj);
    char id1[40], id2[40];
    char *plain = gmd_job_body(&soup, -1, 0, NULL);
    char *welded = gmd_job_body(&soup, -1, 0, "{\"weld\": true}");
    CHECK_EQ_INT(gmd_submit(&d, plain, id1), 202);
    CHECK_EQ_INT(gmd_submit(&d, welded, id2), 202);
    double without = coverage_of(id1), with = coverage_of(id2);
    CHECK_MSG(with > 0.9 && with > without + 0.3, "coverage %.3f welded, %.3f not", with, without);
    free(plain);
    free(welded);
}

/* The path of blob `hex` under the daemon's data directory. */
static void blob_path(const gmd *dd, const char *hex, char *out, size_t cap)
{
    snprintf(out, cap, "%s/blobs/sha256/%.2s/%s", dd->data, hex, hex + 2);
}

/* Change one bit of a stored file in place (same size, a new mtime). */
static void flip_bit(const char *path, off_t at)
{
    int fd = open(path, O_RDWR);
    char b = 0;
    CHECK(fd >= 0 && pread(fd, &b, 1, at) == 1);
    b ^= 1;
    CHECK(pwrite(fd, &b, 1, at) == 1);
    if (fd >= 0)
        close(fd);
}

static long quarantined_files(void)
{
    char dir[700];
    snprintf(dir, sizeof dir, "%s/quarantine", d.data);
    return gmd_count_files(dir);
}

/* Item 3: stored bytes are verified before they are used or served. */
static void test_blobs_verified(void)
{
    /* a new mesh (not in the daemon's memory yet) changed by one digit, same length */
    gmd_case m2;
    CHECK(gmd_case_make(64, 400, 5, 11, &m2) == 0);
    char id[65], path[900];
    CHECK(gmd_upload(&d, "/v1/meshes", m2.obj, m2.obj_len, id) == 201);
    snprintf(m2.image_id, sizeof m2.image_id, "%s", c.image_id);
    snprintf(m2.mesh_id, sizeof m2.mesh_id, "%s", id);
    blob_path(&d, id, path, sizeof path);
    CHECK(gmd_tamper_digit(path) == 0);
    char *body = gmd_job_body(&m2, -1, 0, NULL);
    gmd_resp r;
    gmd_request(&d, "POST", "/v1/jobs", body, strlen(body), &r);
    json_t *j = problem(&r, 500, "storage-error");
    const char *detail = json_string_value(json_object_get(j, "detail"));
    CHECK_MSG(strstr(detail, "integrity") && !strchr(detail, '/'), "%s", detail);
    json_decref(j);
    gmd_resp_free(&r);
    CHECK_EQ_INT(quarantined_files(), 1);
    CHECK(access(path, F_OK) != 0);
    /* uploading the same bytes again restores the blob */
    CHECK_EQ_INT(gmd_upload(&d, "/v1/meshes", m2.obj, m2.obj_len, id), 200);
    char jid[40];
    CHECK_EQ_INT(gmd_submit(&d, body, jid), 202);
    json_t *done = gmd_wait_job(&d, jid);
    CHECK_STR_EQ(json_string_value(json_object_get(done, "status")), "succeeded");
    /* an artifact with a flipped byte is never served under its digest */
    const char *sha = NULL;
    size_t i;
    json_t *a;
    json_array_foreach(json_object_get(done, "artifacts"), i, a)
    {
        if (!strcmp(json_string_value(json_object_get(a, "name")), "textured.obj"))
            sha = json_string_value(json_object_get(a, "sha256"));
    }
    CHECK(sha != NULL);
    char apath[300];
    snprintf(apath, sizeof apath, "/v1/jobs/%s/artifacts/textured.obj", jid);
    gmd_request(&d, "GET", apath, NULL, 0, &r);
    CHECK_EQ_INT(r.status, 200);
    gmd_resp_free(&r);
    if (sha) {
        blob_path(&d, sha, path, sizeof path);
        flip_bit(path, 10);
    }
    gmd_request(&d, "GET", apath, NULL, 0, &r);
    j = problem(&r, 500, "storage-error");
    json_decref(j);
    gmd_resp_free(&r);
    CHECK_EQ_INT(quarantined_files(), 2);
    /* a blob that is gone: 404, and no server path in the answer */
    gmd_request(&d, "GET", apath, NULL, 0, &r);
    j = problem(&r, 404, "not-found");
    CHECK_MSG(!strstr(r.body, d.data) && !strstr(r.body, "/blobs/"), "%s", r.body);
    json_decref(j);
    gmd_resp_free(&r);
    /* an upload's bytes (GET .../content, the page's "earlier upload") likewise: served as
     * sent while they match their id, never once they do not */
    char cpath[120];
    snprintf(cpath, sizeof cpath, "/v1/meshes/%s/content", id);
    gmd_request(&d, "GET", cpath, NULL, 0, &r);
    CHECK_EQ_INT(r.status, 200);
    CHECK(r.body && r.len == m2.obj_len && !memcmp(r.body, m2.obj, m2.obj_len));
    gmd_resp_free(&r);
    blob_path(&d, id, path, sizeof path);
    flip_bit(path, 5);
    gmd_request(&d, "GET", cpath, NULL, 0, &r);
    j = problem(&r, 500, "storage-error");
    json_decref(j);
    gmd_resp_free(&r);
    /* moved aside, beside the copy of the same digest quarantined above */
    CHECK(access(path, F_OK) != 0);
    CHECK_EQ_INT(quarantined_files(), 3);
    gmd_request(&d, "GET", "/metrics", NULL, 0, &r);
    CHECK(r.body && strstr(r.body, "geomaskd_blobs_quarantined_total 3"));
    gmd_resp_free(&r);
    json_decref(done);
    free(body);
    gmd_case_free(&m2);
}

static void test_stop(void)
{
    CHECK_EQ_INT(gmd_stop(&d), 0);
}

/* Item 1: a job whose estimate exceeds max_job_memory is refused with the estimate; two jobs
 * that fit one at a time run one at a time. */
static void test_memory_admission(void)
{
    gmd m;
    memset(&m, 0, sizeof m);
    gmd_fresh_dir(&m, "memory");
    gmd_case big;
    CHECK(gmd_case_make(160, 600, 6, 5, &big) == 0);
    gm_memory_estimate e;
    gm_params p;
    gm_params_init(&p);
    gm_estimate_memory(big.s.mesh, big.s.width, big.s.height, big.s.k, &p, &e);
    int64_t one = e.inputs + e.run;
    char budget[32];
    snprintf(budget, sizeof budget, "%lld", (long long)(one + one / 2)); /* one fits, two not */
    const char *args[] = {"--workers", "2", "--max-job-memory", budget, NULL};
    CHECK(gmd_start(&m, args) == 0);
    CHECK(gmd_case_upload(&m, &big) == 0);
    char id1[40], id2[40];
    char *body = gmd_job_body(&big, -1, 0, NULL);
    char *body2 = gmd_job_body(&big, -1, 0, "{\"sigma\": 0.5}");
    CHECK_EQ_INT(gmd_submit(&m, body, id1), 202);
    CHECK_EQ_INT(gmd_submit(&m, body2, id2), 202);
    json_t *j1 = gmd_wait_job(&m, id1), *j2 = gmd_wait_job(&m, id2);
    CHECK_STR_EQ(json_string_value(json_object_get(j1, "status")), "succeeded");
    CHECK_STR_EQ(json_string_value(json_object_get(j2, "status")), "succeeded");
    json_decref(j1);
    json_decref(j2);
    char logp[700], *log = NULL;
    snprintf(logp, sizeof logp, "%s/daemon.log", m.data);
    size_t n = 0;
    log = (char *)gmt_read_file(logp, &n);
    CHECK_MSG(log && strstr(log, "job waited for memory"), "the second job did not wait");
    free(log);
    gmd_resp r;
    char want[96];
    snprintf(want, sizeof want, "geomaskd_memory_budget_bytes %s", budget);
    /* a worker gives its share back just after it records the outcome */
    int released = 0;
    for (int t = 0; t < 100 && !released; t++) {
        gmd_request(&m, "GET", "/metrics", NULL, 0, &r);
        CHECK(r.body && strstr(r.body, want));
        released = r.body && strstr(r.body, "geomaskd_memory_reserved_bytes 0\n");
        gmd_resp_free(&r);
        if (!released)
            gmd_sleep_ms(20);
    }
    CHECK(released);
    CHECK_EQ_INT(gmd_stop(&m), 0);
    /* a budget below the job: refused at submission with the estimate */
    snprintf(budget, sizeof budget, "%lld", (long long)(one / 2));
    CHECK(gmd_start(&m, args) == 0);
    gmd_request(&m, "POST", "/v1/jobs", body, strlen(body), &r);
    json_t *j = problem(&r, 422, "limit-exceeded");
    const char *detail = json_string_value(json_object_get(j, "detail"));
    CHECK_MSG(strstr(detail, "GiB of memory") && strstr(detail, "max_job_memory"), "%s", detail);
    json_decref(j);
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_stop(&m), 0);
    free(body);
    free(body2);
    gmd_case_free(&big);
}

/* Item 4: a full disk is 507 with Retry-After, and /readyz fails below min_free_space. */
static void test_disk_full(void)
{
    gmd f;
    memset(&f, 0, sizeof f);
    gmd_fresh_dir(&f, "full");
    if (geteuid() != 0 || mount("tmpfs", f.data, "tmpfs", 0, "size=6m") != 0) {
        fprintf(stderr, "test_disk_full: skipped: mounting a 6 MiB tmpfs needs root (%s)\n",
                strerror(errno));
        return;
    }
    gmd_case m1, m2;
    CHECK(gmd_case_make(64, 20000, 5, 21, &m1) == 0);
    CHECK(gmd_case_make(64, 20000, 5, 22, &m2) == 0);
    const char *args[] = {"--min-free-space", "3M", NULL};
    CHECK(gmd_start(&f, args) == 0);
    char id[65];
    CHECK_EQ_INT(gmd_upload(&f, "/v1/meshes", m1.obj, m1.obj_len, id), 201);
    /* the next upload does not fit: 507, Retry-After, nothing left behind */
    long files = gmd_count_files(f.data);
    for (int i = 0; i < 4; i++) {
        gmd_resp r;
        gmd_request(&f, "POST", "/v1/meshes", m2.obj, m2.obj_len, &r);
        if (r.status == 201) { /* fits yet: fill on */
            gmd_resp_free(&r);
            gmd_case_free(&m2);
            CHECK(gmd_case_make(64, 20000, 5, (unsigned)(30 + i), &m2) == 0);
            files = gmd_count_files(f.data);
            continue;
        }
        json_t *j = problem(&r, 507, "insufficient-storage");
        char ra[16];
        CHECK(gmd_header(&r, "Retry-After", ra, sizeof ra) != NULL);
        json_decref(j);
        gmd_resp_free(&r);
        break;
    }
    CHECK_EQ_INT(gmd_count_files(f.data), files);
    gmd_resp r;
    gmd_request(&f, "GET", "/readyz", NULL, 0, &r);
    CHECK_MSG(r.status == 503 && strstr(r.body, "min_free_space"), "%ld %s", r.status, r.body);
    CHECK(!strstr(r.body, f.data));
    gmd_resp_free(&r);
    gmd_request(&f, "GET", "/metrics", NULL, 0, &r);
    CHECK(r.body && strstr(r.body, "geomaskd_disk_free_bytes ") &&
          !strstr(r.body, "geomaskd_storage_full_total 0"));
    gmd_resp_free(&r);
    gmd_kill9(&f); /* a full disk may refuse the shutdown checkpoint: nothing to test there */
    CHECK(umount(f.data) == 0);
    gmd_case_free(&m1);
    gmd_case_free(&m2);
}

GMT_MAIN(GMT_CASE(test_start), GMT_CASE(test_problem_bodies_valid),
         GMT_CASE(test_all_errors_at_once), GMT_CASE(test_ranges_at_entry), GMT_CASE(test_framing),
         GMT_CASE(test_duplicate_vertices), GMT_CASE(test_blobs_verified), GMT_CASE(test_stop),
         GMT_CASE(test_memory_admission), GMT_CASE(test_disk_full))
