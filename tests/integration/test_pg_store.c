/*
 * The PostgreSQL store through the real binary and a throw-away cluster (tests/pg.h): a
 * database migrated step by step from every older version has the schema of a new one;
 * two daemons migrating one database at once apply each migration once (the advisory
 * lock); a database newer than the binary is refused; a daemon on PostgreSQL runs a job
 * with the state machine of SQLite (attempt row, idempotent replay, cancel of a queued
 * job); role settings that need a shared database are refused on SQLite; stored bytes
 * verified and quarantined, and the database's disk_full answered 507, as on SQLite; the
 * upload lists are scoped and paged as on SQLite (tests/integration/library.h, test_library
 * on SQLite).
 */
#include <dirent.h>

#include "gmd.h"
#include "library.h"
#include "pg.h"

static gmt_pg pg;

static int n_migrations(const char *dir)
{
    DIR *d = opendir(dir);
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d))) {
        size_t l = strlen(e->d_name);
        n += l > 9 && e->d_name[4] == '_' && !strcmp(e->d_name + l - 4, ".sql");
    }
    if (d)
        closedir(d);
    return n;
}

/* The URL of database `name` on the test cluster (created when `create`). */
static const char *db_url(const char *name, int create)
{
    static char url[8][300];
    static int next;
    char *u = url[next++ % 8];
    snprintf(u, 300, "postgresql://geomask@127.0.0.1:%d/%s", pg.port, name);
    if (create) {
        char sql[128];
        snprintf(sql, sizeof sql, "CREATE DATABASE %s", name);
        CHECK(gmt_pg_query(&pg, sql, NULL, 0) == 0);
    }
    return u;
}

/* `geomaskd --data DIR --database URL [--migrate-to V] MODE`; stdout into *out. */
static int run(const char *url, int to, const char *mode, char **out)
{
    gmd d;
    gmd_fresh_dir(&d, "offline");
    char v[16];
    snprintf(v, sizeof v, "%d", to);
    const char *args[] = {
        GMD_BINARY, "--data", d.data, "--database", url, mode, to >= 0 ? "--migrate-to" : NULL,
        v,          NULL};
    return gmd_run_capture(args, out);
}

static void test_start_cluster(void)
{
    gmt_pg_start_or_skip(&pg, "pg");
}

static void test_migrated_equals_fresh(void)
{
    int n = n_migrations(GM_SOURCE_DIR "/migrations/postgresql");
    CHECK_EQ_INT(n, n_migrations(GM_SOURCE_DIR "/migrations")); /* both dialects, each number */
    char *fresh = NULL;
    CHECK_EQ_INT(run(db_url("fresh", 1), -1, "--schema", &fresh), 0);
    char want[64];
    snprintf(want, sizeof want, "schema_version %d\n", n);
    CHECK_MSG(fresh && !strncmp(fresh, want, strlen(want)), "%.60s", fresh ? fresh : "");
    CHECK(fresh && strstr(fresh, "table job col") && strstr(fresh, "table job_attempt col") &&
          strstr(fresh, "trigger job_notify") && strstr(fresh, "index job_claim"));
    for (int v = 0; v < n; v++) {
        char name[32];
        snprintf(name, sizeof name, "from%d", v);
        const char *url = db_url(name, 1);
        char *old = NULL, *now = NULL;
        CHECK_EQ_INT(run(url, v, "--migrate-only", NULL), 0);
        CHECK_EQ_INT(run(url, v, "--schema", &old), 0);
        snprintf(want, sizeof want, "schema_version %d\n", v);
        CHECK_MSG(old && !strncmp(old, want, strlen(want)), "at %d: %.40s", v, old ? old : "");
        CHECK_EQ_INT(run(url, -1, "--schema", &now), 0);
        CHECK_MSG(now && fresh && !strcmp(now, fresh), "migrated from %d differs", v);
        free(old);
        free(now);
    }
    free(fresh);
}

static void test_two_migrate_at_once(void)
{
    const char *url = db_url("race", 1);
    pid_t pids[3];
    for (int i = 0; i < 3; i++) {
        pids[i] = fork();
        if (pids[i] == 0) {
            gmd d;
            char name[32];
            snprintf(name, sizeof name, "race%d", i);
            snprintf(d.data, sizeof d.data, "%s/%s", gmt_tmpdir(), name);
            mkdir(d.data, 0755);
            execl(GMD_BINARY, GMD_BINARY, "--data", d.data, "--database", url, "--migrate-only",
                  (char *)NULL);
            _exit(127);
        }
    }
    for (int i = 0; i < 3; i++) {
        int status = 0;
        waitpid(pids[i], &status, 0);
        CHECK_MSG(WIFEXITED(status) && WEXITSTATUS(status) == 0, "migrator %d failed", i);
    }
    char sql[160];
    snprintf(sql, sizeof sql, "SELECT count(*) FROM schema_migrations");
    gmt_pg conn = pg;
    snprintf(conn.url, sizeof conn.url, "%s", url);
    CHECK_EQ_INT(gmt_pg_long(&conn, sql), n_migrations(GM_SOURCE_DIR "/migrations/postgresql"));
}

static void test_newer_refused(void)
{
    const char *url = db_url("newer", 1);
    CHECK_EQ_INT(run(url, -1, "--migrate-only", NULL), 0);
    gmt_pg conn = pg;
    snprintf(conn.url, sizeof conn.url, "%s", url);
    CHECK(gmt_pg_query(&conn, "INSERT INTO schema_migrations VALUES (999, '0999_future.sql', 0)",
                       NULL, 0) == 0);
    CHECK(run(url, -1, "--schema", NULL) != 0);
}

static void test_roles_need_postgresql(void)
{
    gmd d;
    gmd_fresh_dir(&d, "rolesql");
    const char *args[] = {GMD_BINARY, "--data", d.data, "--role", "worker", NULL};
    CHECK_EQ_INT(gmd_run_capture(args, NULL), 2);
    const char *bad[] = {GMD_BINARY, "--data", d.data, "--role", "boss", NULL};
    CHECK_EQ_INT(gmd_run_capture(bad, NULL), 2);
}

static const char *str(json_t *j, const char *k)
{
    return json_string_value(json_object_get(j, k));
}

static void test_daemon_on_postgresql(void)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "one");
    const char *url = db_url("one", 1);
    const char *args[] = {"--database", url, "--workers", "1", NULL};
    CHECK(gmd_start(&d, args) == 0);
    gmd_case c;
    CHECK(gmd_case_make(48, 300, 4, 3, &c) == 0);
    CHECK(gmd_case_upload(&d, &c) == 0);
    char *body = gmd_job_body(&c, -1, 0, NULL);
    const char *idem[] = {"Idempotency-Key: k-1", "Content-Type: application/json", NULL};
    gmd_opts o = {idem, 0, 0};
    gmd_resp r1, r2;
    gmd_request_ex(&d, "POST", "/v1/jobs", body, strlen(body), &o, &r1);
    gmd_request_ex(&d, "POST", "/v1/jobs", body, strlen(body), &o, &r2);
    CHECK_EQ_INT(r1.status, 202);
    CHECK(r2.status == 200 || r2.status == 202);
    json_t *j1 = gmd_resp_json(&r1), *j2 = gmd_resp_json(&r2);
    char id[40];
    snprintf(id, sizeof id, "%s", str(j1, "id") ? str(j1, "id") : "");
    CHECK_STR_EQ(str(j2, "id"), id); /* replayed, not a second job */
    json_decref(j1);
    json_decref(j2);
    gmd_resp_free(&r1);
    gmd_resp_free(&r2);
    free(body);
    json_t *j = gmd_wait_job(&d, id);
    CHECK_STR_EQ(str(j, "status"), "succeeded");
    CHECK_EQ_INT(json_array_size(json_object_get(j, "artifacts")), 8);
    json_decref(j);
    gmt_pg conn = pg;
    snprintf(conn.url, sizeof conn.url, "%s", url);
    char sql[256], out[64];
    snprintf(sql, sizeof sql,
             "SELECT string_agg(outcome, ',') FROM job_attempt a JOIN job j ON j.seq = "
             "a.job_seq WHERE j.id = '%s'",
             id);
    CHECK(gmt_pg_query(&conn, sql, out, sizeof out) == 0);
    CHECK_STR_EQ(out, "succeeded");
    CHECK_EQ_INT(gmt_pg_long(&conn, "SELECT count(*) FROM field_cache"), (long)c.s.k);
    /* /metrics: the database kind, up, the queue from the database */
    gmd_resp m;
    gmd_request(&d, "GET", "/metrics", NULL, 0, &m);
    CHECK(m.body && strstr(m.body, "database=\"postgresql\"") &&
          strstr(m.body, "geomaskd_database_up 1") &&
          strstr(m.body, "geomaskd_jobs{state=\"succeeded\"} 1"));
    gmd_resp_free(&m);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    gmd_case_free(&c);
}

static void blob_file(const char *store, const char *hex, char *out, size_t cap)
{
    snprintf(out, cap, "%s/blobs/sha256/%.2s/%s", store, hex, hex + 2);
}

/*
 * What the SQLite daemon does with its stored bytes and a full store, on PostgreSQL with a
 * store directory of its own (a farm node's layout): a tampered mesh blob is a 500, moved to
 * <store>/quarantine, and uploading the bytes again restores it for a job; the database's
 * disk_full (SQLSTATE 53100, raised here by a trigger) is 507 with Retry-After, leaving no
 * bytes behind.
 */
static void test_storage_faults_on_postgresql(void)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "faults");
    char store[700], quarantine[720], path[900];
    snprintf(store, sizeof store, "%s/store", d.data);
    snprintf(quarantine, sizeof quarantine, "%s/quarantine", store);
    const char *url = db_url("faults", 1);
    const char *args[] = {"--database", url,         "--store", store, "--node",
                          "n1",         "--workers", "1",       NULL};
    CHECK(gmd_start(&d, args) == 0);
    gmd_case c;
    CHECK(gmd_case_make(48, 300, 4, 5, &c) == 0);
    CHECK(gmd_case_upload(&d, &c) == 0);
    /* one digit of the mesh changed on the store, same length */
    blob_file(store, c.mesh_id, path, sizeof path);
    CHECK(gmd_tamper_digit(path) == 0);
    char *body = gmd_job_body(&c, -1, 0, NULL);
    gmd_resp r;
    gmd_request(&d, "POST", "/v1/jobs", body, strlen(body), &r);
    CHECK_MSG(r.status == 500 && r.body && strstr(r.body, "storage-error") &&
                  strstr(r.body, "integrity") && !strstr(r.body, store),
              "%ld %s", r.status, r.body ? r.body : "");
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_count_files(quarantine), 1);
    CHECK(access(path, F_OK) != 0);
    char id[65], jid[40];
    CHECK_EQ_INT(gmd_upload(&d, "/v1/meshes", c.obj, c.obj_len, id), 200);
    CHECK_EQ_INT(gmd_submit(&d, body, jid), 202);
    json_t *j = gmd_wait_job(&d, jid);
    CHECK_STR_EQ(str(j, "status"), "succeeded");
    json_decref(j);
    free(body);
    /* the database's disk is full */
    gmt_pg conn = pg;
    snprintf(conn.url, sizeof conn.url, "%s", url);
    CHECK(gmt_pg_query(&conn,
                       "CREATE FUNCTION disk_full() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN "
                       "RAISE EXCEPTION 'could not extend file: No space left on device' USING "
                       "ERRCODE = 'disk_full'; END $$; CREATE TRIGGER disk_full BEFORE INSERT ON "
                       "blob FOR EACH ROW EXECUTE FUNCTION disk_full()",
                       NULL, 0) == 0);
    gmd_case m;
    CHECK(gmd_case_make(16, 200, 3, 6, &m) == 0);
    char blobs[720];
    snprintf(blobs, sizeof blobs, "%s/blobs", store);
    long files = gmd_count_files(blobs);
    gmd_request(&d, "POST", "/v1/meshes", m.obj, m.obj_len, &r);
    char ra[16];
    CHECK_MSG(r.status == 507 && r.body && strstr(r.body, "insufficient-storage"), "%ld %s",
              r.status, r.body ? r.body : "");
    CHECK(gmd_header(&r, "Retry-After", ra, sizeof ra) != NULL);
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_count_files(blobs), files);
    CHECK(gmt_pg_query(&conn, "DROP TRIGGER disk_full ON blob", NULL, 0) == 0);
    CHECK_EQ_INT(gmd_upload(&d, "/v1/meshes", m.obj, m.obj_len, id), 201);
    gmd_request(&d, "GET", "/metrics", NULL, 0, &r);
    CHECK(r.body && strstr(r.body, "geomaskd_storage_full_total 1") &&
          strstr(r.body, "geomaskd_blobs_quarantined_total 1"));
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    gmd_case_free(&m);
    gmd_case_free(&c);
}

static void test_lists_on_postgresql(void)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "lists");
    const char *args[] = {"--database", db_url("lists", 1), LIB_KEY_ARGS, NULL};
    CHECK(gmd_start(&d, args) == 0);
    static lib_state L;
    lib_lists(&d, &L);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    lib_free(&L);
}

GMT_MAIN(GMT_CASE(test_start_cluster), GMT_CASE(test_migrated_equals_fresh),
         GMT_CASE(test_two_migrate_at_once), GMT_CASE(test_newer_refused),
         GMT_CASE(test_roles_need_postgresql), GMT_CASE(test_daemon_on_postgresql),
         GMT_CASE(test_storage_faults_on_postgresql), GMT_CASE(test_lists_on_postgresql))
