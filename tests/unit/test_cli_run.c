/*
 * `geomask example`, `run`, `deform` and `geodesics` run as a user runs them: the built
 * binary (as test_cli_info.c does), checking what it writes, its messages and exit codes
 * (cli/cli.h). The inputs are the command's own example at a small size, so each run takes
 * well under a second.
 */
#include <errno.h>
#include <stdarg.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <jansson.h>

#include <geomask/image.h>
#include <geomask/mesh.h>

#include "harness.h"

typedef struct run_result {
    int exit_code;
    char out[8192];
    char err[8192];
} run_result;

/* Run `geomask ARGS` (a printf format; quote paths in it) with stdout and stderr captured. */
static void run(run_result *r, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void run(run_result *r, const char *fmt, ...)
{
    char args[3000], out_path[512], err_path[512], cmd[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(args, sizeof args, fmt, ap);
    va_end(ap);
    snprintf(out_path, sizeof out_path, "%s/out.txt", gmt_tmpdir());
    snprintf(err_path, sizeof err_path, "%s/err.txt", gmt_tmpdir());
    snprintf(cmd, sizeof cmd, "'%s/cli/geomask' %s >'%s' 2>'%s'", GM_BINARY_DIR, args, out_path,
             err_path);
    int status = system(cmd);
    r->exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    gmt_read_text(out_path, r->out, sizeof r->out);
    gmt_read_text(err_path, r->err, sizeof r->err);
}

/* tmpdir/name (one of four rotating buffers). */
static const char *tmp(const char *name)
{
    static char buf[4][1024];
    static int slot;
    char *p = buf[slot++ & 3];
    snprintf(p, sizeof buf[0], "%s/%s", gmt_tmpdir(), name);
    return p;
}

static int exists(const char *dir, const char *name)
{
    char path[2600];
    struct stat st;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return stat(path, &st) == 0;
}

/* The example at 12 cells and 48 pixels, written once into tmpdir/ex. */
static const char *example(void)
{
    static char dir[1024];
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "%s", tmp("ex"));
        run_result r;
        run(&r, "example --out '%s' --cells 12 --size 48", dir);
        CHECK_MSG(r.exit_code == 0, "example: exit %d: %s", r.exit_code, r.err);
    }
    return dir;
}

/* `run` on the example into tmpdir/OUT with extra options. */
static void run_example(run_result *r, const char *command, const char *out, const char *opts)
{
    const char *ex = example();
    run(r,
        "%s --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
        "--out '%s' --quiet %s",
        command, ex, ex, ex, tmp(out), opts);
}

/* Every vertex of the example's mesh is in a face, its constraints are on distinct vertices
 * and `geomask run` accepts them: at 9 cells two landmarks used to share a vertex, and the
 * default mesh had 68 vertices in no face. */
static void test_example_is_clean_and_runs(void)
{
    static const int cells[] = {8, 9, 13, 0 /* the default, 96 */};
    for (size_t c = 0; c < sizeof cells / sizeof cells[0]; c++) {
        char name[64], cells_opt[32] = "";
        snprintf(name, sizeof name, "ex%d", cells[c]);
        if (cells[c])
            snprintf(cells_opt, sizeof cells_opt, "--cells %d", cells[c]);
        const char *dir = tmp(name);
        run_result r;
        run(&r, "example --out '%s' --size 48 %s", dir, cells_opt);
        CHECK_MSG(r.exit_code == 0, "cells %d: example exit %d: %s", cells[c], r.exit_code, r.err);

        run(&r, "info '%s/face.obj'", dir);
        json_t *info = json_loads(r.out, 0, NULL);
        CHECK_MSG(json_is_object(info), "cells %d: info printed %s%s", cells[c], r.out, r.err);
        json_int_t unref = json_integer_value(json_object_get(info, "unreferenced_vertices"));
        json_int_t nv = json_integer_value(json_object_get(info, "vertices"));
        CHECK_MSG(unref == 0, "cells %d: %lld unreferenced vertices", cells[c], (long long)unref);
        CHECK_MSG(nv > 12, "cells %d: %lld vertices", cells[c], (long long)nv);
        json_decref(info);

        char path[1200];
        snprintf(path, sizeof path, "%s/face.json", dir);
        json_t *cj = json_load_file(path, 0, NULL);
        json_t *list = json_object_get(cj, "constraints");
        CHECK_EQ_INT(json_array_size(list), 12);
        for (size_t a = 0; a < json_array_size(list); a++)
            for (size_t b = a + 1; b < json_array_size(list); b++) {
                json_int_t va =
                    json_integer_value(json_object_get(json_array_get(list, a), "vertex"));
                json_int_t vb =
                    json_integer_value(json_object_get(json_array_get(list, b), "vertex"));
                CHECK_MSG(va != vb, "cells %d: constraints %zu and %zu on vertex %lld", cells[c], a,
                          b, (long long)va);
            }
        json_decref(cj);

        snprintf(name, sizeof name, "ex%d-run", cells[c]);
        run(&r,
            "run --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
            "--out '%s' --quiet",
            dir, dir, dir, tmp(name));
        CHECK_MSG(r.exit_code == 0, "cells %d: run exit %d: %s", cells[c], r.exit_code, r.err);
        CHECK(exists(tmp(name), "report.json"));
    }
}

static void check_outputs_in_report(const char *dir, const char *const *want, size_t n)
{
    char path[1200];
    snprintf(path, sizeof path, "%s/report.json", dir);
    json_t *rep = json_load_file(path, 0, NULL);
    json_t *outs = json_object_get(json_object_get(rep, "params"), "outputs");
    CHECK_MSG(json_array_size(outs) == n, "report.json params.outputs has %zu names",
              json_array_size(outs));
    for (size_t i = 0; i < n && i < json_array_size(outs); i++)
        CHECK_STR_EQ(json_string_value(json_array_get(outs, i)), want[i]);
    json_decref(rep);
}

/* --outputs selects the artifacts of SPEC section 4 by their JSON names; report.json is
 * always written; a wrong name is a usage error naming it and listing the valid ones. */
static void test_outputs(void)
{
    run_result r;
    run_example(&r, "run", "outs", "--outputs surface.ply,textured.obj");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    const char *dir = tmp("outs");
    CHECK(exists(dir, "surface.ply"));
    CHECK(exists(dir, "textured.obj"));
    CHECK(exists(dir, "textured.mtl"));
    CHECK(exists(dir, "texture.png"));
    CHECK(exists(dir, "report.json"));
    CHECK(!exists(dir, "initial.ply"));
    CHECK(!exists(dir, "textured.ply"));
    CHECK(!exists(dir, "textured.glb"));
    static const char *const want[] = {"surface.ply", "textured.obj", "report.json"};
    check_outputs_in_report(dir, want, 3);

    run_example(&r, "run", "outs-bad", "--outputs surface.ply,bogus.ply");
    CHECK_EQ_INT(r.exit_code, 2);
    CHECK_CONTAINS(r.err, "'bogus.ply'");
    static const char *const all[] = {"surface.ply",  "initial.ply", "textured.obj",
                                      "textured.ply", "report.json", "textured.glb"};
    for (size_t i = 0; i < 6; i++)
        CHECK_CONTAINS(r.err, all[i]);
    CHECK(!exists(tmp("outs-bad"), "report.json"));
    run_example(&r, "run", "outs-bad", "--outputs 'surface.ply,'");
    CHECK_EQ_INT(r.exit_code, 2);
    CHECK_CONTAINS(r.err, "''");

    /* deform writes initial.ply at most */
    run_example(&r, "deform", "outs-deform", "--outputs report.json");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    CHECK(exists(tmp("outs-deform"), "report.json"));
    CHECK(!exists(tmp("outs-deform"), "initial.ply"));
    run_example(&r, "deform", "outs-deform2", "--outputs surface.ply");
    CHECK_EQ_INT(r.exit_code, 2);
    CHECK_CONTAINS(r.err, "'surface.ply' is not one of initial.ply, report.json");

    run(&r, "run --help");
    CHECK_CONTAINS(r.out, "--outputs A,B,...");
    run(&r, "deform --help");
    CHECK_CONTAINS(r.out, "--outputs");
}

/* Out-of-range numbers are refused with the option's name and the value as typed, never
 * clamped (--image-step 5000 used to become 1000 and be refused as "image_step ... got
 * 1000"; --threads 300 silently became 256). */
static void test_numbers_refused_not_clamped(void)
{
    static const struct {
        const char *command, *option, *value;
    } cases[] = {
        {"run", "--image-step", "5000"},
        {"run", "--image-step", "17"},
        {"run", "--grid-step", "17"},
        {"run", "--grid-step", "-1"},
        {"run", "--threads", "300"},
        {"run", "--threads", "-1"},
        {"run", "--omega", "0"},
        {"run", "--sigma", "-1"},
        {"run", "--threshold", "inf"},
        {"run", "--heat-time", "-0.5"},
        {"run", "--mismatch-ratio", "2,1"},
        {"run", "--mismatch-ratio", "0.8"},
        {"deform", "--threads", "300"},
        {"geodesics", "--threads", "300"},
        {"geodesics", "--heat-time", "-1"},
        {"example", "--size", "5"},
        {"example", "--cells", "7"},
        {"run", "--relief-subdivide", "-1"},
        {"run", "--relief-scale", "0"},
        {"run", "--relief-scale", "65"},
        {"run", "--relief-subdivide", "5"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *c = cases[i].command, *base = "--mesh m.obj --image i.png --constraints c.json";
        if (!strcmp(c, "geodesics"))
            base = "--mesh m.obj --sources 0";
        else if (!strcmp(c, "example"))
            base = "";
        run_result r;
        run(&r, "%s %s --out '%s' %s '%s'", c, base, tmp("nums"), cases[i].option, cases[i].value);
        CHECK_MSG(r.exit_code == 2, "%s %s %s: exit %d", cases[i].command, cases[i].option,
                  cases[i].value, r.exit_code);
        char typed[64], json_name[64];
        snprintf(typed, sizeof typed, "'%s'", cases[i].value);
        CHECK_CONTAINS(r.err, cases[i].option);
        CHECK_CONTAINS(r.err, typed);
        /* the engine's wording names the JSON parameter ("image_step must be ...") */
        snprintf(json_name, sizeof json_name, "%s must", cases[i].option + 2);
        for (char *p = json_name; *p; p++)
            *p = *p == '-' ? '_' : *p;
        CHECK_MSG(!strstr(r.err, json_name), "%s", r.err);
        CHECK_MSG(!strstr(r.err, "1000"), "%s", r.err);
    }
    /* the bounds themselves are accepted */
    run_result r;
    run_example(&r, "deform", "threads256", "--threads 256 --outputs report.json");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
}

/* An option given last without its value says so, in every subcommand (example --size used
 * to be "unknown option"). */
static void test_missing_values(void)
{
    static const char *const cases[][2] = {
        {"example", "--out"},       {"example", "--size"},
        {"example", "--cells"},     {"run", "--mesh"},
        {"run", "--out"},           {"run", "--outputs"},
        {"run", "--image-step"},    {"run", "--omega"},
        {"run", "--preview"},       {"run", "--heat-time"},
        {"run", "--threads"},       {"deform", "--outputs"},
        {"deform", "--smoothness"}, {"geodesics", "--mesh"},
        {"geodesics", "--sources"}, {"geodesics", "--heat-time"},
        {"geodesics", "--threads"}, {"geodesics", "--format"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        run_result r;
        run(&r, "%s %s", cases[i][0], cases[i][1]);
        CHECK_MSG(r.exit_code == 2, "%s %s: exit %d", cases[i][0], cases[i][1], r.exit_code);
        char want[96];
        snprintf(want, sizeof want, "%s needs a value", cases[i][1]);
        CHECK_CONTAINS(r.err, want);
    }
    static const char *const commands[] = {"example", "run", "deform", "geodesics"};
    for (size_t i = 0; i < 4; i++) {
        run_result r;
        run(&r, "%s --frobnicate", commands[i]);
        CHECK_EQ_INT(r.exit_code, 2);
        CHECK_CONTAINS(r.err, "unknown option '--frobnicate'");
    }
}

/* A mesh that does not parse is named, as `run` and `info` name it. */
static void test_geodesics_names_the_mesh(void)
{
    const char *mesh = tmp("broken.obj");
    FILE *f = fopen(mesh, "wb");
    fputs("v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", f);
    fclose(f);
    run_result r;
    run(&r, "geodesics --mesh '%s' --sources 0 --out '%s'", mesh, tmp("broken.f32"));
    CHECK_EQ_INT(r.exit_code, 3);
    CHECK_CONTAINS(r.err, mesh);
    CHECK_CONTAINS(r.err, "line 2");
}

/* Output paths are checked before any work, and the messages name the user's path (not a
 * temporary file): --preview into a missing directory used to fail after the whole run. */
static void test_output_paths_checked_first(void)
{
    const char *ex = example();
    char preview[1200];
    snprintf(preview, sizeof preview, "%s/missing/x.png", tmp("nowhere"));
    run_result r;
    /* wrong inputs are reported first and leave no --out behind */
    run(&r,
        "run --mesh '%s/none.obj' --image '%s/face.png' --constraints '%s/face.json' "
        "--out '%s' --preview '%s'",
        ex, ex, ex, tmp("early"), preview);
    CHECK_EQ_INT(r.exit_code, 3);
    CHECK_CONTAINS(r.err, "none.obj");
    CHECK(!exists(tmp("early"), ""));
    /* good inputs: the preview's missing directory is refused before the run */
    run(&r,
        "run --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
        "--out '%s' --preview '%s'",
        ex, ex, ex, tmp("early"), preview);
    CHECK_EQ_INT(r.exit_code, 3); /* the user's path: invalid input, not a failed run */
    CHECK_CONTAINS(r.err, preview);
    CHECK_CONTAINS(r.err, "--preview");
    CHECK_MSG(!strstr(r.err, ".tmp"), "%s", r.err);
    CHECK(!exists(tmp("early"), "report.json"));
    CHECK(r.out[0] == 0);

    /* the preview is a PNG: another extension is refused up front (it wrote PNG bytes into
     * p.jpg), whatever its case; .PNG is fine */
    static const char *const wrong[] = {"p.jpg", "p.JPEG", "p", "png", "p.png.txt"};
    for (size_t i = 0; i < sizeof wrong / sizeof *wrong; i++) {
        run(&r,
            "run --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
            "--out '%s' --preview '%s/%s'",
            ex, ex, ex, tmp("ext"), tmp("ext"), wrong[i]);
        CHECK_EQ_INT(r.exit_code, 2);
        CHECK_CONTAINS(r.err, wrong[i]);
        CHECK_CONTAINS(r.err, ".png");
        CHECK(!exists(tmp("ext"), ""));
    }

    /* --out is created with its parents, so a preview inside it works */
    char out[1200];
    snprintf(out, sizeof out, "%s/a/b", tmp("nested"));
    run(&r,
        "run --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
        "--out '%s' --preview '%s/p.PNG' --outputs surface.ply --quiet",
        ex, ex, ex, out, out);
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    CHECK(exists(out, "p.PNG"));
    /* two 640-pixel panels, each labelled in dark ink on its top band, a rule between */
    char pp[1300];
    snprintf(pp, sizeof pp, "%s/p.PNG", out);
    size_t n = 0;
    unsigned char *png = gmt_read_file(pp, &n);
    gm_image *im = NULL;
    gm_error e;
    CHECK_OK(gm_image_decode(png, n, NULL, &im, &e), &e);
    if (im && gm_image_width(im) == 1280 && gm_image_height(im) == 640) {
        const uint8_t *px = gm_image_pixels(im);
        int ink[2] = {0, 0};
        for (int y = 0; y < 22; y++)
            for (int x = 0; x < 1280; x++)
                ink[x >= 640] += px[3 * (y * 1280 + x)] == 40;
        CHECK_MSG(ink[0] > 100 && ink[1] > 100, "label pixels %d, %d", ink[0], ink[1]);
        CHECK(px[3 * (320 * 1280 + 640)] == 200);
    } else {
        CHECK_MSG(0, "preview is not 1280 x 640");
    }
    gm_image_free(im);
    free(png);

    /* --out under a file */
    const char *file = tmp("plain.txt");
    FILE *f = fopen(file, "wb");
    fputs("x\n", f);
    fclose(f);
    run(&r,
        "run --mesh '%s/face.obj' --image '%s/face.png' --constraints '%s/face.json' "
        "--out '%s/sub'",
        ex, ex, ex, file);
    CHECK_EQ_INT(r.exit_code, 3);
    CHECK_CONTAINS(r.err, "plain.txt");
    CHECK(r.out[0] == 0);

    run(&r, "geodesics --mesh '%s/face.obj' --sources 0 --out '%s'", ex, preview);
    CHECK_EQ_INT(r.exit_code, 3);
    CHECK_CONTAINS(r.err, preview);
    CHECK_MSG(r.out[0] == 0, "computed before failing: %s", r.out);
}

static const char *help_line(const char *help, const char *option, char *line, size_t cap)
{
    const char *p = strstr(help, option);
    line[0] = 0;
    if (p) {
        p += strspn(p, "\n ");
        size_t n = strcspn(p, "\n");
        snprintf(line, cap, "%.*s", (int)n, p);
    }
    return line;
}

/* --heat-time 0 is automatic (the surface kind's default: 1 on meshes) in both helps, and in
 * `geodesics` it computes what --heat-time 1 does (its help said [1] while run's said [0]). */
static void test_heat_time_zero_is_automatic(void)
{
    static const char *const commands[] = {"run", "geodesics"};
    for (size_t i = 0; i < 2; i++) {
        run_result r;
        char line[256];
        run(&r, "%s --help", commands[i]);
        help_line(r.out, "\n  --heat-time", line, sizeof line);
        size_t n = strlen(line);
        CHECK_MSG(n > 3 && !strcmp(line + n - 3, "[0]"), "%s: '%s'", commands[i], line);
        CHECK_CONTAINS(r.out, "0 = automatic: F = 1 on");
    }
    const char *ex = example();
    static const char *const times[] = {"0", "1", "4"};
    unsigned char *field[3];
    size_t size[3];
    for (size_t i = 0; i < 3; i++) {
        char name[32];
        snprintf(name, sizeof name, "heat%s.f32", times[i]);
        run_result r;
        run(&r,
            "geodesics --mesh '%s/face.obj' --sources 0,40 --method heat --heat-time %s "
            "--out '%s' --quiet",
            ex, times[i], tmp(name));
        CHECK_MSG(r.exit_code == 0, "--heat-time %s: exit %d: %s", times[i], r.exit_code, r.err);
        field[i] = gmt_read_file(tmp(name), &size[i]);
        CHECK(field[i] != NULL && size[i] > 0);
    }
    if (field[0] && field[1] && field[2]) {
        CHECK_MSG(size[0] == size[1] && !memcmp(field[0], field[1], size[0]),
                  "--heat-time 0 differs from 1");
        CHECK_MSG(size[0] != size[2] || memcmp(field[0], field[2], size[0]),
                  "--heat-time has no effect");
    }
    for (size_t i = 0; i < 3; i++)
        free(field[i]);
}

/* Memory admission (issue 13): a run over --max-memory is refused before any work, with the
 * estimate in the message, exit 4 and nothing written; report.json puts the estimate beside
 * the measured peaks. */
static void test_memory_admission(void)
{
    run_result r;
    run_example(&r, "run", "mem_refused", "--max-memory 1M");
    CHECK_MSG(r.exit_code == 4, "exit %d: %s", r.exit_code, r.err);
    CHECK_MSG(strstr(r.err, "GiB of memory") && strstr(r.err, "--max-memory"), "%s", r.err);
    CHECK(!exists(tmp("mem_refused"), "report.json"));
    run_example(&r, "run", "mem_ok", "--max-memory 4G");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    char path[1200];
    snprintf(path, sizeof path, "%s/report.json", tmp("mem_ok"));
    json_error_t je;
    json_t *rep = json_load_file(path, 0, &je);
    json_t *m = json_object_get(rep, "memory");
    json_int_t est = json_integer_value(json_object_get(m, "estimate_bytes"));
    json_int_t run_est = json_integer_value(json_object_get(m, "estimate_run_bytes"));
    json_int_t peak = json_integer_value(json_object_get(m, "peak_run_bytes"));
    json_int_t rss = json_integer_value(json_object_get(m, "peak_rss_bytes"));
    CHECK_MSG(peak > 0 && peak <= run_est, "run peak %lld, estimate %lld", (long long)peak,
              (long long)run_est);
    CHECK_MSG(rss > 0 && est > run_est, "rss %lld, estimate %lld", (long long)rss, (long long)est);
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
    /* sanitizers add shadow memory and quarantines to the resident size */
    CHECK_MSG(rss <= est, "peak RSS %lld over the estimate %lld", (long long)rss, (long long)est);
#endif
    json_decref(rep);
    run_example(&r, "run", "mem_bad", "--max-memory lots");
    CHECK_EQ_INT(r.exit_code, 2);
}

/* Bounded parameters (issue 13): values that would pass and then fail inside the run are
 * refused where they enter, naming the bound. */
static void test_parameters_bounded(void)
{
    static const char *const opts[][2] = {{"--omega 1e308", "omega"},
                                          {"--sigma 1e5", "sigma"},
                                          {"--threshold 1e308", "threshold"},
                                          {"--mismatch-ratio 1e-9,1", "mismatch_ratio"}};
    for (size_t i = 0; i < sizeof opts / sizeof opts[0]; i++) {
        run_result r;
        run_example(&r, "run", "bounded", opts[i][0]);
        CHECK_MSG(r.exit_code == 2, "%s: exit %d", opts[i][0], r.exit_code);
        CHECK_MSG(strstr(r.err, opts[i][1]) != NULL, "%s: %s", opts[i][0], r.err);
    }
}

/* A failed run leaves no artifact (issue 13): the last file cannot be put in place (its name
 * is a directory), so none is. */
static void test_failed_run_writes_nothing(void)
{
    const char *out = tmp("half");
    char dir[1200];
    snprintf(dir, sizeof dir, "%s/textured.ply", out);
    CHECK(mkdir(out, 0755) == 0 || errno == EEXIST);
    CHECK(mkdir(dir, 0755) == 0 || errno == EEXIST);
    run_result r;
    run_example(&r, "run", "half", "");
    CHECK_MSG(r.exit_code == 1, "exit %d: %s", r.exit_code, r.err);
    CHECK_MSG(strstr(r.err, "textured.ply") != NULL, "%s", r.err);
    static const char *const names[] = {"surface.ply", "initial.ply", "textured.obj", "texture.png",
                                        "report.json"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        CHECK_MSG(!exists(out, names[i]), "%s was written by a failed run", names[i]);
}

/* --weld: a mesh whose faces sit on their own copies of the corners runs connected. */
static void test_weld_option(void)
{
    const char *ex = example();
    char in[1200];
    snprintf(in, sizeof in, "%s/face.obj", ex);
    size_t n = 0;
    unsigned char *obj = gmt_read_file(in, &n);
    CHECK(obj != NULL);
    if (!obj)
        return;
    /* every face on its own corners: a vertex's first use keeps it, every later use gets a
     * copy appended (the constraints' vertices keep their indices) */
    FILE *f = fopen(tmp("soup.obj"), "w");
    size_t nv = 0;
    char *save = NULL, *text = (char *)obj;
    double(*v)[3] = malloc(200000 * sizeof *v);
    for (char *line = strtok_r(text, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
        if (line[0] == 'v' && line[1] == ' ' && nv < 200000 &&
            sscanf(line + 2, "%lf %lf %lf", &v[nv][0], &v[nv][1], &v[nv][2]) == 3) {
            fprintf(f, "v %.17g %.17g %.17g\n", v[nv][0], v[nv][1], v[nv][2]);
            nv++;
        }
    }
    free(obj);
    obj = gmt_read_file(in, &n);
    size_t next = nv + 1;
    unsigned char *used = calloc(nv ? nv : 1, 1);
    save = NULL;
    for (char *line = strtok_r((char *)obj, "\n", &save); line;
         line = strtok_r(NULL, "\n", &save)) {
        if (line[0] != 'f' || line[1] != ' ')
            continue;
        long idx[16];
        int c = 0;
        for (char *tok = strtok(line + 2, " "); tok && c < 16; tok = strtok(NULL, " "))
            idx[c++] = strtol(tok, NULL, 10);
        size_t use[16];
        for (int i = 0; i < c; i++) {
            size_t o = (size_t)idx[i] - 1;
            if (!used[o]) {
                used[o] = 1;
                use[i] = o + 1;
                continue;
            }
            fprintf(f, "v %.17g %.17g %.17g\n", v[o][0], v[o][1], v[o][2]);
            use[i] = next++;
        }
        fprintf(f, "f");
        for (int i = 0; i < c; i++)
            fprintf(f, " %zu", use[i]);
        fprintf(f, "\n");
    }
    fclose(f);
    free(obj);
    free(v);
    free(used);
    /* the geodesic model is the one a soup breaks (geodesics cannot cross between faces);
     * auto takes the camera on this synthetic photo, which needs no geodesics */
#define WELD_RUN                                                                                   \
    "run --mesh '%s' --image '%s/face.png' --constraints '%s/face.json' --out '%s' "               \
    "--model geodesic%s"
    run_result r;
    run(&r, WELD_RUN, tmp("soup.obj"), ex, ex, tmp("welded"), " --weld");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    CHECK_MSG(strstr(r.err, "welded") != NULL, "%s", r.err);
    double with = -1, without = -1, original = -2;
    const char *cov = strstr(r.out, "coverage ");
    if (cov)
        with = strtod(cov + 9, NULL);
    run(&r, WELD_RUN, tmp("soup.obj"), ex, ex, tmp("unwelded"), "");
    CHECK_MSG(strstr(r.err, "share a position") != NULL, "no warning: %s", r.err);
    if ((cov = strstr(r.out, "coverage ")))
        without = strtod(cov + 9, NULL);
    /* welded, the soup is the mesh it was made from: the same run */
    snprintf(in, sizeof in, "%s/face.obj", ex);
    run(&r, WELD_RUN, in, ex, ex, tmp("original"), "");
    if ((cov = strstr(r.out, "coverage ")))
        original = strtod(cov + 9, NULL);
#undef WELD_RUN
    CHECK_MSG(with > 0.8 && with > without + 0.3 && with == original,
              "coverage %.3f welded, %.3f not, %.3f on the mesh as made", with, without, original);
    run(&r, "info '%s'", tmp("soup.obj"));
    CHECK_MSG(strstr(r.out, "share a position") != NULL, "info: %s", r.out);
}

/* --relief writes relief.ply and relief.glb (only with a non-zero amplitude): the ply reads
 * back as the example's mesh subdivided once (V + E vertices, 4 × its triangles), moved
 * where textured, with report.json's relief counts. */
static void test_relief_option(void)
{
    run_result r;
    run_example(&r, "run", "relief0", "--outputs textured.ply,relief.ply,relief.glb");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    CHECK(!exists(tmp("relief0"), "relief.ply") && !exists(tmp("relief0"), "relief.glb"));
    run_example(&r, "run", "relief1",
                "--outputs textured.ply,relief.ply,relief.glb --relief 2 --relief-scale 3 "
                "--relief-subdivide 1");
    CHECK_MSG(r.exit_code == 0, "exit %d: %s", r.exit_code, r.err);
    const char *dir = tmp("relief1");
    CHECK(exists(dir, "relief.glb"));
    char path[2600];
    gm_mesh *tex = NULL, *rel = NULL;
    gm_error e;
    size_t n;
    snprintf(path, sizeof path, "%s/textured.ply", dir);
    unsigned char *b = gmt_read_file(path, &n);
    CHECK(b && gm_mesh_parse(b, n, NULL, &tex, &e) == GM_OK);
    free(b);
    snprintf(path, sizeof path, "%s/relief.ply", dir);
    b = gmt_read_file(path, &n);
    CHECK(b && gm_mesh_parse(b, n, NULL, &rel, &e) == GM_OK);
    free(b);
    snprintf(path, sizeof path, "%s/report.json", dir);
    json_t *rep = json_load_file(path, 0, NULL);
    json_t *rj = json_object_get(rep, "relief");
    if (tex && rel && rj) {
        size_t t = gm_mesh_triangle_count(tex), v = gm_mesh_vertex_count(tex);
        /* a closed or open surface: E = (3T + boundary edges) / 2, so V' - V lies in
         * [3T/2, 3T]; exactly 4T triangles */
        size_t rv = gm_mesh_vertex_count(rel);
        CHECK_EQ_INT((long)gm_mesh_triangle_count(rel), (long)(4 * t));
        CHECK(rv >= v + 3 * t / 2 && rv <= v + 3 * t);
        CHECK_EQ_INT((long)json_integer_value(json_object_get(rj, "vertices")), (long)rv);
        CHECK(json_real_value(json_object_get(rj, "max_displacement")) > 0);
        /* the original vertices come first, moved by at most max_displacement */
        double md = json_real_value(json_object_get(rj, "max_displacement")), worst = 0;
        const double *p = gm_mesh_positions(tex), *q = gm_mesh_positions(rel);
        for (size_t k = 0; k < v; k++) {
            double d = sqrt((p[3 * k] - q[3 * k]) * (p[3 * k] - q[3 * k]) +
                            (p[3 * k + 1] - q[3 * k + 1]) * (p[3 * k + 1] - q[3 * k + 1]) +
                            (p[3 * k + 2] - q[3 * k + 2]) * (p[3 * k + 2] - q[3 * k + 2]));
            worst = d > worst ? d : worst;
        }
        CHECK(worst > 0 && worst <= md * (1 + 1e-4) + 1e-6);
    } else {
        CHECK_MSG(0, "relief.ply, textured.ply or report.json relief missing");
    }
    json_decref(rep);
    gm_mesh_free(tex);
    gm_mesh_free(rel);
}

/* --uv-solve and report.json uv_solve (SPEC 2.6): auto runs no solve with the camera model
 * the example takes, the similarity energy with the geodesic one; arap forced runs the rigid
 * one (and converges on this small mesh); none reports no parameters; a wrong name is a
 * usage error listing the four. */
static void test_uv_solve_option(void)
{
    static const struct {
        const char *opts, *model, *used;
        double data_weight, scale_range;
        int converged; /* -1: either (asap's budget may or may not run out) */
    } cases[] = {
        {"", "camera", "none", NAN, NAN, 0},
        {"--model geodesic", "geodesic", "asap", 1e-4, 2, -1},
        {"--model geodesic --uv-solve arap", "geodesic", "arap", 0.002, 1, 1},
        {"--model geodesic --uv-solve none", "geodesic", "none", NAN, NAN, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char opts[200], path[1200];
        snprintf(opts, sizeof opts, "--outputs report.json %s", cases[i].opts);
        run_result r;
        run_example(&r, "run", "uvs", opts);
        CHECK_MSG(r.exit_code == 0, "%s: exit %d: %s", cases[i].opts, r.exit_code, r.err);
        snprintf(path, sizeof path, "%s/report.json", tmp("uvs"));
        json_t *rep = json_load_file(path, 0, NULL), *u = json_object_get(rep, "uv_solve");
        CHECK_STR_EQ(json_string_value(json_object_get(json_object_get(rep, "model"), "used")),
                     cases[i].model);
        CHECK_STR_EQ(json_string_value(json_object_get(u, "used")), cases[i].used);
        const char *num[2] = {"data_weight", "scale_range"};
        double want[2] = {cases[i].data_weight, cases[i].scale_range};
        for (int q = 0; q < 2; q++) {
            json_t *v = json_object_get(u, num[q]);
            if (isnan(want[q]))
                CHECK_MSG(json_is_null(v), "%s: %s not null", cases[i].opts, num[q]);
            else
                CHECK_MSG(json_is_number(v) && json_number_value(v) == want[q], "%s: %s %g",
                          cases[i].opts, num[q], json_number_value(v));
        }
        json_t *cv = json_object_get(u, "converged");
        CHECK(json_is_boolean(cv));
        if (cases[i].converged >= 0)
            CHECK_MSG(json_is_true(cv) == cases[i].converged, "%s: converged", cases[i].opts);
        json_decref(rep);
    }
    run_result r;
    run_example(&r, "run", "uvs-bad", "--uv-solve lscm");
    CHECK_EQ_INT(r.exit_code, 2);
    CHECK_CONTAINS(r.err, "expected auto, arap, asap or none, got 'lscm'");
}

GMT_MAIN(GMT_CASE(test_example_is_clean_and_runs), GMT_CASE(test_outputs),
         GMT_CASE(test_uv_solve_option), GMT_CASE(test_numbers_refused_not_clamped),
         GMT_CASE(test_missing_values), GMT_CASE(test_geodesics_names_the_mesh),
         GMT_CASE(test_output_paths_checked_first), GMT_CASE(test_heat_time_zero_is_automatic),
         GMT_CASE(test_memory_admission), GMT_CASE(test_parameters_bounded),
         GMT_CASE(test_failed_run_writes_nothing), GMT_CASE(test_weld_option),
         GMT_CASE(test_relief_option))
