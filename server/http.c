/*
 * libmicrohttpd front end (http.h). A request's context (`req`) lives from the first
 * access-handler call to NOTIFY_COMPLETED; its `state` says what the next handler call
 * must do. Suspensions always happen before the waiter or task that resumes them is
 * registered, so a resume can never precede its suspend.
 */
#include "http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <microhttpd.h>

#include "api_problem.h"
#include "exec.h"
#include "log.h"

#define STREAM_BLOCK 16384
#define MAX_KV       128
#define EXEC_THREADS 2
#define STOP_WAIT_S  5.0

typedef struct stream_ctx stream_ctx;

struct srv_http {
    srv_http_env env;
    struct MHD_Daemon *d;
    srv_exec *exec;
    int port;
    pthread_mutex_t lock; /* streams list */
    stream_ctx *streams;
    atomic_int suspended;
    atomic_int quiesced;
};

enum { RQ_NEW = 0, RQ_OFFLOADED, RQ_READY, RQ_WAITING, RQ_WOKEN, RQ_DONE };

typedef struct req {
    srv_http *h;
    struct MHD_Connection *conn;
    double t0;
    char method[16];
    char *path;
    api_kv headers[MAX_KV], query[MAX_KV];
    size_t n_headers, n_query;
    char peer[64];
    api_request rq;
    api_plan plan;
    int planned;
    api_response rs;
    unsigned char *body;
    size_t body_len, body_cap;
    long long reserved; /* bytes counted in env.inflight */
    int too_big, overloaded;
    size_t discarded;
    atomic_int state;
    int64_t deadline_ms;
    srv_waiter waiter;
    int status;
    const char *problem;
} req;

struct stream_ctx {
    srv_http *h;
    struct MHD_Connection *conn;
    api_stream *stream;
    srv_waiter waiter;
    stream_ctx *next, *prev;
};

/* ------------------------------------------------------------------ request context */

static enum MHD_Result copy_kv(void *cls, enum MHD_ValueKind kind, const char *key,
                               const char *value)
{
    req *r = cls;
    api_kv *arr = kind == MHD_HEADER_KIND ? r->headers : r->query;
    size_t *n = kind == MHD_HEADER_KIND ? &r->n_headers : &r->n_query;
    if (*n == MAX_KV || !key)
        return MHD_YES; /* the memory limit bounds headers anyway; extra ones are ignored */
    char *k = strdup(key), *v = strdup(value ? value : "");
    if (!k || !v) {
        free(k);
        free(v);
        return MHD_NO;
    }
    arr[*n].name = k;
    arr[(*n)++].value = v;
    return MHD_YES;
}

static void release_budget(req *r)
{
    if (r->reserved) {
        atomic_fetch_sub(r->h->env.inflight, r->reserved);
        r->reserved = 0;
    }
}

/* Count `n` more body bytes against max_upload_inflight; -1 over budget. */
static int reserve(req *r, size_t n)
{
    long long max = (long long)r->h->env.cfg->max_upload_inflight;
    long long now = atomic_fetch_add(r->h->env.inflight, (long long)n) + (long long)n;
    if (now > max) {
        atomic_fetch_sub(r->h->env.inflight, (long long)n);
        return -1;
    }
    r->reserved += (long long)n;
    return 0;
}

static void req_free(req *r)
{
    for (size_t i = 0; i < r->n_headers; i++) {
        free((char *)r->headers[i].name);
        free((char *)r->headers[i].value);
    }
    for (size_t i = 0; i < r->n_query; i++) {
        free((char *)r->query[i].name);
        free((char *)r->query[i].value);
    }
    free(r->path);
    free(r->body);
    release_budget(r);
    api_response_free(&r->rs);
    free(r);
}

static req *req_new(srv_http *h, struct MHD_Connection *c, const char *url, const char *method)
{
    req *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    r->h = h;
    r->conn = c;
    r->t0 = srv_mono();
    snprintf(r->method, sizeof r->method, "%s", method);
    r->path = strdup(url);
    atomic_init(&r->state, RQ_NEW);
    api_response_init(&r->rs);
    if (!r->path || MHD_get_connection_values(c, MHD_HEADER_KIND, copy_kv, r) < 0 ||
        MHD_get_connection_values(c, MHD_GET_ARGUMENT_KIND, copy_kv, r) < 0) {
        req_free(r);
        return NULL;
    }
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    if (ci && ci->client_addr) {
        const struct sockaddr *sa = ci->client_addr;
        if (sa->sa_family == AF_INET)
            inet_ntop(AF_INET, &((const struct sockaddr_in *)(const void *)sa)->sin_addr, r->peer,
                      sizeof r->peer);
        else if (sa->sa_family == AF_INET6)
            inet_ntop(AF_INET6, &((const struct sockaddr_in6 *)(const void *)sa)->sin6_addr,
                      r->peer, sizeof r->peer);
    }
    r->rq = (api_request){r->method,  r->path, r->headers, r->n_headers, r->query,
                          r->n_query, NULL,    0,          r->peer,      0};
    return r;
}

/* ------------------------------------------------------------------ streams */

static void wake_stream(void *arg)
{
    stream_ctx *sc = arg;
    atomic_fetch_sub(&sc->h->suspended, 1);
    MHD_resume_connection(sc->conn);
}

static ssize_t stream_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)pos;
    stream_ctx *sc = cls;
    size_t n = 0;
    api_wait w;
    memset(&w, 0, sizeof w);
    switch (api_stream_read(sc->stream, buf, max, &n, &w)) {
    case API_STREAM_DATA:
        return (ssize_t)n;
    case API_STREAM_END:
        return MHD_CONTENT_READER_END_OF_STREAM;
    default:
        break;
    }
    /* nothing to say: park the connection until the job changes or the timer is due */
    atomic_fetch_add(&sc->h->suspended, 1);
    MHD_suspend_connection(sc->conn);
    if (!srv_hub_wait(sc->h->env.hub, &sc->waiter, &w, wake_stream, sc))
        wake_stream(sc);
    return 0;
}

static void stream_free(void *cls)
{
    stream_ctx *sc = cls;
    srv_http *h = sc->h;
    pthread_mutex_lock(&h->lock);
    if (sc->prev)
        sc->prev->next = sc->next;
    else
        h->streams = sc->next;
    if (sc->next)
        sc->next->prev = sc->prev;
    pthread_mutex_unlock(&h->lock);
    api_stream_free(sc->stream);
    free(sc);
}

/* ------------------------------------------------------------------ responses */

static struct MHD_Response *make_response(req *r)
{
    api_response *rs = &r->rs;
    struct MHD_Response *resp = NULL;
    if (rs->kind == API_BODY_FILE) {
        resp = MHD_create_response_from_fd_at_offset64(rs->length, rs->fd, rs->offset);
        if (resp)
            rs->fd = -1; /* libmicrohttpd closes it */
    } else if (rs->kind == API_BODY_STREAM) {
        stream_ctx *sc = calloc(1, sizeof *sc);
        if (!sc)
            return NULL;
        sc->h = r->h;
        sc->conn = r->conn;
        sc->stream = rs->stream;
        resp = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, STREAM_BLOCK, stream_read, sc,
                                                 stream_free);
        if (!resp) {
            free(sc);
            return NULL;
        }
        rs->stream = NULL; /* owned by sc, freed with the response */
        pthread_mutex_lock(&r->h->lock);
        sc->next = r->h->streams;
        if (sc->next)
            sc->next->prev = sc;
        r->h->streams = sc;
        pthread_mutex_unlock(&r->h->lock);
    } else {
        resp = MHD_create_response_from_buffer(rs->body_len, rs->body, MHD_RESPMEM_MUST_FREE);
        if (resp)
            rs->body = NULL;
    }
    if (!resp)
        return NULL;
    if (rs->content_type[0])
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, rs->content_type);
    for (size_t i = 0; i < rs->n_headers; i++)
        MHD_add_response_header(resp, rs->headers[i].name, rs->headers[i].value);
    return resp;
}

static enum MHD_Result queue(req *r)
{
    struct MHD_Response *resp = make_response(r);
    r->status = r->rs.status;
    r->problem = r->rs.problem;
    atomic_store(&r->state, RQ_DONE);
    if (!resp)
        return MHD_NO;
    enum MHD_Result ret = MHD_queue_response(r->conn, (unsigned)r->rs.status, resp);
    MHD_destroy_response(resp);
    /* the body is no longer needed once the answer is composed */
    free(r->body);
    r->body = NULL;
    release_budget(r);
    return ret;
}

/* ------------------------------------------------------------------ dispatch */

static void wake_req(void *arg)
{
    req *r = arg;
    atomic_store(&r->state, RQ_WOKEN);
    atomic_fetch_sub(&r->h->suspended, 1);
    MHD_resume_connection(r->conn);
}

static enum MHD_Result dispatch(req *r)
{
    srv_http *h = r->h;
    api_dispatch(h->env.api, &r->rq, &r->plan, &r->rs);
    if (!r->rs.defer)
        return queue(r);
    /* a long-poll: the first deadline holds across re-runs */
    if (!r->deadline_ms)
        r->deadline_ms = r->rs.wait.until_ms;
    api_wait w = r->rs.wait;
    w.until_ms = r->deadline_ms;
    api_response_free(&r->rs);
    atomic_store(&r->state, RQ_WAITING);
    atomic_fetch_add(&h->suspended, 1);
    MHD_suspend_connection(r->conn);
    if (!srv_hub_wait(h->env.hub, &r->waiter, &w, wake_req, r))
        wake_req(r); /* changed meanwhile, or shutting down: run again at once */
    return MHD_YES;
}

static void offload_task(void *arg)
{
    req *r = arg;
    api_dispatch(r->h->env.api, &r->rq, &r->plan, &r->rs);
    if (r->rs.defer) { /* offloaded routes answer at once */
        api_response_free(&r->rs);
        api_problem(&r->rs, API_P_INTERNAL, "deferred answer from an offloaded route");
    }
    atomic_store(&r->state, RQ_READY);
    atomic_fetch_sub(&r->h->suspended, 1);
    MHD_resume_connection(r->conn);
}

/* The body is complete: answer, offload, or run. */
/* 503 + Retry-After: no room for the request's body (max_upload_inflight, or memory). */
static enum MHD_Result answer_overloaded(req *r)
{
    api_problem(&r->rs, API_P_UNAVAILABLE, "too many request bodies in memory; retry");
    api_response_header(&r->rs, "Retry-After", "%d", r->h->env.cfg->retry_after);
    return queue(r);
}

static enum MHD_Result body_done(req *r)
{
    srv_http *h = r->h;
    if (r->too_big) {
        api_reject_body(h->env.api, &r->plan, &r->rs);
        return queue(r);
    }
    if (r->overloaded)
        return answer_overloaded(r);
    r->rq.body = r->body;
    r->rq.body_len = r->body_len;
    if (!r->plan.offload)
        return dispatch(r);
    atomic_store(&r->state, RQ_OFFLOADED);
    atomic_fetch_add(&h->suspended, 1);
    MHD_suspend_connection(r->conn);
    if (srv_exec_submit(h->exec, offload_task, r)) {
        api_problem(&r->rs, API_P_UNAVAILABLE, "shutting down");
        atomic_store(&r->state, RQ_READY);
        atomic_fetch_sub(&h->suspended, 1);
        MHD_resume_connection(r->conn);
    }
    return MHD_YES;
}

static int64_t content_length(struct MHD_Connection *c)
{
    const char *v = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    if (!v)
        return -1;
    char *end;
    errno = 0;
    long long n = strtoll(v, &end, 10);
    return errno || *end || n < 0 ? -1 : (int64_t)n;
}

/*
 * Request framing that two HTTP parsers may read differently is refused before a byte of
 * the body is read (RFC 9112 section 6.3; the request-smuggling shapes): several
 * Content-Length fields (libmicrohttpd 0.9.75 takes the first, a proxy may take the last),
 * Content-Length together with Transfer-Encoding, and any transfer coding but "chunked"
 * (libmicrohttpd would read such a body to the end of the connection and never answer).
 * What libmicrohttpd refuses itself, before our handler runs (a Content-Length that is no
 * number, a malformed request line), it answers in its own HTML: docs/SERVICE.md.
 */
static int framing_problem(const req *r, api_response *rs)
{
    int n_cl = 0;
    const char *te = NULL;
    for (size_t i = 0; i < r->n_headers; i++) {
        if (!strcasecmp(r->headers[i].name, MHD_HTTP_HEADER_CONTENT_LENGTH))
            n_cl++;
        else if (!strcasecmp(r->headers[i].name, MHD_HTTP_HEADER_TRANSFER_ENCODING))
            te = te ? "" : r->headers[i].value; /* repeated: refused below */
    }
    if (n_cl > 1)
        api_problem(rs, API_P_INVALID_REQUEST, "%d Content-Length fields: send exactly one", n_cl);
    else if (te && n_cl)
        api_problem(rs, API_P_INVALID_REQUEST,
                    "Content-Length with Transfer-Encoding: send one of them");
    else if (te && strcasecmp(te, "chunked") != 0)
        api_problem(rs, API_P_INVALID_REQUEST,
                    "Transfer-Encoding \"%.60s\" is not supported: send Content-Length or "
                    "\"chunked\"",
                    te);
    else
        return 0;
    api_response_header(rs, "Connection", "close");
    return 1;
}

/* Whether the client sent "Expect: 100-continue" (it sends the body only after an interim
 * 100, which libmicrohttpd sends when the first call queues no answer). */
static int expects_continue(struct MHD_Connection *c)
{
    const char *e = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_EXPECT);
    return e && !strcasecmp(e, "100-continue");
}

/* First call: headers are in. Decide what can be decided without the body. */
static enum MHD_Result first_call(srv_http *h, req *r)
{
    if (framing_problem(r, &r->rs))
        return queue(r); /* before the body: libmicrohttpd drops it and closes */
    int64_t cl = content_length(r->conn);
    if (!api_prepare(h->env.api, &r->rq, cl, &r->plan, &r->rs)) {
        int body = cl > 0 || MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND,
                                                         MHD_HTTP_HEADER_TRANSFER_ENCODING);
        if (body)
            return queue(r);               /* before the body: libmicrohttpd drops it and closes */
        atomic_store(&r->state, RQ_READY); /* answer on the next call, keeping the connection */
        return MHD_YES;
    }
    r->planned = 1;
    if (cl > 0) {
        int over = reserve(r, (size_t)cl) != 0;
        if (!over && !(r->body = malloc((size_t)cl))) {
            release_budget(r);
            over = 1;
        }
        if (over && !expects_continue(r->conn)) {
            /* Read and drop the body, then answer 503 (body_done): a body within max_body is
             * cheap to drop, and an answer before it, with the body still coming, is followed
             * by libmicrohttpd's close, which a client still sending can receive as a
             * connection reset instead of the 503 (seen once in CI under load). */
            r->overloaded = 1;
            return MHD_YES;
        }
        if (over) /* the client waits for 100 Continue: answer now, it sends no body */
            return answer_overloaded(r);
        r->body_cap = (size_t)cl;
    }
    return MHD_YES;
}

static enum MHD_Result take_body(req *r, const char *data, size_t n)
{
    if (r->too_big || r->overloaded) {
        /* read and drop the rest so the 413 reaches the client; give up on floods */
        r->discarded += n;
        size_t cap = r->plan.max_body > (1u << 20) ? r->plan.max_body : (1u << 20);
        return r->discarded > 4 * cap ? MHD_NO : MHD_YES;
    }
    if (n > r->plan.max_body - r->body_len) { /* chunked or lying Content-Length */
        r->too_big = 1;
        free(r->body);
        r->body = NULL;
        r->body_len = r->body_cap = 0;
        release_budget(r);
        return MHD_YES;
    }
    if (r->body_len + n > r->body_cap) {
        size_t cap = r->body_cap ? 2 * r->body_cap : 65536;
        if (cap < r->body_len + n)
            cap = r->body_len + n;
        if (cap > r->plan.max_body)
            cap = r->plan.max_body;
        unsigned char *nb = NULL;
        if (reserve(r, cap - r->body_cap) == 0 && !(nb = realloc(r->body, cap)))
            release_budget(r); /* out of memory: answered 503 like the budget below */
        if (!nb) {
            r->overloaded = 1;
            free(r->body);
            r->body = NULL;
            r->body_len = r->body_cap = 0;
            release_budget(r);
            return MHD_YES;
        }
        r->body = nb;
        r->body_cap = cap;
    }
    memcpy(r->body + r->body_len, data, n);
    r->body_len += n;
    return MHD_YES;
}

static enum MHD_Result on_access(void *cls, struct MHD_Connection *c, const char *url,
                                 const char *method, const char *version, const char *upload_data,
                                 size_t *upload_data_size, void **con_cls)
{
    (void)version;
    srv_http *h = cls;
    req *r = *con_cls;
    if (!r) {
        if (!(r = req_new(h, c, url, method)))
            return MHD_NO;
        *con_cls = r;
        return first_call(h, r);
    }
    if (*upload_data_size) {
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        return take_body(r, upload_data, n);
    }
    switch (atomic_load(&r->state)) {
    case RQ_NEW:
        return body_done(r);
    case RQ_READY:
        return queue(r);
    case RQ_WOKEN:
        r->rq.deadline_passed = srv_now_ms() >= r->deadline_ms || srv_hub_closed(h->env.hub);
        return dispatch(r);
    default:
        return MHD_YES; /* suspended states are not called; RQ_DONE has its answer */
    }
}

static void on_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    (void)c;
    srv_http *h = cls;
    req *r = *con_cls;
    if (!r)
        return;
    double dt = srv_mono() - r->t0;
    const char *route = r->plan.route ? r->plan.route->name : "none";
    srv_metrics_http(h->env.m, route, r->status, dt);
    int quiet = r->status < 400 && !strcmp(r->method, "GET");
    srv_log(quiet ? SRV_LOG_DEBUG : SRV_LOG_INFO, "request",
            "method=%s path=%.200s route=%s status=%d ms=%.2f peer=%s%s%s%s", r->method, r->path,
            route, r->status, dt * 1e3, r->peer[0] ? r->peer : "-", r->problem ? " problem=" : "",
            r->problem ? r->problem : "",
            toe == MHD_REQUEST_TERMINATED_COMPLETED_OK ? "" : " aborted=1");
    req_free(r);
    *con_cls = NULL;
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    char buf[512];
    vsnprintf(buf, sizeof buf, fmt, ap);
    size_t n = strlen(buf);
    while (n && (buf[n - 1] == '\n' || buf[n - 1] == '\r'))
        buf[--n] = 0;
    char q[600];
    SRV_WARN("libmicrohttpd", "detail=%s", srv_log_quote(buf, q, sizeof q));
}

static void mhd_panic(void *cls, const char *file, unsigned int line, const char *reason)
{
    (void)cls;
    SRV_ERROR("libmicrohttpd panic", "file=%s line=%u reason=\"%s\"", file ? file : "-", line,
              reason ? reason : "-");
    abort();
}

/* ------------------------------------------------------------------ daemon */

static srv_status parse_addr(const char *listen, struct sockaddr_storage *ss, int *v6,
                             srv_error *err)
{
    char host[128];
    int port;
    if (srv_config_split_listen(listen, host, sizeof host, &port))
        return srv_fail(err, SRV_E_INVALID, "listen: expected HOST:PORT, got \"%s\"", listen);
    memset(ss, 0, sizeof *ss);
    struct sockaddr_in *a4 = (struct sockaddr_in *)(void *)ss;
    struct sockaddr_in6 *a6 = (struct sockaddr_in6 *)(void *)ss;
    if (!strcmp(host, "localhost"))
        snprintf(host, sizeof host, "127.0.0.1");
    if (inet_pton(AF_INET, host, &a4->sin_addr) == 1) {
        a4->sin_family = AF_INET;
        a4->sin_port = htons((uint16_t)port);
        *v6 = 0;
    } else if (inet_pton(AF_INET6, host, &a6->sin6_addr) == 1) {
        a6->sin6_family = AF_INET6;
        a6->sin6_port = htons((uint16_t)port);
        *v6 = 1;
    } else {
        return srv_fail(err, SRV_E_INVALID, "listen: \"%s\" is not an IP address", host);
    }
    return SRV_OK;
}

srv_status srv_http_start(const srv_http_env *env, srv_http **out, srv_error *err)
{
    *out = NULL;
    srv_http *h = calloc(1, sizeof *h);
    if (!h)
        return srv_fail(err, SRV_E_NOMEM, "out of memory");
    h->env = *env;
    pthread_mutex_init(&h->lock, NULL);
    atomic_init(&h->suspended, 0);
    atomic_init(&h->quiesced, 0);
    struct sockaddr_storage ss;
    int v6 = 0;
    srv_status st = parse_addr(env->cfg->listen, &ss, &v6, err);
    if (st == SRV_OK)
        st = srv_exec_create(EXEC_THREADS, &h->exec, err);
    if (st != SRV_OK) {
        free(h);
        return st;
    }
    MHD_set_panic_func(mhd_panic, NULL);
    const srv_config *cfg = env->cfg;
    /* poll(), not epoll: with epoll, MHD_quiesce_daemon (our graceful stop) races a polling
     * thread that removes the same listen FD from its epoll set, and libmicrohttpd (0.9.75,
     * still open upstream) aborts the process on the loser's ENOENT — seen 1 in 30 stops under
     * keep-alive traffic. With poll() the stop reaches each thread through its own channel. Each
     * thread polls at most connection_limit / http_threads sockets, cheap at these limits. */
    unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_POLL | MHD_ALLOW_SUSPEND_RESUME |
                     MHD_USE_ERROR_LOG | (v6 ? MHD_USE_IPv6 : 0);
    h->d = MHD_start_daemon(
        flags, 0, NULL, NULL, on_access, h, MHD_OPTION_EXTERNAL_LOGGER, mhd_log, h,
        MHD_OPTION_THREAD_POOL_SIZE, (unsigned int)cfg->http_threads, MHD_OPTION_CONNECTION_LIMIT,
        (unsigned int)cfg->connection_limit, MHD_OPTION_PER_IP_CONNECTION_LIMIT,
        (unsigned int)cfg->per_ip_limit, MHD_OPTION_CONNECTION_TIMEOUT,
        (unsigned int)cfg->connection_timeout, MHD_OPTION_CONNECTION_MEMORY_LIMIT,
        (size_t)cfg->memory_limit, MHD_OPTION_NOTIFY_COMPLETED, on_completed, h,
        MHD_OPTION_SOCK_ADDR, (struct sockaddr *)&ss, MHD_OPTION_LISTEN_BACKLOG_SIZE,
        (unsigned int)512, MHD_OPTION_STRICT_FOR_CLIENT, (int)cfg->strict_http, MHD_OPTION_END);
    if (!h->d) {
        srv_exec_destroy(h->exec);
        free(h);
        return srv_fail(err, SRV_E_IO, "cannot listen on %s: %s", cfg->listen, strerror(errno));
    }
    const union MHD_DaemonInfo *di = MHD_get_daemon_info(h->d, MHD_DAEMON_INFO_BIND_PORT);
    h->port = di ? (int)di->port : 0;
    *out = h;
    return SRV_OK;
}

int srv_http_port(const srv_http *h)
{
    return h->port;
}

void srv_http_quiesce(srv_http *h)
{
    if (atomic_exchange(&h->quiesced, 1))
        return;
    MHD_socket fd = MHD_quiesce_daemon(h->d);
    if (fd != MHD_INVALID_SOCKET)
        close(fd);
}

void srv_http_stop(srv_http *h)
{
    if (!h)
        return;
    srv_http_quiesce(h);
    pthread_mutex_lock(&h->lock);
    for (stream_ctx *sc = h->streams; sc; sc = sc->next)
        api_stream_close(sc->stream);
    pthread_mutex_unlock(&h->lock);
    srv_hub_shutdown(h->env.hub); /* parked streams and long-polls run and end */
    srv_exec_destroy(h->exec);    /* offloaded requests finish and resume */
    h->exec = NULL;
    double until = srv_mono() + STOP_WAIT_S;
    for (;;) {
        pthread_mutex_lock(&h->lock);
        int streams = h->streams != NULL;
        pthread_mutex_unlock(&h->lock);
        if ((!streams && atomic_load(&h->suspended) == 0) || srv_mono() > until)
            break;
        nanosleep(&(struct timespec){0, 10000000L}, NULL);
    }
    if (atomic_load(&h->suspended))
        SRV_WARN("connections still suspended at stop", "n=%d", atomic_load(&h->suspended));
    MHD_stop_daemon(h->d);
    pthread_mutex_destroy(&h->lock);
    free(h);
}
