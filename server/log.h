/*
 * Structured log lines to stderr, one event per line in logfmt:
 *   ts=2024-05-01T12:00:00.123Z level=info msg="job finished" job=j1f2 state=succeeded
 * `kv` is a printf format for the key=value tail (may be NULL); values with spaces must be
 * quoted by the caller (srv_log_quote helps). Thread-safe: a line is written with one
 * write(2), so lines from different threads never interleave.
 */
#ifndef GM_SRV_LOG_H
#define GM_SRV_LOG_H

#include <stddef.h>

typedef enum srv_log_level {
    SRV_LOG_DEBUG,
    SRV_LOG_INFO,
    SRV_LOG_WARN,
    SRV_LOG_ERROR
} srv_log_level;

/* Lines below `level` are dropped. */
void srv_log_set_level(srv_log_level level);
/* "debug" / "info" / "warn" / "error"; 0 or -1 for an unknown name. */
int srv_log_parse_level(const char *name, srv_log_level *out);

void srv_log(srv_log_level level, const char *msg, const char *kv, ...)
    __attribute__((format(printf, 3, 4)));

/* Quote a value for logfmt (escapes " and \, drops control characters) into out[cap]. */
const char *srv_log_quote(const char *value, char *out, size_t cap);

#define SRV_DEBUG(...) srv_log(SRV_LOG_DEBUG, __VA_ARGS__)
#define SRV_INFO(...)  srv_log(SRV_LOG_INFO, __VA_ARGS__)
#define SRV_WARN(...)  srv_log(SRV_LOG_WARN, __VA_ARGS__)
#define SRV_ERROR(...) srv_log(SRV_LOG_ERROR, __VA_ARGS__)

#endif
