/* A job's artifacts as blobs (artifacts.h). */
#include "artifacts.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *media_type(const char *name)
{
    const char *dot = strrchr(name, '.');
    if (dot && !strcmp(dot, ".obj"))
        return "model/obj";
    if (dot && !strcmp(dot, ".mtl"))
        return "model/mtl";
    if (dot && !strcmp(dot, ".glb"))
        return "model/gltf-binary";
    if (dot && !strcmp(dot, ".png"))
        return "image/png";
    if (dot && !strcmp(dot, ".json"))
        return "application/json";
    return "application/octet-stream"; /* PLY has no registered media type */
}

static int aw_sink(void *user, const void *data, size_t size)
{
    return blobs_writer_write(user, data, size);
}

static gm_status aw_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    srv_artifacts *a = user;
    srv_error e;
    size_t at = API_MAX_ARTIFACTS, open = 0;
    for (size_t i = API_MAX_ARTIFACTS; i-- > 0;) {
        open += a->open[i] != NULL;
        if (!a->open[i])
            at = i; /* the first free one */
    }
    blobs_writer *bw = NULL;
    if (a->n + open >= API_MAX_ARTIFACTS || at == API_MAX_ARTIFACTS ||
        strlen(name) >= sizeof a->open_name[0] || !(bw = malloc(sizeof *bw)) ||
        blobs_writer_open(a->b, bw, &e) != SRV_OK) {
        free(bw);
        snprintf(err->msg, sizeof err->msg, "cannot create artifact %s", name);
        return GM_E_CALLBACK;
    }
    a->open[at] = bw;
    snprintf(a->open_name[at], sizeof a->open_name[at], "%s", name);
    *sink = (gm_sink){aw_sink, bw};
    return GM_OK;
}

static gm_status aw_close(void *user, const char *name, int ok, gm_error *err)
{
    srv_artifacts *a = user;
    srv_error e;
    size_t at = 0;
    while (at < API_MAX_ARTIFACTS && !(a->open[at] && !strcmp(a->open_name[at], name)))
        at++;
    if (at == API_MAX_ARTIFACTS) {
        if (err)
            snprintf(err->msg, sizeof err->msg, "artifact %.40s was not open", name);
        return GM_E_CALLBACK;
    }
    blobs_writer *bw = a->open[at];
    a->open[at] = NULL;
    gm_status st = GM_OK;
    api_artifact *art = &a->arts[a->n];
    uint64_t size = 0;
    if (!ok) {
        blobs_writer_abort(bw);
        st = GM_E_CALLBACK;
    } else if (blobs_writer_commit(bw, art->sha256, &size, &e) != SRV_OK) {
        if (err)
            snprintf(err->msg, sizeof err->msg, "artifact %.40s: %.200s", name, e.msg);
        st = GM_E_CALLBACK;
    } else {
        snprintf(art->name, sizeof art->name, "%s", name);
        snprintf(art->media_type, sizeof art->media_type, "%s", media_type(name));
        art->size = (int64_t)size;
        a->n++;
    }
    free(bw);
    return st;
}

gm_artifact_writer srv_artifacts_writer(srv_artifacts *a)
{
    return (gm_artifact_writer){a, aw_open, aw_close, 1};
}
