/*
 * The settings as documented: `geomaskd --help` (printed from server/config.c's table)
 * names every mode, deploy/geomaskd.conf.example has a `key = value` line for every setting
 * of that table and loads as it stands and with its commented examples switched on, and
 * GEOMASK_KEEP_OPENMP opts out of the OpenMP thread limit only with a value other than ""
 * and "0".
 */
#include <ctype.h>

#include "gmd.h"

#define EXAMPLE GM_SOURCE_DIR "/deploy/geomaskd.conf.example"

static char names[64][64]; /* the settings, as config file keys */
static size_t n_names;

static void test_help(void)
{
    const char *args[] = {GMD_BINARY, "--help", NULL};
    char *out = NULL;
    CHECK_EQ_INT(gmd_run_capture(args, &out), 0);
    CHECK(out && strstr(out, "--version"));
    CHECK(out && strstr(out, "--schema") && strstr(out, "--migrate-only"));
    /* "  --max-body-mesh          bytes of a mesh upload [256M]": one line per setting */
    for (char *line = out; line && *line && n_names < 64;) {
        char *nl = strchr(line, '\n');
        if (!strncmp(line, "  --", 4)) {
            size_t n = 0;
            for (const char *p = line + 4; *p && !isspace((unsigned char)*p) && n + 1 < 64; p++)
                names[n_names][n++] = *p == '-' ? '_' : *p;
            names[n_names++][n] = 0;
        }
        line = nl ? nl + 1 : NULL;
    }
    free(out);
    /* known ones from both ends of the table: the parse found the list */
    int listen = 0, origin = 0, strict = 0;
    for (size_t i = 0; i < n_names; i++) {
        listen |= !strcmp(names[i], "listen");
        origin |= !strcmp(names[i], "cors_origin");
        strict |= !strcmp(names[i], "strict_http");
    }
    CHECK(listen && origin && strict);
    CHECK_MSG(n_names >= 30, "%zu settings in --help", n_names);
}

/* The key of a `key = value` line, commented out ("# key = value") or not; "" if none. */
static void line_key(const char *line, char *key, size_t cap)
{
    key[0] = 0;
    const char *p = line;
    while (*p == ' ' || *p == '\t')
        p++;
    if (*p == '#')
        for (p++; *p == ' '; p++)
            ;
    size_t n = 0;
    while ((isalnum((unsigned char)p[n]) || p[n] == '_') && n + 1 < cap)
        n++;
    const char *q = p + n;
    while (*q == ' ')
        q++;
    if (n && *q == '=') {
        memcpy(key, p, n);
        key[n] = 0;
    }
}

static void test_example_has_every_setting(void)
{
    size_t len = 0;
    char *text = (char *)gmt_read_file(EXAMPLE, &len);
    CHECK(text != NULL);
    if (!text)
        return;
    for (size_t i = 0; i < n_names; i++) {
        int found = 0;
        for (char *line = text; line && *line && !found;) {
            char *nl = strchr(line, '\n'), key[64];
            if (nl)
                *nl = 0;
            line_key(line, key, sizeof key);
            found = !strcmp(key, names[i]);
            if (nl)
                *nl = '\n';
            line = nl ? nl + 1 : NULL;
        }
        CHECK_MSG(found, "%s has no \"%s = ...\" line", EXAMPLE, names[i]);
    }
    free(text);
}

/* Load a config with --schema (offline: settings are parsed, nothing listens). */
static int load(const char *conf, const char *data)
{
    const char *args[] = {GMD_BINARY, "--config", conf, "--data", data, "--schema", NULL};
    return gmd_run_capture(args, NULL);
}

static void test_example_loads(void)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "example");
    CHECK_EQ_INT(load(EXAMPLE, d.data), 0);
    /* and every commented-out setting is a valid example too */
    size_t len = 0;
    char *text = (char *)gmt_read_file(EXAMPLE, &len);
    char path[700];
    snprintf(path, sizeof path, "%s/all.conf", d.data);
    FILE *f = fopen(path, "w");
    CHECK(text && f);
    if (!text || !f) {
        free(text);
        if (f)
            fclose(f);
        return;
    }
    int switched = 0;
    for (char *line = text; line && *line;) {
        char *nl = strchr(line, '\n'), key[64];
        if (nl)
            *nl = 0;
        line_key(line, key, sizeof key);
        const char *out = line;
        if (key[0] && line[0] == '#') {
            out = strstr(line, key);
            switched++;
        }
        fprintf(f, "%s\n", out);
        line = nl ? nl + 1 : NULL;
    }
    fclose(f);
    free(text);
    CHECK(switched >= 2); /* the api_key and cors_origin examples at least */
    CHECK_EQ_INT(load(path, d.data), 0);
}

/* 1 when the daemon, started with `keep` as GEOMASK_KEEP_OPENMP (NULL: unset) and no
 * OMP_THREAD_LIMIT, ran without the OpenMP limit (it warns so at start). */
static int runs_unlimited(const char *name, const char *keep)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, name);
    char kv[64];
    snprintf(kv, sizeof kv, "GEOMASK_KEEP_OPENMP=%s", keep ? keep : "");
    const char *env[] = {"OMP_THREAD_LIMIT", keep ? kv : "GEOMASK_KEEP_OPENMP", NULL};
    d.env = env;
    if (gmd_start(&d, NULL) != 0)
        return -1;
    CHECK_EQ_INT(gmd_stop(&d), 0);
    char log[600];
    snprintf(log, sizeof log, "%s/daemon.log", d.data);
    size_t len = 0;
    char *text = (char *)gmt_read_file(log, &len);
    int warned = text && strstr(text, "OMP_THREAD_LIMIT is not set") != NULL;
    CHECK(text && strstr(text, "listening"));
    free(text);
    return warned;
}

static void test_keep_openmp(void)
{
    CHECK_EQ_INT(runs_unlimited("omp-unset", NULL), 0);
    CHECK_EQ_INT(runs_unlimited("omp-zero", "0"), 0);
    CHECK_EQ_INT(runs_unlimited("omp-empty", ""), 0);
    CHECK_EQ_INT(runs_unlimited("omp-one", "1"), 1);
}

GMT_MAIN(GMT_CASE(test_help), GMT_CASE(test_example_has_every_setting),
         GMT_CASE(test_example_loads), GMT_CASE(test_keep_openmp))
