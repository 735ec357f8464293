/*
 * `geomask example`: the project's own example, made by code (the public test data is for
 * development only and never ships). A face relief — a dome with a nose, eye sockets, brow
 * and lips — as an all-quad disc-like mesh, a drawn "photo" of a face seen from the front,
 * and twelve landmark constraints pairing the mesh's features with the drawing's. The photo
 * is a projection, so its distances are shorter than the relief's, as with a real photo.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/image.h>

#include "cli.h"

/* The face occupies the ellipse (x/RX)² + (y/RY)² <= 1 in 3D (y up); the image maps
 * x ∈ [-1, 1] → s ∈ [0, 1] (right), y ∈ [1, -1] → t ∈ [0, 1] (down). */
#define RX 0.78
#define RY 0.98

static double gauss(double x, double y, double cx, double cy, double sx, double sy)
{
    double dx = (x - cx) / sx, dy = (y - cy) / sy;
    return exp(-0.5 * (dx * dx + dy * dy));
}

static double height(double x, double y)
{
    double r = (x / RX) * (x / RX) + (y / RY) * (y / RY);
    double z = 0.55 * sqrt(fmax(0.0, 1.0 - 0.85 * r));
    z += 0.20 * gauss(x, y, 0.0, -0.10, 0.07, 0.17); /* nose */
    z += 0.05 * gauss(x, y, 0.0, -0.24, 0.09, 0.05); /* nose tip */
    z -= 0.07 * gauss(x, y, 0.28, 0.16, 0.10, 0.07); /* eye sockets */
    z -= 0.07 * gauss(x, y, -0.28, 0.16, 0.10, 0.07);
    z += 0.04 * gauss(x, y, 0.0, 0.30, 0.35, 0.05);  /* brow ridge */
    z += 0.04 * gauss(x, y, 0.0, -0.44, 0.16, 0.04); /* lips */
    z += 0.03 * gauss(x, y, 0.0, -0.78, 0.12, 0.06); /* chin */
    return z;
}

static const double landmarks[][2] = {
    {0.28, 0.16}, {-0.28, 0.16}, {0.0, -0.24},  {0.26, -0.44},  {-0.26, -0.44}, {0.0, -0.44},
    {0.0, -0.78}, {0.0, 0.62},   {0.50, -0.20}, {-0.50, -0.20}, {0.62, 0.30},   {-0.62, 0.30},
};
#define N_LANDMARKS (sizeof landmarks / sizeof landmarks[0])

/* ---- the drawing ---- */

static double smooth_in(double d, double aa)
{
    /* 1 inside (d < 0), 0 outside, a one-pixel ramp */
    return d <= -aa ? 1.0 : d >= aa ? 0.0 : 0.5 - 0.5 * d / aa;
}

static void blend(double *c, double a, double r, double g, double b)
{
    c[0] += a * (r - c[0]);
    c[1] += a * (g - c[1]);
    c[2] += a * (b - c[2]);
}

static double ellipse(double x, double y, double cx, double cy, double rx, double ry)
{
    double dx = (x - cx) / rx, dy = (y - cy) / ry;
    return (sqrt(dx * dx + dy * dy) - 1.0) * fmin(rx, ry);
}

static void paint(double x, double y, double aa, double *c)
{
    c[0] = 60 + 40 * (1 - y), c[1] = 90 + 40 * (1 - y), c[2] = 150 + 50 * (1 - y);
    double face = smooth_in(ellipse(x, y, 0, 0, RX, RY), aa);
    double shade = 0.85 + 0.15 * height(x, y) / 0.6;
    blend(c, face, 236 * shade, 192 * shade, 160 * shade);
    for (int side = -1; side <= 1; side += 2) {
        double ex = 0.28 * side, ey = 0.16;
        blend(c, smooth_in(ellipse(x, y, ex, ey, 0.13, 0.055), aa), 250, 250, 245);
        blend(c, smooth_in(ellipse(x, y, ex, ey, 0.05, 0.05), aa), 70, 110, 60);
        blend(c, smooth_in(ellipse(x, y, ex, ey, 0.022, 0.022), aa), 15, 15, 15);
        double brow = fabs(y - (0.29 - 0.5 * (x - ex) * (x - ex) / 0.12)) - 0.018;
        blend(c, (fabs(x - ex) < 0.15) * smooth_in(brow, aa), 80, 50, 30);
    }
    double nose = fmax(fabs(x) - 0.012, fabs(y + 0.05) - 0.17);
    blend(c, 0.5 * smooth_in(nose, aa), 170, 120, 95);
    blend(c, smooth_in(ellipse(x, y, 0.06, -0.25, 0.03, 0.018), aa), 120, 70, 60);
    blend(c, smooth_in(ellipse(x, y, -0.06, -0.25, 0.03, 0.018), aa), 120, 70, 60);
    blend(c, smooth_in(ellipse(x, y, 0, -0.44, 0.26, 0.055), aa), 190, 40, 55);
    blend(c, smooth_in(fabs(y + 0.44) - 0.008, aa) * (fabs(x) < 0.24), 110, 20, 30);
    /* a faint grid, to see the deformation */
    double gx = fabs(fmod(x + 1.0, 0.125) - 0.0625), gy = fabs(fmod(y + 1.0, 0.125) - 0.0625);
    double line = 0.0625 - fmin(gx, gy) - 0.004;
    blend(c, 0.25 * face * smooth_in(-line, aa), 40, 40, 40);
}

static gm_image *draw(int size)
{
    uint8_t *px = malloc((size_t)size * (size_t)size * 3);
    if (!px)
        return NULL;
    double aa = 2.0 / size;
    for (int j = 0; j < size; j++)
        for (int i = 0; i < size; i++) {
            double x = 2.0 * (i + 0.5) / size - 1.0, y = 1.0 - 2.0 * (j + 0.5) / size, c[3];
            paint(x, y, aa, c);
            for (int k = 0; k < 3; k++)
                px[3 * ((size_t)j * (size_t)size + (size_t)i) + (size_t)k] =
                    (uint8_t)fmax(0.0, fmin(255.0, c[k] + 0.5));
        }
    gm_image *img = NULL;
    gm_error e;
    if (gm_image_create(size, size, 3, px, &img, &e) != GM_OK)
        fprintf(stderr, "geomask: example image: %s\n", e.msg);
    free(px);
    return img;
}

/* ---- the relief: quads of a regular grid inside the ellipse ---- */

/* A grid cell is a face when its corners lie near the ellipse and its centre inside it. */
static int cell_in_face(int n, int i, int j)
{
    double step = 2.0 / n, margin = 1.0 + 2 * step;
    for (int c = 0; c < 4; c++) {
        double x = -1 + (i + (c & 1)) * step, y = -1 + (j + (c >> 1)) * step;
        if ((x / RX) * (x / RX) + (y / RY) * (y / RY) > margin)
            return 0;
    }
    double cx = -1 + (i + 0.5) * step, cy = -1 + (j + 0.5) * step;
    return (cx / RX) * (cx / RX) + (cy / RY) * (cy / RY) <= 1;
}

/*
 * Each landmark takes the nearest grid vertex that no other landmark has, the pairs being
 * taken in order of distance, so a landmark gives way only to a closer one: on a coarse
 * grid two landmarks can share a nearest vertex, and a vertex constrained twice is refused
 * by `geomask run`. A vertex further than REACH cells is no longer that feature.
 */
#define REACH 3

static int assign_landmarks(int n, const long *id, long *vertex, double xy[][2])
{
    double step = 2.0 / n;
    int done[N_LANDMARKS] = {0};
    for (size_t round = 0; round < N_LANDMARKS; round++) {
        double best = INFINITY;
        long best_id = -1;
        size_t best_l = 0;
        double bx = 0, by = 0;
        for (size_t l = 0; l < N_LANDMARKS; l++) {
            if (done[l])
                continue;
            int ci = (int)lround((landmarks[l][0] + 1) / step);
            int cj = (int)lround((landmarks[l][1] + 1) / step);
            for (int j = cj - REACH; j <= cj + REACH; j++)
                for (int i = ci - REACH; i <= ci + REACH; i++) {
                    if (i < 0 || j < 0 || i > n || j > n || id[j * (n + 1) + i] < 0)
                        continue;
                    long v = id[j * (n + 1) + i];
                    int taken = 0;
                    for (size_t m = 0; m < N_LANDMARKS; m++)
                        taken |= done[m] && vertex[m] == v;
                    double x = -1 + i * step, y = -1 + j * step;
                    double d = hypot(x - landmarks[l][0], y - landmarks[l][1]);
                    if (!taken && d < best)
                        best = d, best_id = v, best_l = l, bx = x, by = y;
                }
        }
        if (best_id < 0)
            return -1;
        done[best_l] = 1;
        vertex[best_l] = best_id;
        xy[best_l][0] = bx, xy[best_l][1] = by;
    }
    return 0;
}

/* The faces, and only the vertices they use (an unreferenced vertex is a warning in every
 * report, and a constraint on one is refused). */
static int write_mesh(FILE *f, int n, long *landmark_vertex, double landmark_xy[][2])
{
    size_t nodes = (size_t)(n + 1) * (size_t)(n + 1);
    long *id = malloc(sizeof(long) * nodes);
    if (!id)
        return -1;
    for (size_t v = 0; v < nodes; v++)
        id[v] = -1;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++)
            if (cell_in_face(n, i, j))
                id[j * (n + 1) + i] = id[j * (n + 1) + i + 1] = id[(j + 1) * (n + 1) + i] =
                    id[(j + 1) * (n + 1) + i + 1] = 0;
    fprintf(f, "# geomask example: a face relief, %d x %d grid cells, quads\n", n, n);
    double step = 2.0 / n;
    long nv = 0;
    for (int j = 0; j <= n; j++)
        for (int i = 0; i <= n; i++) {
            if (id[j * (n + 1) + i] < 0)
                continue;
            double x = -1 + i * step, y = -1 + j * step;
            id[j * (n + 1) + i] = nv++;
            fprintf(f, "v %.6f %.6f %.6f\n", x, y, height(x, y));
        }
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            if (!cell_in_face(n, i, j))
                continue;
            long a = id[j * (n + 1) + i], b = id[j * (n + 1) + i + 1];
            long c = id[(j + 1) * (n + 1) + i + 1], d = id[(j + 1) * (n + 1) + i];
            fprintf(f, "f %ld %ld %ld %ld\n", a + 1, b + 1, c + 1, d + 1); /* CCW seen from +z */
        }
    int rc = assign_landmarks(n, id, landmark_vertex, landmark_xy);
    free(id);
    return rc == 0 ? 0 : 1;
}

static const char usage[] =
    "usage: geomask example --out DIR [--size PIXELS] [--cells N]\n"
    "\n"
    "Writes DIR/face.obj (a face relief, all quads, N x N grid cells over the face's box,\n"
    "8..2000, default 96), DIR/face.png (a drawn face, PIXELS square, 16..8192, default 512)\n"
    "and DIR/face.json (12 landmark constraints on distinct vertices).\n";

/* 0 to go on, an exit code, or -1 after --help. */
static int parse_options(int argc, char **argv, const char **out, long *size, long *cells)
{
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(usage, stdout);
            return -1;
        }
        if (strcmp(a, "--out") && strcmp(a, "--size") && strcmp(a, "--cells"))
            return cli_usage_error("example: unknown option '%s' (see --help)", a);
        if (i + 1 >= argc)
            return cli_usage_error("example: %s needs a value (see --help)", a);
        const char *v = argv[++i];
        if (!strcmp(a, "--out"))
            *out = v;
        else if (!strcmp(a, "--size") ? cli_parse_long(a, v, 16, 8192, NULL, size)
                                      : cli_parse_long(a, v, 8, 2000, NULL, cells))
            return CLI_EXIT_USAGE;
    }
    if (!*out)
        return cli_usage_error("example: --out DIR is required");
    return 0;
}

int cmd_example(int argc, char **argv)
{
    const char *out = NULL;
    long size = 512, cells = 96;
    int rc = parse_options(argc, argv, &out, &size, &cells);
    if (rc)
        return rc < 0 ? CLI_EXIT_OK : rc;
    if (cli_mkdirs(out))
        return CLI_EXIT_FAILED;
    char path[4096];
    double lv[N_LANDMARKS][2];
    long li[N_LANDMARKS];
    snprintf(path, sizeof path, "%s/face.obj", out);
    FILE *f = fopen(path, "w");
    rc = f ? write_mesh(f, (int)cells, li, lv) : -1;
    if (!f || fclose(f) || rc < 0) {
        fprintf(stderr, "geomask: cannot write %s\n", path);
        return CLI_EXIT_FAILED;
    }
    if (rc) {
        fprintf(stderr,
                "geomask: example: --cells %ld is too coarse for %zu landmarks on distinct "
                "vertices; use more --cells\n",
                cells, N_LANDMARKS);
        return CLI_EXIT_USAGE;
    }
    gm_image *img = draw((int)size);
    gm_membuf png = {0};
    gm_sink sink = gm_membuf_sink(&png);
    gm_error e;
    snprintf(path, sizeof path, "%s/face.png", out);
    if (!img || gm_image_write_png(img, &sink, &e) != GM_OK ||
        cli_write_file(path, png.data, png.size)) {
        fprintf(stderr, "geomask: cannot write %s\n", path);
        gm_image_free(img);
        gm_membuf_free(&png);
        return CLI_EXIT_FAILED;
    }
    gm_image_free(img);
    gm_membuf_free(&png);
    snprintf(path, sizeof path, "%s/face.json", out);
    f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "geomask: cannot write %s\n", path);
        return CLI_EXIT_FAILED;
    }
    fprintf(f, "{\"constraints\": [\n");
    for (size_t l = 0; l < N_LANDMARKS; l++) /* the orthographic projection of the vertex */
        fprintf(f, "  {\"vertex\": %ld, \"pixel\": [%.3f, %.3f]}%s\n", li[l],
                (lv[l][0] + 1) / 2 * (double)size, (1 - lv[l][1]) / 2 * (double)size,
                l + 1 < N_LANDMARKS ? "," : "");
    fprintf(f, "]}\n");
    if (fclose(f)) {
        fprintf(stderr, "geomask: cannot write %s\n", path);
        return CLI_EXIT_FAILED;
    }
    printf("wrote %s/face.obj, %s/face.png (%ldx%ld), %s/face.json (%zu constraints)\n", out, out,
           size, size, out, N_LANDMARKS);
    return CLI_EXIT_OK;
}
