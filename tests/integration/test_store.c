/*
 * The store's migrations and its guard rails, through the real binary: a database migrated
 * step by step from every older version has the same schema as a new one; user_version
 * counts the migrations; a database newer than the binary is refused; two daemons never
 * share a data directory.
 */
#include <dirent.h>

#include "gmd.h"

static int n_migrations(void)
{
    DIR *dir = opendir(GM_SOURCE_DIR "/migrations");
    int n = 0;
    struct dirent *e;
    while (dir && (e = readdir(dir))) {
        size_t l = strlen(e->d_name);
        n += l > 9 && e->d_name[4] == '_' && !strcmp(e->d_name + l - 4, ".sql");
    }
    if (dir)
        closedir(dir);
    return n;
}

/* `geomaskd --data DIR [--migrate-to V] MODE`; stdout into *out. */
static int run(const char *dir, int to, const char *mode, char **out)
{
    char v[16];
    snprintf(v, sizeof v, "%d", to);
    const char *args[] = {GMD_BINARY, "--data", dir, mode, to >= 0 ? "--migrate-to" : NULL,
                          v,          NULL};
    return gmd_run_capture(args, out);
}

static void test_migrated_equals_fresh(void)
{
    gmd d;
    int n = n_migrations();
    CHECK(n >= 2); /* otherwise "migrated" and "new" cannot differ */
    gmd_fresh_dir(&d, "fresh");
    char *fresh = NULL;
    CHECK_EQ_INT(run(d.data, -1, "--schema", &fresh), 0);
    char want[64];
    snprintf(want, sizeof want, "user_version %d\n", n);
    CHECK(fresh && !strncmp(fresh, want, strlen(want)));
    CHECK(fresh && strstr(fresh, "table job col") && strstr(fresh, "table field_cache col"));
    for (int v = 0; v < n; v++) {
        char name[32];
        snprintf(name, sizeof name, "from%d", v);
        gmd_fresh_dir(&d, name);
        char *old = NULL, *now = NULL;
        CHECK_EQ_INT(run(d.data, v, "--migrate-only", NULL), 0);
        CHECK_EQ_INT(run(d.data, v, "--schema", &old), 0);
        snprintf(want, sizeof want, "user_version %d\n", v);
        CHECK_MSG(old && !strncmp(old, want, strlen(want)), "at %d: %.40s", v, old ? old : "");
        CHECK_EQ_INT(run(d.data, -1, "--schema", &now), 0);
        CHECK_MSG(now && fresh && !strcmp(now, fresh), "migrated from %d differs", v);
        free(old);
        free(now);
    }
    free(fresh);
}

static void test_newer_database_refused(void)
{
    gmd d;
    gmd_fresh_dir(&d, "newer");
    CHECK_EQ_INT(run(d.data, -1, "--migrate-only", NULL), 0);
    /* user_version is the big-endian int at offset 60 of the database header */
    char path[700];
    snprintf(path, sizeof path, "%s/geomaskd.db", d.data);
    FILE *f = fopen(path, "r+b");
    CHECK(f != NULL);
    if (!f)
        return;
    unsigned char v[4] = {0, 0, 0x03, 0xe7}; /* 999 */
    CHECK(fseek(f, 60, SEEK_SET) == 0 && fwrite(v, 1, 4, f) == 4);
    fclose(f);
    CHECK(run(d.data, -1, "--schema", NULL) != 0);
    /* and the real daemon refuses to start on it */
    d.port = 0;
    snprintf(d.base, sizeof d.base, "http://127.0.0.1:%d", d.port = gmd_free_port());
    d.pid = gmd_spawn(&d, NULL);
    CHECK(gmd_wait_exit(&d, GMD_TIMEOUT_S) > 0);
    char log[800];
    snprintf(log, sizeof log, "grep -q 'newer than this geomaskd' '%s/daemon.log'", d.data);
    CHECK(system(log) == 0);
}

static void test_one_daemon_per_directory(void)
{
    gmd a, b;
    memset(&a, 0, sizeof a);
    gmd_fresh_dir(&a, "locked");
    CHECK(gmd_start(&a, NULL) == 0);
    b = a;
    b.port = gmd_free_port();
    b.pid = gmd_spawn(&b, NULL);
    CHECK(gmd_wait_exit(&b, GMD_TIMEOUT_S) > 0);
    char cmd[800];
    snprintf(cmd, sizeof cmd, "grep -q 'in use by another geomaskd' '%s/daemon.log'", a.data);
    CHECK(system(cmd) == 0);
    /* the first one is unharmed */
    long st;
    json_decref(gmd_get_json(&a, "/readyz", &st));
    CHECK_EQ_INT(st, 200);
    CHECK_EQ_INT(gmd_stop(&a), 0);
    /* a clean stop leaves no WAL behind (checkpointed and closed) */
    snprintf(cmd, sizeof cmd, "%s/geomaskd.db-wal", a.data);
    CHECK(access(cmd, F_OK) != 0);
}

GMT_MAIN(GMT_CASE(test_migrated_equals_fresh), GMT_CASE(test_newer_database_refused),
         GMT_CASE(test_one_daemon_per_directory))
