/*
 * API keys and CORS, configured through a config file and the environment: keys are
 * required off loopback; 401 without or with a bad token, 403 without the scope; keys see
 * their own jobs (admin sees all); the per-key job limit answers 429 with Retry-After;
 * preflights from allowed origins get the CORS headers, others are refused; an environment
 * variable overrides the file.
 */
#include <geomask/hash.h>

#include "gmd.h"

static gmd d;
static gmd_case c;

#define ALICE "Authorization: Bearer alice-token-0123456789"
#define BOB   "Authorization: Bearer bob-token-0123456789"
#define ROOT  "Authorization: Bearer root-token-0123456789"

static long req(const char *method, const char *path, const void *body, size_t len,
                const char *auth, gmd_resp *out)
{
    const char *h[] = {auth, NULL};
    gmd_opts o = {auth ? h : NULL, 0, 0};
    gmd_resp r;
    gmd_request_ex(&d, method, path, body, len, &o, &r);
    long st = r.status;
    if (out)
        *out = r;
    else
        gmd_resp_free(&r);
    return st;
}

static void test_off_loopback_needs_keys(void)
{
    gmd_fresh_dir(&d, "open");
    char listen[64];
    snprintf(listen, sizeof listen, "0.0.0.0:%d", gmd_free_port());
    const char *args[] = {GMD_BINARY, "--listen", listen, "--data", d.data, NULL};
    CHECK_EQ_INT(gmd_run_capture(args, NULL), 2);
}

static void test_start_with_config(void)
{
    gmd_fresh_dir(&d, "auth");
    CHECK(gmd_case_make(96, 1200, 6, 31, &c) == 0);
    uint8_t h[32];
    char hex[65], path[700];
    gm_sha256("root-token-0123456789", 21, h);
    gm_sha256_hex(h, hex);
    snprintf(path, sizeof path, "%s/geomaskd.conf", d.data);
    FILE *f = fopen(path, "w");
    CHECK(f != NULL);
    if (!f)
        return;
    fprintf(f,
            "# test configuration\n"
            "api_key = alice:alice-token-0123456789\n"
            "api_key = bob:bob-token-0123456789:read\n"
            "api_key = root:sha256=%s:admin\n"
            "cors_origin = https://app.example\n"
            "max_jobs_per_key = 10\n",
            hex);
    fclose(f);
    setenv("GEOMASKD_MAX_JOBS_PER_KEY", "1", 1); /* the environment beats the file */
    const char *args[] = {"--config", path, NULL};
    CHECK(gmd_start(&d, args) == 0);
    unsetenv("GEOMASKD_MAX_JOBS_PER_KEY");
}

static void test_tokens_and_scopes(void)
{
    gmd_resp r;
    CHECK_EQ_INT(req("GET", "/v1/jobs", NULL, 0, NULL, &r), 401);
    char buf[160], type[96];
    CHECK(gmd_header(&r, "WWW-Authenticate", buf, sizeof buf) && strstr(buf, "Bearer"));
    CHECK_STR_EQ(gmd_problem_type(&r, type, sizeof type), "urn:geomask:problem:unauthorized");
    gmd_resp_free(&r);
    CHECK_EQ_INT(req("GET", "/v1/jobs", NULL, 0, "Authorization: Bearer wrong-token-xxxxxxxx", &r),
                 401);
    CHECK(gmd_header(&r, "WWW-Authenticate", buf, sizeof buf) && strstr(buf, "invalid_token"));
    gmd_resp_free(&r);
    CHECK_EQ_INT(req("GET", "/metrics", NULL, 0, NULL, NULL), 401);
    CHECK_EQ_INT(req("GET", "/metrics", NULL, 0, BOB, NULL), 200);
    /* public: health, readiness, the API description */
    CHECK_EQ_INT(req("GET", "/healthz", NULL, 0, NULL, NULL), 200);
    CHECK_EQ_INT(req("GET", "/readyz", NULL, 0, NULL, NULL), 200);
    CHECK_EQ_INT(req("GET", "/v1/openapi.json", NULL, 0, NULL, NULL), 200);
    /* bob may read, not write */
    CHECK_EQ_INT(req("POST", "/v1/meshes", c.obj, c.obj_len, BOB, &r), 403);
    CHECK_STR_EQ(gmd_problem_type(&r, type, sizeof type), "urn:geomask:problem:forbidden");
    gmd_resp_free(&r);
    CHECK_EQ_INT(req("POST", "/v1/meshes", c.obj, c.obj_len, ALICE, &r), 201);
    json_t *j = gmd_resp_json(&r);
    snprintf(c.mesh_id, sizeof c.mesh_id, "%s", json_string_value(json_object_get(j, "id")));
    json_decref(j);
    gmd_resp_free(&r);
    CHECK_EQ_INT(req("POST", "/v1/images", c.png.data, c.png.size, ALICE, &r), 201);
    j = gmd_resp_json(&r);
    snprintf(c.image_id, sizeof c.image_id, "%s", json_string_value(json_object_get(j, "id")));
    json_decref(j);
    gmd_resp_free(&r);
}

static void test_ownership_and_quota(void)
{
    char *body = gmd_job_body(&c, -1, 0, NULL);
    gmd_resp r;
    CHECK_EQ_INT(req("POST", "/v1/jobs", body, strlen(body), ALICE, &r), 202);
    json_t *j = gmd_resp_json(&r);
    char id[40], path[128];
    snprintf(id, sizeof id, "%s", json_string_value(json_object_get(j, "id")));
    CHECK_STR_EQ(json_string_value(json_object_get(j, "owner")), "alice");
    json_decref(j);
    gmd_resp_free(&r);
    /* max_jobs_per_key = 1 (from the environment): the second is refused while the first
     * is queued or running */
    char *body2 = gmd_job_body(&c, 0, gmd_other_vertex(&c, 0, 1), NULL);
    CHECK_EQ_INT(req("POST", "/v1/jobs", body2, strlen(body2), ALICE, &r), 429);
    char ra[16], type[96];
    CHECK(gmd_header(&r, "Retry-After", ra, sizeof ra) && strtol(ra, NULL, 10) > 0);
    CHECK_STR_EQ(gmd_problem_type(&r, type, sizeof type), "urn:geomask:problem:quota-exceeded");
    gmd_resp_free(&r);
    snprintf(path, sizeof path, "/v1/jobs/%s", id);
    CHECK_EQ_INT(req("GET", path, NULL, 0, BOB, NULL), 404); /* not bob's */
    CHECK_EQ_INT(req("GET", path, NULL, 0, ROOT, NULL), 200);
    CHECK_EQ_INT(req("GET", path, NULL, 0, ALICE, NULL), 200);
    req("GET", "/v1/jobs", NULL, 0, BOB, &r);
    j = gmd_resp_json(&r);
    CHECK_EQ_INT(json_array_size(json_object_get(j, "jobs")), 0);
    json_decref(j);
    gmd_resp_free(&r);
    req("GET", "/v1/jobs", NULL, 0, ROOT, &r);
    j = gmd_resp_json(&r);
    CHECK_EQ_INT(json_array_size(json_object_get(j, "jobs")), 1);
    json_decref(j);
    gmd_resp_free(&r);
    /* wait with alice's key until done; then the quota has room again */
    snprintf(path, sizeof path, "/v1/jobs/%s?wait=30", id);
    for (int i = 0; i < 100; i++) {
        req("GET", path, NULL, 0, ALICE, &r);
        j = gmd_resp_json(&r);
        const char *st = json_string_value(json_object_get(j, "status"));
        int done = st && !strcmp(st, "succeeded");
        json_decref(j);
        gmd_resp_free(&r);
        if (done)
            break;
    }
    /* with keys an artifact is alice's: no shared cache may keep it for others */
    snprintf(path, sizeof path, "/v1/jobs/%s/artifacts/report.json", id);
    CHECK_EQ_INT(req("GET", path, NULL, 0, ALICE, &r), 200);
    char cc[96];
    CHECK_STR_EQ(gmd_header(&r, "Cache-Control", cc, sizeof cc),
                 "private, max-age=31536000, immutable");
    gmd_resp_free(&r);
    CHECK_EQ_INT(req("POST", "/v1/jobs", body2, strlen(body2), ALICE, NULL), 202);
    free(body);
    free(body2);
}

static void test_cors(void)
{
    gmd_resp r;
    const char *pre[] = {"Origin: https://app.example", "Access-Control-Request-Method: POST",
                         "Access-Control-Request-Headers: authorization, content-type", NULL};
    gmd_opts o = {pre, 0, 0};
    gmd_request_ex(&d, "OPTIONS", "/v1/jobs", NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 204);
    char buf[256];
    CHECK_STR_EQ(gmd_header(&r, "Access-Control-Allow-Origin", buf, sizeof buf),
                 "https://app.example");
    CHECK(gmd_header(&r, "Access-Control-Allow-Headers", buf, sizeof buf) &&
          strstr(buf, "Authorization"));
    CHECK(gmd_header(&r, "Access-Control-Allow-Methods", buf, sizeof buf) && strstr(buf, "POST"));
    CHECK_STR_EQ(gmd_header(&r, "Access-Control-Max-Age", buf, sizeof buf), "7200");
    gmd_resp_free(&r);
    const char *evil[] = {"Origin: https://evil.example", "Access-Control-Request-Method: POST",
                          NULL};
    o.headers = evil;
    gmd_request_ex(&d, "OPTIONS", "/v1/jobs", NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 403);
    CHECK(gmd_header(&r, "Access-Control-Allow-Origin", buf, sizeof buf) == NULL);
    gmd_resp_free(&r);
    /* actual requests: the allowed origin gets the headers (and Vary), others do not */
    const char *get[] = {"Origin: https://app.example", ALICE, NULL};
    o.headers = get;
    gmd_request_ex(&d, "GET", "/v1/jobs", NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 200);
    CHECK_STR_EQ(gmd_header(&r, "Access-Control-Allow-Origin", buf, sizeof buf),
                 "https://app.example");
    CHECK_STR_EQ(gmd_header(&r, "Vary", buf, sizeof buf), "Origin");
    CHECK(gmd_header(&r, "Access-Control-Expose-Headers", buf, sizeof buf) && strstr(buf, "ETag") &&
          strstr(buf, "Location"));
    gmd_resp_free(&r);
    const char *get2[] = {"Origin: https://evil.example", ALICE, NULL};
    o.headers = get2;
    gmd_request_ex(&d, "GET", "/v1/jobs", NULL, 0, &o, &r);
    CHECK(gmd_header(&r, "Access-Control-Allow-Origin", buf, sizeof buf) == NULL);
    gmd_resp_free(&r);
    /* errors carry CORS headers too, so a browser can read the problem */
    const char *bad[] = {"Origin: https://app.example", NULL};
    o.headers = bad;
    gmd_request_ex(&d, "GET", "/v1/jobs", NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 401);
    CHECK_STR_EQ(gmd_header(&r, "Access-Control-Allow-Origin", buf, sizeof buf),
                 "https://app.example");
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    gmd_case_free(&c);
}

GMT_MAIN(GMT_CASE(test_off_loopback_needs_keys), GMT_CASE(test_start_with_config),
         GMT_CASE(test_tokens_and_scopes), GMT_CASE(test_ownership_and_quota), GMT_CASE(test_cors))
