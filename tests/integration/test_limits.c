/*
 * Limits are answered, never crashed on: the queue length (503 + Retry-After), long-polls
 * past max_wait (held max_wait), bodies held in memory at once (503), connections per
 * client address, idle connections (timeout), oversized headers (431).
 */
#include <arpa/inet.h>
#include <poll.h>

#include "gmd.h"

static gmd d;
static gmd_case big, slow; /* slow: a job that runs for seconds even on a release build */

static void test_start(void)
{
    gmd_fresh_dir(&d, "limits");
    CHECK(gmd_case_make(160, 1800, 8, 41, &big) == 0);
    CHECK(gmd_case_make(640, 1800, 8, 43, &slow) == 0);
    const char *args[] = {"--workers",
                          "1",
                          "--max-queue",
                          "2",
                          "--per-ip-limit",
                          "4",
                          "--connection-timeout",
                          "1",
                          "--max-upload-inflight",
                          "150k",
                          "--max-body-mesh",
                          "1M",
                          "--max-wait",
                          "1",
                          NULL};
    CHECK(gmd_start(&d, args) == 0);
    CHECK(gmd_case_upload(&d, &big) == 0);
    CHECK(gmd_case_upload(&d, &slow) == 0);
}

static void test_queue_full(void)
{
    char ids[3][40];
    for (int i = 0; i < 3; i++) {
        gmd_case *c = i == 0 ? &slow : &big;
        char *body = gmd_job_body(c, 0, gmd_other_vertex(c, 0, i + 1), GMD_SLOW);
        CHECK_EQ_INT(gmd_submit(&d, body, ids[i]), 202);
        free(body);
        if (i == 0) /* the first one runs, the next two fill the queue */
            CHECK(gmd_wait_status(&d, ids[0], "running") == 0);
    }
    char *body = gmd_job_body(&big, 0, gmd_other_vertex(&big, 0, 9), GMD_SLOW);
    gmd_resp r;
    gmd_request(&d, "POST", "/v1/jobs", body, strlen(body), &r);
    free(body);
    CHECK_EQ_INT(r.status, 503);
    char ra[16], type[96];
    CHECK(gmd_header(&r, "Retry-After", ra, sizeof ra) && strtol(ra, NULL, 10) > 0);
    CHECK_STR_EQ(gmd_problem_type(&r, type, sizeof type), "urn:geomask:problem:queue-full");
    gmd_resp_free(&r);
    /* A long-poll asking more than max_wait (1 s) is held for max_wait, not refused. Without
     * If-None-Match it waits for the job to finish, which the last of three queued jobs on
     * one worker does not do within a second (a queued job's representation changes as the
     * jobs ahead of it run, so an If-None-Match poll would be answered early). */
    char path[128];
    snprintf(path, sizeof path, "/v1/jobs/%s?wait=3600", ids[2]);
    gmd_opts o = {NULL, 0, 30000};
    gmd_request_ex(&d, "GET", path, NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 200);
    json_t *job = json_loadb(r.body, r.len, 0, NULL);
    const char *status = json_string_value(json_object_get(job, "status"));
    CHECK_MSG(status && (!strcmp(status, "queued") || !strcmp(status, "running")),
              "the job finished within the wait (%s): make the jobs ahead slower",
              status ? status : "?");
    CHECK_MSG(r.seconds >= 0.8 && r.seconds < 10, "held %.2f s", r.seconds);
    json_decref(job);
    gmd_resp_free(&r);
    for (int i = 2; i >= 0; i--) {
        snprintf(path, sizeof path, "/v1/jobs/%s/cancel", ids[i]);
        gmd_request(&d, "POST", path, NULL, 0, &r);
        /* the first job may have finished on a fast build */
        CHECK_MSG(r.status == 202 || (i == 0 && r.status == 409), "cancel %d: %ld", i, r.status);
        gmd_resp_free(&r);
    }
}

/* 200 kB is under max_body_mesh but over max_upload_inflight (150 kB): 503 with
 * Retry-After. Without Expect the daemon reads and drops the body first (an answer before
 * it reached one CI run's client as a connection reset), so the connection stays usable; a
 * client that sends Expect: 100-continue gets the 503 before it sends the body (curl's
 * count of bytes sent tells which). Several times, for the race. */
static void test_inflight_bodies(void)
{
    size_t n = 200 * 1024;
    char *body = malloc(n);
    memset(body, '#', n);
    static const char *const no_expect[] = {"Expect:", NULL}, *const expect[] = {
                                                                  "Expect: 100-continue", NULL};
    for (int i = 0; i < 10; i++) {
        gmd_resp r;
        gmd_opts o = {i % 2 ? expect : no_expect, 0, 0};
        gmd_request_ex(&d, "POST", "/v1/meshes", body, n, &o, &r);
        CHECK_MSG(r.status == 503, "%s: status %ld", i % 2 ? "Expect" : "no Expect", r.status);
        /* answered before the body when asked to wait for 100, else after reading it all */
        CHECK_MSG(i % 2 ? r.uploaded == 0 : r.uploaded == (curl_off_t)n,
                  "%s: %lld of %zu bytes sent", i % 2 ? "Expect" : "no Expect",
                  (long long)r.uploaded, n);
        char ra[16];
        CHECK(gmd_header(&r, "Retry-After", ra, sizeof ra) != NULL);
        gmd_resp_free(&r);
    }
    free(body);
}

static int dial(void)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)d.port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd >= 0 && connect(fd, (struct sockaddr *)&a, sizeof a) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

/* 1 when the server closed the connection within ms milliseconds. */
static int closed_within(int fd, int ms)
{
    struct pollfd p = {fd, POLLIN, 0};
    if (poll(&p, 1, ms) <= 0)
        return 0;
    char b;
    return recv(fd, &b, 1, 0) <= 0;
}

static void test_connections(void)
{
    int fds[6];
    for (int i = 0; i < 6; i++)
        fds[i] = dial();
    /* per_ip_limit 4: the fifth and sixth are dropped at once */
    int dropped = 0;
    for (int i = 0; i < 6; i++)
        dropped += fds[i] >= 0 && closed_within(fds[i], 500);
    CHECK_MSG(dropped >= 2, "%d dropped", dropped);
    for (int i = 0; i < 6; i++)
        if (fds[i] >= 0)
            close(fds[i]);
    /* connection_timeout 1 s: an idle connection is closed */
    gmd_sleep_ms(200);
    int fd = dial();
    CHECK(fd >= 0);
    double t0 = gmd_now();
    CHECK(closed_within(fd, 10000));
    double dt = gmd_now() - t0;
    CHECK_MSG(dt >= 0.5 && dt < 9.0, "closed after %.2f s", dt);
    close(fd);
    /* a header larger than the per-connection memory: 431 from libmicrohttpd */
    size_t n = 100000;
    char *h = malloc(n + 16);
    memcpy(h, "X-Big: ", 7);
    memset(h + 7, 'a', n);
    h[n + 7] = 0;
    const char *hs[] = {h, NULL};
    gmd_opts o = {hs, 0, 0};
    gmd_resp r;
    gmd_request_ex(&d, "GET", "/healthz", NULL, 0, &o, &r);
    CHECK_EQ_INT(r.status, 431);
    gmd_resp_free(&r);
    free(h);
    long st;
    json_decref(gmd_get_json(&d, "/healthz", &st));
    CHECK_EQ_INT(st, 200);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    if (gmt_failures)
        gmd_dump_log(&d);
    gmd_case_free(&big);
    gmd_case_free(&slow);
}

GMT_MAIN(GMT_CASE(test_start), GMT_CASE(test_queue_full), GMT_CASE(test_inflight_bodies),
         GMT_CASE(test_connections))
