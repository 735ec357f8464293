/*
 * Crash and shutdown: kill -9 while a job runs, restart, and the job is re-queued and
 * completes (attempt 2) with nothing lost; a job that dies max_attempts times fails with
 * attempts-exhausted; SIGTERM with no grace re-queues the running job giving its attempt
 * back, with enough grace the job finishes before the daemon exits; a stop in the middle of
 * keep-alive traffic exits cleanly, every answer whole.
 */
#include <arpa/inet.h>
#include <pthread.h>

#include "gmd.h"

static gmd d;
static gmd_case big;

static const char *str(json_t *j, const char *k)
{
    return json_string_value(json_object_get(j, k));
}

static void restart(const char *const *args)
{
    d.port = 0; /* a new port: the old one may linger in TIME_WAIT */
    CHECK(gmd_start(&d, args) == 0);
}

static void test_kill9_then_restart(void)
{
    gmd_fresh_dir(&d, "crash");
    CHECK(gmd_case_make(160, 1800, 8, 21, &big) == 0);
    const char *args[] = {"--workers", "1", NULL};
    CHECK(gmd_start(&d, args) == 0);
    CHECK(gmd_case_upload(&d, &big) == 0);
    char a[40], b[40];
    char *body = gmd_job_body(&big, -1, 0, GMD_SLOW);
    char *body2 = gmd_job_body(&big, 1, gmd_other_vertex(&big, 1, 1), GMD_SLOW);
    CHECK_EQ_INT(gmd_submit(&d, body, a), 202);
    CHECK_EQ_INT(gmd_submit(&d, body2, b), 202);
    free(body);
    free(body2);
    CHECK(gmd_wait_status(&d, a, "running") == 0);
    gmd_kill9(&d);
    restart(args);
    json_t *ja = gmd_wait_job(&d, a), *jb = gmd_wait_job(&d, b);
    CHECK_STR_EQ(str(ja, "status"), "succeeded");
    CHECK_EQ_INT(json_integer_value(json_object_get(ja, "attempt")), 2);
    CHECK_EQ_INT(json_array_size(json_object_get(ja, "artifacts")), 8);
    CHECK_STR_EQ(str(jb, "status"), "succeeded");
    CHECK_EQ_INT(json_integer_value(json_object_get(jb, "attempt")), 1);
    json_decref(ja);
    json_decref(jb);
    /* the uploads survived, no temp file is left */
    char path[700];
    long st;
    snprintf(path, sizeof path, "/v1/meshes/%s", big.mesh_id);
    json_decref(gmd_get_json(&d, path, &st));
    CHECK_EQ_INT(st, 200);
    snprintf(path, sizeof path, "%.600s/tmp", d.data);
    CHECK_EQ_INT(gmd_count_files(path), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
}

static void test_attempts_exhausted(void)
{
    /* jobs keep the max_attempts of their submission */
    CHECK_EQ_INT(gmd_stop(&d), 0);
    const char *one[] = {"--workers", "1", "--max-attempts", "1", NULL};
    restart(one);
    char k[40];
    char *body = gmd_job_body(&big, 2, gmd_other_vertex(&big, 2, 1), GMD_SLOW);
    CHECK_EQ_INT(gmd_submit(&d, body, k), 202);
    free(body);
    CHECK(gmd_wait_status(&d, k, "running") == 0);
    gmd_kill9(&d);
    restart(one);
    json_t *j = gmd_wait_job(&d, k);
    CHECK_STR_EQ(str(j, "status"), "failed");
    CHECK_STR_EQ(str(json_object_get(j, "error"), "type"),
                 "urn:geomask:problem:attempts-exhausted");
    json_decref(j);
    if (gmt_failures)
        gmd_dump_log(&d);
}

static void test_sigterm_requeues(void)
{
    CHECK_EQ_INT(gmd_stop(&d), 0);
    const char *nograce[] = {"--workers", "1", "--shutdown-grace", "0", NULL};
    restart(nograce);
    char k[40];
    char *body = gmd_job_body(&big, 3, gmd_other_vertex(&big, 3, 1), GMD_SLOW);
    CHECK_EQ_INT(gmd_submit(&d, body, k), 202);
    free(body);
    CHECK(gmd_wait_status(&d, k, "running") == 0);
    CHECK_EQ_INT(gmd_stop(&d), 0); /* clean exit, job handed back */
    const char *grace[] = {"--workers", "1", "--shutdown-grace", "300", NULL};
    restart(grace);
    json_t *j = gmd_wait_job(&d, k);
    CHECK_STR_EQ(str(j, "status"), "succeeded");
    /* the interrupted run was given back: this is still the first counted attempt */
    CHECK_EQ_INT(json_integer_value(json_object_get(j, "attempt")), 1);
    json_decref(j);
    /* with grace, SIGTERM waits for the running job */
    body = gmd_job_body(&big, 4, gmd_other_vertex(&big, 4, 1), GMD_SLOW);
    CHECK_EQ_INT(gmd_submit(&d, body, k), 202);
    free(body);
    CHECK(gmd_wait_status(&d, k, "running") == 0);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    restart(grace);
    char path[128];
    snprintf(path, sizeof path, "/v1/jobs/%s", k);
    long st;
    j = gmd_get_json(&d, path, &st);
    CHECK_STR_EQ(str(j, "status"), "succeeded");
    json_decref(j);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    gmd_case_free(&big);
}

/* Keep-alive GET /healthz traffic: whole 200 answers counted, any other whole answer is bad. */
typedef struct {
    int port, ok, bad;
} traffic;

static int traffic_dial(int port)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd >= 0 && connect(fd, (struct sockaddr *)&a, sizeof a) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

/* One request on fd: 1 a whole 200 answer, 0 another whole answer, -1 closed first. */
static int traffic_get(int fd)
{
    static const char req[] = "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
    char buf[4096];
    if (write(fd, req, sizeof req - 1) != (ssize_t)(sizeof req - 1))
        return -1;
    size_t got = 0;
    char *end = NULL;
    long len = -1;
    while (!end || got < (size_t)(end - buf) + (size_t)len) {
        ssize_t n = read(fd, buf + got, sizeof buf - 1 - got);
        if (n <= 0)
            return -1;
        got += (size_t)n;
        buf[got] = 0;
        if (!end && (end = strstr(buf, "\r\n\r\n"))) {
            end += 4;
            const char *cl = strstr(buf, "Content-Length:");
            len = cl && cl < end ? strtol(cl + 15, NULL, 10) : 0;
        }
    }
    return strncmp(buf, "HTTP/1.1 200", 12) == 0;
}

/* Connections of 20 keep-alive requests each, new ones until the server stops answering. */
static void *traffic_run(void *arg)
{
    traffic *t = arg;
    int fd;
    while ((fd = traffic_dial(t->port)) >= 0) {
        int r = 1;
        for (int i = 0; i < 20 && r >= 0; i++) {
            r = traffic_get(fd);
            t->ok += r == 1;
            t->bad += r == 0;
        }
        close(fd);
    }
    return NULL;
}

/* SIGTERM while connections are busy exits 0 and every answer that arrives is whole. With
 * epoll, libmicrohttpd aborted in such stops (a race inside MHD_quiesce_daemon, see
 * server/http.c): 1 stop in 30 on a release build under this traffic, rarer under the
 * sanitizers, so this guards the behaviour rather than reliably catching that race. */
static void test_stop_under_traffic(void)
{
    const char *args[] = {"--workers", "1", "--per-ip-limit", "0", NULL};
    for (int round = 0; round < 10; round++) {
        restart(args);
        enum { N = 4 };
        traffic t[N];
        pthread_t th[N];
        for (int i = 0; i < N; i++) {
            t[i] = (traffic){d.port, 0, 0};
            CHECK(pthread_create(&th[i], NULL, traffic_run, &t[i]) == 0);
        }
        gmd_sleep_ms(60 + 30 * round);
        CHECK_EQ_INT(gmd_stop(&d), 0);
        int ok = 0, bad = 0;
        for (int i = 0; i < N; i++) {
            pthread_join(th[i], NULL);
            ok += t[i].ok;
            bad += t[i].bad;
        }
        CHECK_MSG(ok > 0 && bad == 0, "round %d: %d whole 200 answers, %d others", round, ok, bad);
        if (gmt_failures) {
            gmd_dump_log(&d);
            break;
        }
    }
}

GMT_MAIN(GMT_CASE(test_kill9_then_restart), GMT_CASE(test_attempts_exhausted),
         GMT_CASE(test_sigterm_requeues), GMT_CASE(test_stop_under_traffic))
