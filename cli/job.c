/* Shared by `geomask run` and `geomask deform`: options, input loading, the run, artifacts. */
#include "job.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <geomask/relief.h>

#include "api_constraints.h"
#include "api_json.h"
#include "api_report.h"
#include "cli.h"
#include "render.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static gm_status out_of_memory(gm_error *e)
{
    snprintf(e->msg, sizeof e->msg, "out of memory");
    return GM_E_NOMEM;
}

static const char *need(int *i, int argc, char **argv)
{
    if (*i + 1 >= argc) {
        cli_usage_error("%s needs a value", argv[*i]);
        return NULL;
    }
    return argv[++*i];
}

/*
 * --outputs NAMES: the artifact names of SPEC section 4, as in the JSON "outputs" (so
 * gm_output_parse, which also takes textured.mtl and texture.png for their owner);
 * report.json is always written, as by the daemon. deform writes initial.ply at most.
 */
static int parse_outputs(const char *v, int full, unsigned *mask)
{
    unsigned allowed = full ? (unsigned)GM_OUTPUT_ALL : GM_OUTPUT_INITIAL | GM_OUTPUT_REPORT;
    *mask = GM_OUTPUT_REPORT;
    for (const char *p = v;;) {
        size_t len = strcspn(p, ",");
        char name[64];
        unsigned bit = 0;
        snprintf(name, sizeof name, "%.*s", (int)(len < 63 ? len : 63), p);
        if (len >= sizeof name || gm_output_parse(name, &bit) || !(bit & allowed)) {
            char valid[160] = "";
            for (unsigned b = 1; b & GM_OUTPUT_ALL; b <<= 1)
                if (b & allowed)
                    snprintf(valid + strlen(valid), sizeof valid - strlen(valid), "%s%s",
                             valid[0] ? ", " : "", gm_output_name(b));
            return cli_usage_error("--outputs: '%.*s' is not one of %s (comma-separated)", (int)len,
                                   p, valid);
        }
        *mask |= bit;
        if (!p[len])
            return 0;
        p += len + 1;
    }
}

/* "LO,HI" with 0 < LO <= HI, both finite. */
static int parse_ratio(const char *v, double ratio[2])
{
    char *end;
    errno = 0;
    ratio[0] = strtod(v, &end);
    if (end != v && *end == ',') {
        const char *hi = end + 1;
        ratio[1] = strtod(hi, &end);
        if (end != hi && !*end && !errno && ratio[0] > 0 && ratio[0] <= ratio[1] &&
            isfinite(ratio[1]))
            return 0;
    }
    return cli_usage_error("--mismatch-ratio: expected LO,HI with 0 < LO <= HI, got '%s'", v);
}

/* The options of `run` only (SPEC section 1 matching parameters, the preview): 1 when `a` is
 * not one of them, else 0 or an exit code. Ranges are checked here, with the option's name
 * and the value as typed; gm_params_check would name the JSON parameter. */
static int matching_option(cli_job *j, const char *a, int *i, int argc, char **argv)
{
    gm_params *p = &j->params;
    const char *v;
    long n;
    if (!strcmp(a, "--keep-folds")) {
        p->keep_folds = 1;
        return 0;
    } else if (!strcmp(a, "--keep-outliers")) {
        p->keep_outliers = 1;
        return 0;
    } else if (!strcmp(a, "--no-subpixel")) {
        p->subpixel = 0;
        return 0;
    } else if (!strcmp(a, "--weld")) {
        p->weld = 1;
        return 0;
    } else if (strcmp(a, "--omega") && strcmp(a, "--sigma") && strcmp(a, "--threshold") &&
               strcmp(a, "--heat-time") && strcmp(a, "--mismatch-ratio") &&
               strcmp(a, "--geodesics") && strcmp(a, "--preview") && strcmp(a, "--image-step") &&
               strcmp(a, "--grid-step") && strcmp(a, "--uv-fill") && strcmp(a, "--model") &&
               strcmp(a, "--uv-solve") && strcmp(a, "--relief") && strcmp(a, "--relief-scale") &&
               strcmp(a, "--relief-subdivide")) {
        return 1;
    }
    if (!(v = need(i, argc, argv)))
        return CLI_EXIT_USAGE;
    if (!strcmp(a, "--omega"))
        return cli_parse_real(a, v, 0.0, 1, &p->omega) ? CLI_EXIT_USAGE : 0;
    if (!strcmp(a, "--sigma"))
        return cli_parse_real(a, v, 0.0, 0, &p->sigma) ? CLI_EXIT_USAGE : 0;
    if (!strcmp(a, "--threshold"))
        return cli_parse_real(a, v, 0.0, 1, &p->threshold) ? CLI_EXIT_USAGE : 0;
    if (!strcmp(a, "--heat-time"))
        return cli_parse_real(a, v, 0.0, 0, &p->geodesics.heat_time) ? CLI_EXIT_USAGE : 0;
    if (!strcmp(a, "--mismatch-ratio"))
        return parse_ratio(v, p->mismatch_ratio);
    if (!strcmp(a, "--relief")) {
        if (cli_parse_real(a, v, -GM_RELIEF_MAX_AMPLITUDE, 0, &p->relief_amplitude))
            return CLI_EXIT_USAGE;
        if (p->relief_amplitude > GM_RELIEF_MAX_AMPLITUDE)
            return cli_usage_error("--relief: at most %g, got '%s'", GM_RELIEF_MAX_AMPLITUDE, v);
        return 0;
    }
    if (!strcmp(a, "--relief-scale")) {
        if (cli_parse_real(a, v, 0.0, 1, &p->relief_scale))
            return CLI_EXIT_USAGE;
        if (p->relief_scale > GM_RELIEF_MAX_SCALE)
            return cli_usage_error("--relief-scale: at most %g pixels, got '%s'",
                                   GM_RELIEF_MAX_SCALE, v);
        return 0;
    }
    if (!strcmp(a, "--relief-subdivide")) {
        if (cli_parse_long(a, v, 0, GM_RELIEF_MAX_SUBDIVIDE, "(midpoint levels)", &n))
            return CLI_EXIT_USAGE;
        p->relief_subdivide = (int)n;
        return 0;
    }
    if (!strcmp(a, "--geodesics")) {
        if (gm_geodesic_method_parse(v, &p->geodesics.method))
            return cli_usage_error("--geodesics: expected fmm or heat, got '%s'", v);
    } else if (!strcmp(a, "--preview")) {
        /* the preview is a PNG: a name promising another format would be a lie */
        size_t len = strlen(v);
        if (len < 4 || strcasecmp(v + len - 4, ".png") != 0)
            return cli_usage_error("--preview: '%s': the preview is a PNG image; give a file "
                                   "name ending in .png",
                                   v);
        j->preview_path = v;
    } else if (!strcmp(a, "--image-step")) {
        /* 16 is gm_params_check's bound */
        if (cli_parse_long(a, v, 0, 16, "(0 = automatic)", &n))
            return CLI_EXIT_USAGE;
        p->image_step = (int)n;
    } else if (!strcmp(a, "--grid-step")) {
        if (cli_parse_long(a, v, 0, GM_GRID_STEP_MAX, "(0 = automatic)", &n))
            return CLI_EXIT_USAGE;
        p->grid_step = (int)n;
    } else if (!strcmp(a, "--model")) {
        if (gm_model_parse(v, &p->model))
            return cli_usage_error(
                "--model: expected auto, geodesic, isometric or camera, got '%s'", v);
    } else if (!strcmp(a, "--uv-solve")) {
        if (gm_uv_solve_parse(v, &p->uv_solve))
            return cli_usage_error("--uv-solve: expected auto, arap, asap or none, got '%s'", v);
    } else if (gm_uv_fill_parse(v, &p->uv_fill)) {
        return cli_usage_error("--uv-fill: expected harmonic or none, got '%s'", v);
    }
    return 0;
}

/* BYTES with an optional k, M, G suffix (binary, as geomaskd's settings). */
static int parse_bytes(const char *opt, const char *v, int64_t *out)
{
    char *end;
    errno = 0;
    double n = strtod(v, &end);
    double mul = *end == 'k' || *end == 'K'   ? 1024.0
                 : *end == 'm' || *end == 'M' ? 1048576.0
                 : *end == 'g' || *end == 'G' ? 1073741824.0
                                              : 1.0;
    if (mul > 1.0)
        end++;
    if (end == v || *end || errno || !(n >= 0) || n * mul > 9e18)
        return cli_usage_error("%s: expected bytes with an optional k, M or G suffix (0 = no "
                               "check), got '%s'",
                               opt, v);
    *out = (int64_t)(n * mul);
    return 0;
}

/* What the machine can give a new process without swapping: MemAvailable (Linux 3.14+),
 * else the physical memory. */
static int64_t available_memory(void)
{
    FILE *f = fopen("/proc/meminfo", "r");
    char line[128];
    long long kb = -1;
    while (f && fgets(line, sizeof line, f))
        if (sscanf(line, "MemAvailable: %lld kB", &kb) == 1)
            break;
    if (f)
        fclose(f);
    if (kb > 0)
        return (int64_t)kb * 1024;
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
    return pages > 0 && page > 0 ? (int64_t)pages * page : INT64_MAX;
}

static double gib(int64_t b)
{
    return (double)b / 1073741824.0;
}

/* Memory admission: refuse, before any work, a run that cannot fit (exit 4, "over a
 * limit"), with the estimate in the message. */
static int check_memory(const cli_job *j)
{
    if (j->max_memory == 0)
        return 0;
    int64_t limit = j->max_memory > 0 ? j->max_memory : available_memory();
    gm_memory_estimate e;
    gm_estimate_memory(j->mesh, gm_image_width(j->image), gm_image_height(j->image), j->k,
                       &j->params, &e);
    if (e.total <= limit)
        return 0;
    fprintf(stderr,
            "geomask: this run needs about %.2f GiB of memory (estimated for a %lld x %lld image, "
            "%zu vertices, %zu constraints; most at %s), more than the %.2f GiB %s: use a "
            "smaller image, or --max-memory to set the limit\n",
            gib(e.total), (long long)gm_image_width(j->image), (long long)gm_image_height(j->image),
            gm_mesh_vertex_count(j->mesh), j->k, gm_stage_name(e.peak_stage), gib(limit),
            j->max_memory > 0 ? "of --max-memory" : "available");
    return CLI_EXIT_LIMIT;
}

int cli_job_options(cli_job *j, int argc, char **argv, int full, const char *usage)
{
    memset(j, 0, sizeof *j);
    j->max_memory = -1;
    gm_params_init(&j->params);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v;
        long n;
        int rc = 0;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(usage, stdout);
            return -1;
        } else if (!strcmp(a, "--mesh")) {
            if (!(j->mesh_path = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--image")) {
            if (!(j->image_path = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--constraints")) {
            if (!(j->constraints_path = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--out")) {
            if (!(j->out_dir = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--quiet") || !strcmp(a, "-q")) {
            j->quiet = 1;
        } else if (!strcmp(a, "--max-memory")) {
            if (!(v = need(&i, argc, argv)) || parse_bytes(a, v, &j->max_memory))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--smoothness")) {
            if (!(v = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
            if (gm_smoothness_parse(v, &j->params.smoothness))
                return cli_usage_error("--smoothness: expected thin_plate or paper, got '%s'", v);
        } else if (!strcmp(a, "--solver")) {
            if (!(v = need(&i, argc, argv)))
                return CLI_EXIT_USAGE;
            if (gm_solver_parse(v, &j->params.solver))
                return cli_usage_error("--solver: expected auto, direct or multigrid, got '%s'", v);
        } else if (!strcmp(a, "--outputs")) {
            if (!(v = need(&i, argc, argv)) || parse_outputs(v, full, &j->params.outputs))
                return CLI_EXIT_USAGE;
        } else if (!strcmp(a, "--threads")) {
            /* 256 is gm_params_check's bound (and the daemon's, which answers 422) */
            if (!(v = need(&i, argc, argv)) || cli_parse_long(a, v, 0, 256, "(0 = all cores)", &n))
                return CLI_EXIT_USAGE;
            j->params.threads = (int)n;
        } else if (!full || (rc = matching_option(j, a, &i, argc, argv)) == 1) {
            return cli_usage_error("unknown option '%s' (see --help)", a);
        } else if (rc) {
            return rc;
        }
    }
    if (!j->mesh_path || !j->image_path || !j->constraints_path || !j->out_dir)
        return cli_usage_error("--mesh, --image, --constraints and --out are required "
                               "(see --help)");
    gm_error e;
    gm_error_clear(&e);
    gm_status st = gm_params_check(&j->params, &e);
    if (st != GM_OK) /* the upper bounds (GM_PARAM_*_MAX) are the engine's */
        return cli_usage_error("%s", e.msg);
    return 0;
}

int cli_job_load(cli_job *j, double *seconds)
{
    double t0 = now();
    size_t n;
    gm_error e;
    gm_error_clear(&e);
    unsigned char *data = cli_read_file(j->mesh_path, &n);
    if (!data)
        return CLI_EXIT_INPUT;
    gm_status st = gm_mesh_parse(data, n, NULL, &j->mesh, &e);
    free(data);
    if (st != GM_OK) {
        char what[1100];
        snprintf(what, sizeof what, "mesh %s", j->mesh_path);
        return cli_fail(what, st, &e);
    }
    if (!(data = cli_read_file(j->image_path, &n)))
        return CLI_EXIT_INPUT;
    st = gm_image_decode(data, n, NULL, &j->image, &e);
    free(data);
    if (st != GM_OK) {
        char what[1100];
        snprintf(what, sizeof what, "image %s", j->image_path);
        return cli_fail(what, st, &e);
    }
    if (!(data = cli_read_file(j->constraints_path, &n)))
        return CLI_EXIT_INPUT;
    st = api_constraints_parse((const char *)data, n, &j->constraints, &j->k, &e);
    free(data);
    if (st == GM_OK)
        st = gm_pipeline_check_constraints(j->constraints, j->k, j->mesh, gm_image_width(j->image),
                                           gm_image_height(j->image), &j->params, &e);
    if (st != GM_OK) {
        char what[1100];
        snprintf(what, sizeof what, "constraints %s", j->constraints_path);
        return cli_fail(what, st, &e);
    }
    *seconds = now() - t0;
    return 0;
}

/* ---- artifacts: temp files, renamed into place when the whole run succeeded ---- */

/* A run writes at most this many files (SPEC section 4 artifacts + report.json). */
#define MAX_FILES 16

/* The artifacts open at once (gm_pipeline_write with a concurrent writer opens them all,
 * then two threads write them, each file from one), each with its temp file. */
typedef struct open_file {
    FILE *f;
    char name[64];
    char tmp[4096], path[4096];
} open_file;

typedef struct dir_writer {
    const char *dir;
    open_file open[MAX_FILES];
    size_t n; /* finished temp files, renamed by dw_commit */
    char done_tmp[MAX_FILES][4096], done_path[MAX_FILES][4096];
} dir_writer;

static int file_write(void *user, const void *data, size_t size)
{
    open_file *o = user;
    return fwrite(data, 1, size, o->f) == size ? 0 : -1;
}

static gm_status dw_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    dir_writer *w = user;
    open_file *o = NULL;
    size_t busy = 0;
    for (size_t i = MAX_FILES; i-- > 0;) {
        busy += w->open[i].f != NULL;
        if (!w->open[i].f)
            o = &w->open[i]; /* the first free one */
    }
    if (!o || w->n + busy >= MAX_FILES || strlen(name) >= sizeof o->name) {
        snprintf(err->msg, sizeof err->msg, "cannot create %.150s/%.40s: too many files", w->dir,
                 name);
        return GM_E_CALLBACK;
    }
    snprintf(o->name, sizeof o->name, "%s", name);
    snprintf(o->path, sizeof o->path, "%s/%s", w->dir, name);
    snprintf(o->tmp, sizeof o->tmp, "%s/.%s.tmp%ld", w->dir, name, (long)getpid());
    o->f = fopen(o->tmp, "wb");
    if (!o->f) {
        snprintf(err->msg, sizeof err->msg, "cannot create %.200s: %s", o->path, strerror(errno));
        return GM_E_CALLBACK;
    }
    *sink = (gm_sink){file_write, o};
    return GM_OK;
}

static gm_status dw_close(void *user, const char *name, int ok, gm_error *err)
{
    dir_writer *w = user;
    open_file *o = NULL;
    for (size_t i = 0; i < MAX_FILES && !o; i++)
        if (w->open[i].f && !strcmp(w->open[i].name, name))
            o = &w->open[i];
    if (!o) {
        if (err)
            snprintf(err->msg, sizeof err->msg, "%.60s was not open", name);
        return GM_E_CALLBACK;
    }
    int closed = fclose(o->f) == 0;
    o->f = NULL;
    if (!ok || !closed) {
        if (err && ok)
            snprintf(err->msg, sizeof err->msg, "cannot write %.200s: %s", o->path,
                     strerror(errno));
        unlink(o->tmp);
        return GM_E_CALLBACK;
    }
    memcpy(w->done_tmp[w->n], o->tmp, sizeof o->tmp);
    memcpy(w->done_path[w->n++], o->path, sizeof o->path);
    return GM_OK;
}

/* A failed run leaves no artifact behind (neither half of them nor stale temp files). */
static void dw_discard(dir_writer *w)
{
    for (size_t i = 0; i < w->n; i++)
        unlink(w->done_tmp[i]);
    w->n = 0;
}

/* Everything was written: put it in place (report.json last, so that a reader who sees the
 * report sees the files it describes). */
static int dw_commit(dir_writer *w)
{
    /* a name taken by a directory cannot be replaced: find out before renaming anything */
    for (size_t i = 0; i < w->n; i++) {
        struct stat sb;
        if (stat(w->done_path[i], &sb) == 0 && S_ISDIR(sb.st_mode)) {
            fprintf(stderr, "geomask: cannot write %s: it is a directory\n", w->done_path[i]);
            dw_discard(w);
            return -1;
        }
    }
    for (size_t i = 0; i < w->n; i++)
        if (rename(w->done_tmp[i], w->done_path[i]) != 0) {
            fprintf(stderr, "geomask: cannot write %s: %s\n", w->done_path[i], strerror(errno));
            for (size_t j = i; j < w->n; j++)
                unlink(w->done_tmp[j]);
            w->n = 0;
            return -1;
        }
    w->n = 0;
    return 0;
}

/* report.json as one more temp file of the run. */
static int dw_add(dir_writer *w, const char *name, const char *text)
{
    gm_sink sink;
    gm_error e;
    gm_error_clear(&e);
    if (dw_open(w, name, &sink, &e) != GM_OK) {
        fprintf(stderr, "geomask: %s\n", e.msg);
        return -1;
    }
    int ok = sink.write(sink.user, text, strlen(text)) == 0;
    if (dw_close(w, name, ok, &e) != GM_OK) {
        fprintf(stderr, "geomask: cannot write %s/%s\n", w->dir, name);
        return -1;
    }
    return 0;
}

static void summary(const cli_job *j, const gm_result_info *in, int initial_only)
{
    if (j->quiet)
        return;
    if (initial_only) {
        printf("initial deformation %lldx%lld: residual %.2e, anchor rms %.3g, %.2f s -> %s\n",
               (long long)in->width, (long long)in->height, in->deform_initial.residual,
               in->deform_initial.anchor_rms, in->total_seconds, j->out_dir);
        return;
    }
    const gm_metrics *m = &in->metrics;
    printf("coverage %.3f, flips %.2f%%, constraint residual %.2e, fit mean %.2e, %zu mismatch "
           "pair(s), %.2f s -> %s\n",
           m->coverage, 100.0 * m->uv_flipped, m->constraint_residual, m->fit_mean, in->n_pairs,
           in->total_seconds, j->out_dir);
    for (size_t i = 0; i < in->n_warnings; i++)
        fprintf(stderr, "geomask: warning: %s\n", in->warnings[i]);
}

int cli_job_run(cli_job *j, int initial_only)
{
    /* Where the results go is settled before the run: a path that cannot be written should
     * not cost one. After loading, so that wrong inputs leave no empty --out behind; --out
     * before --preview, which may lie inside it. */
    int rc = 0;
    double load = 0;
    if ((rc = cli_job_load(j, &load)) || (rc = check_memory(j)))
        return rc;
    if (cli_mkdirs(j->out_dir)) /* the user's path, before any processing */
        return CLI_EXIT_INPUT;
    if (j->preview_path && !initial_only &&
        (rc = cli_check_output_file("--preview", j->preview_path)))
        return rc;
    cli_progress bar;
    cli_progress_init(&bar);
    gm_progress pr = cli_progress_engine(&bar);
    gm_job job = {j->mesh,      j->image, j->constraints, j->k, j->params, load,
                  initial_only, NULL,     NULL,           NULL, NULL};
    gm_result *r = NULL;
    gm_error e;
    gm_error_clear(&e);
    gm_status st = gm_pipeline_run(&job, &pr, &r, &e);
    dir_writer *w = calloc(1, sizeof *w);
    if (!w)
        st = out_of_memory(&e);
    if (st == GM_OK) {
        w->dir = j->out_dir;
        gm_artifact_writer aw = {w, dw_open, dw_close, 1};
        st = gm_pipeline_write(r, &job, &aw, &pr, &e);
    }
    cli_progress_done(&bar);
    if (st != GM_OK) {
        if (w)
            dw_discard(w);
        free(w);
        gm_result_free(r);
        return cli_fail(initial_only ? "deform" : "run", st, &e);
    }
    json_t *rep = api_report_json(&job, r);
    struct rusage ru;
    if (rep && getrusage(RUSAGE_SELF, &ru) == 0) /* the process's peak, beside the estimate */
        json_object_set_new(json_object_get(rep, "memory"), "peak_rss_bytes",
                            json_integer((json_int_t)ru.ru_maxrss * 1024));
    char *text = rep ? api_json_text(rep, JSON_INDENT(2)) : NULL;
    json_decref(rep);
    rc = text ? dw_add(w, "report.json", text) : -1;
    if (!text)
        fprintf(stderr, "geomask: cannot render report.json\n");
    free(text);
    if (rc == 0 && j->preview_path && !initial_only && cli_preview(j->preview_path, &job, r, 640))
        rc = -1;
    if (rc == 0)
        rc = dw_commit(w);
    else
        dw_discard(w);
    free(w);
    if (rc == 0)
        summary(j, gm_result_info_get(r), initial_only);
    gm_result_free(r);
    return rc == 0 ? CLI_EXIT_OK : CLI_EXIT_FAILED;
}

void cli_job_free(cli_job *j)
{
    gm_mesh_free(j->mesh);
    gm_image_free(j->image);
    free(j->constraints);
}
