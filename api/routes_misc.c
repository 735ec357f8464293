/* Liveness, readiness, metrics and the OpenAPI document. */
#include <stdlib.h>
#include <string.h>

#include "routes_internal.h"

void api_h_healthz(const api_service *s, const api_request *rq, const api_plan *plan,
                   api_response *rs)
{
    (void)s;
    (void)rq;
    (void)plan;
    api_json(rs, 200, json_pack("{s:s}", "status", "pass"));
    snprintf(rs->content_type, sizeof rs->content_type, "application/health+json");
    api_response_header(rs, "Cache-Control", "no-store");
}

void api_h_readyz(const api_service *s, const api_request *rq, const api_plan *plan,
                  api_response *rs)
{
    (void)rq;
    (void)plan;
    char why[256] = "";
    int ok = s->be.ready(s->be.self, why, sizeof why);
    if (ok)
        api_json(rs, 200, json_pack("{s:s}", "status", "pass"));
    else
        api_json(rs, 503, json_pack("{s:s, s:s}", "status", "fail", "output", why));
    snprintf(rs->content_type, sizeof rs->content_type, "application/health+json");
    api_response_header(rs, "Cache-Control", "no-store");
    if (!ok)
        api_response_header(rs, "Retry-After", "%d", s->cfg.retry_after);
}

void api_h_metrics(const api_service *s, const api_request *rq, const api_plan *plan,
                   api_response *rs)
{
    (void)rq;
    (void)plan;
    char *text = s->be.metrics(s->be.self);
    if (!text) {
        api_problem(rs, API_P_UNAVAILABLE, "out of memory");
        return;
    }
    api_response_body(rs, 200, "text/plain; version=0.0.4; charset=utf-8", text, strlen(text));
    api_response_header(rs, "Cache-Control", "no-store");
}

void api_h_openapi(const api_service *s, const api_request *rq, const api_plan *plan,
                   api_response *rs)
{
    (void)rq;
    (void)plan;
    char *copy = s->cfg.openapi ? malloc(s->cfg.openapi_len + 1) : NULL;
    if (!copy) {
        api_problem(rs, s->cfg.openapi ? API_P_UNAVAILABLE : API_P_NOT_FOUND,
                    "no OpenAPI document");
        return;
    }
    memcpy(copy, s->cfg.openapi, s->cfg.openapi_len + 1);
    api_response_body(rs, 200, "application/json", copy, s->cfg.openapi_len);
    api_response_header(rs, "Cache-Control", "public, max-age=300");
}
