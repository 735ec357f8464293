/*
 * The robust uv solve's two energies (engine/uv/uv_solve.c) on a flat square sheet, with
 * known answers:
 *   - a rigid map (rotation, one scale, translation) as targets: both energies reproduce it
 *     to rounding (it is rigid and similar, and every target agrees);
 *   - a conformal map that is not rigid, f(z) = e^z on [0, 1]² (its scale runs over e, 1 to
 *     2.72 about the median): as similar as possible follows it to within the sheet's
 *     discretisation, as rigid as possible cannot (one scale everywhere) — the test fails if
 *     ASAP's own per-triangle scale is lost;
 *   - e^{2z} (scale over e², 7.4), two pins, data weight 0.01, converged: unclamped (range
 *     100) the solve follows the map (0.27 px mean, scales ×7.0); range 2 cannot (3.0 px,
 *     ×5.7: the local targets span ×4 about s, the data pull a little beyond);
 *   - the comment's claim, as a known answer: unclamped and without data terms, the
 *     converged similarity energy is pinned LSCM's conformal energy, so its uv are the
 *     yardstick's (tests/support/lscm.c, no shared code) — and the same for a mirrored map,
 *     solved with y negated;
 *   - a mirrored map (pixel y down) is followed exactly as well as the map itself;
 *   - the parameter defaults and the names of the modes.
 */
#include <geomask/uv.h>

#include "harness.h"
#include "lscm.h"

#define N 21 /* vertices per side */

static gm_mesh *sheet(void)
{
    double pos[3 * N * N];
    uint32_t tri[6 * (N - 1) * (N - 1)], off[2 * (N - 1) * (N - 1) + 1];
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double *p = pos + 3 * (j * N + i);
            p[0] = (double)i / (N - 1), p[1] = (double)j / (N - 1), p[2] = 0;
        }
    size_t t = 0;
    for (int j = 0; j + 1 < N; j++)
        for (int i = 0; i + 1 < N; i++) {
            uint32_t a = (uint32_t)(j * N + i), b = a + 1, c = a + N, d = c + 1;
            uint32_t q[6] = {a, b, d, a, d, c}; /* counter-clockwise seen from +z */
            memcpy(tri + 3 * t, q, sizeof q);
            t += 2;
        }
    for (size_t f = 0; f <= t; f++)
        off[f] = (uint32_t)(3 * f);
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(pos, N * N, off, tri, t, &m, &e), &e);
    return m;
}

typedef void (*map_fn)(double x, double y, double *u, double *v);

static void rigid(double x, double y, double *u, double *v)
{
    double c = cos(0.4), s = sin(0.4);
    *u = 30 + 150 * (c * x - s * y), *v = 40 + 150 * (s * x + c * y);
}

static void exp_z(double x, double y, double *u, double *v)
{
    *u = 20 + 100 * exp(x) * cos(y), *v = 10 + 100 * exp(x) * sin(y);
}

/* e^z seen with pixel y down: the targets mirror the mesh */
static void exp_z_mirrored(double x, double y, double *u, double *v)
{
    *u = 20 + 100 * exp(x) * cos(y), *v = 500 - 100 * exp(x) * sin(y);
}

static void exp_2z(double x, double y, double *u, double *v)
{
    *u = 20 + 60 * exp(2 * x) * cos(2 * y), *v = 10 + 60 * exp(2 * x) * sin(2 * y);
}

typedef struct outcome {
    double mean, max;  /* px from the map */
    double smin, smax; /* the triangles' similarity scales, px per unit */
    gm_uv_solve_stats st;
} outcome;

/* What a case changes from the mode's defaults (0: keep it). */
typedef struct knobs {
    double range, data_weight;
    int converged; /* iterate to a 1e-9 px move instead of the production budget */
    int no_data;   /* the pins alone: every target's weight 0 */
} knobs;

static const int64_t pins[5] = {(N * N) / 2, 0, N - 1, N *(N - 1), N *N - 1};

/* Targets from f at every vertex; pinned: the centre and, npins 5, the four corners, npins
 * 2, the corner at the origin. The uv solved go to uv_out when not NULL. */
static outcome solve(const gm_mesh *m, map_fn f, gm_uv_solve_mode mode, knobs kn, int npins,
                     double *uv_out)
{
    size_t nv = N * N;
    double target[2 * N * N], weight[N * N], pin_px[10], buf[2 * N * N];
    double *out = uv_out ? uv_out : buf;
    uint8_t region[N * N];
    const double *pos = gm_mesh_positions(m);
    for (size_t v = 0; v < nv; v++) {
        f(pos[3 * v], pos[3 * v + 1], &target[2 * v], &target[2 * v + 1]);
        weight[v] = kn.no_data ? 0 : 1, region[v] = 1;
    }
    for (int c = 0; c < npins; c++)
        pin_px[2 * c] = target[2 * pins[c]], pin_px[2 * c + 1] = target[2 * pins[c] + 1];
    gm_uv_solve_params p;
    gm_uv_solve_params_init(&p, mode);
    if (kn.range > 0)
        p.scale_range = kn.range;
    if (kn.data_weight > 0)
        p.data_weight = kn.data_weight;
    if (kn.converged)
        p.iterations = 20000, p.tolerance = 1e-9;
    outcome o = {0, 0, INFINITY, 0, {0}};
    gm_error e;
    CHECK_OK(
        gm_uv_solve(m, target, weight, region, pins, pin_px, (size_t)npins, &p, out, &o.st, &e),
        &e);
    for (size_t v = 0; v < nv; v++) {
        double d = hypot(out[2 * v] - target[2 * v], out[2 * v + 1] - target[2 * v + 1]);
        o.mean += d / (double)nv, o.max = fmax(o.max, d);
    }
    const uint32_t *t = gm_mesh_triangles(m);
    for (size_t i = 0; i < gm_mesh_triangle_count(m); i++) {
        const uint32_t *c = t + 3 * i;
        /* the flat triangle's Jacobian in (x, y): u = J · (p − p0) */
        double x1 = pos[3 * c[1]] - pos[3 * c[0]], y1 = pos[3 * c[1] + 1] - pos[3 * c[0] + 1];
        double x2 = pos[3 * c[2]] - pos[3 * c[0]], y2 = pos[3 * c[2] + 1] - pos[3 * c[0] + 1];
        double u1 = out[2 * c[1]] - out[2 * c[0]], v1 = out[2 * c[1] + 1] - out[2 * c[0] + 1];
        double u2 = out[2 * c[2]] - out[2 * c[0]], v2 = out[2 * c[2] + 1] - out[2 * c[0] + 1];
        double det = x1 * y2 - x2 * y1;
        double j0 = (u1 * y2 - u2 * y1) / det, j1 = (u2 * x1 - u1 * x2) / det;
        double j2 = (v1 * y2 - v2 * y1) / det, j3 = (v2 * x1 - v1 * x2) / det;
        double s = hypot(0.5 * (j0 + j3), 0.5 * (j2 - j1)); /* the nearest similarity's */
        o.smin = fmin(o.smin, s), o.smax = fmax(o.smax, s);
    }
    return o;
}

static void test_rigid_map_both_energies(void)
{
    gm_mesh *m = sheet();
    if (!m)
        return;
    outcome a = solve(m, rigid, GM_UV_SOLVE_ARAP, (knobs){0}, 5, NULL),
            s = solve(m, rigid, GM_UV_SOLVE_ASAP, (knobs){0}, 5, NULL);
    fprintf(stderr, "rigid targets: arap max %.2e px, asap max %.2e px\n", a.max, s.max);
    CHECK_MSG(a.max < 1e-6, "arap %.3g px from a rigid map", a.max);
    CHECK_MSG(s.max < 1e-6, "asap %.3g px from a rigid map", s.max);
    CHECK_NEAR(a.st.scale, 150, 1e-6);
    CHECK_EQ_INT(a.st.mirrored, 0);
    CHECK_NEAR(a.st.scale_range, 1, 0);
    CHECK_NEAR(s.st.scale_range, 2, 0);
    gm_mesh_free(m);
}

static void test_conformal_map_needs_similarity(void)
{
    gm_mesh *m = sheet();
    if (!m)
        return;
    outcome a = solve(m, exp_z, GM_UV_SOLVE_ARAP, (knobs){0}, 5, NULL),
            s = solve(m, exp_z, GM_UV_SOLVE_ASAP, (knobs){0}, 5, NULL);
    fprintf(stderr,
            "e^z targets: arap mean %.3f max %.3f px (scales %.0f..%.0f), asap mean %.3f max "
            "%.3f px (scales %.0f..%.0f); global scale %.1f\n",
            a.mean, a.max, a.smin, a.smax, s.mean, s.max, s.smin, s.smax, s.st.scale);
    CHECK_MSG(s.max < 1.0, "asap %.3f px from e^z", s.max);
    CHECK_MSG(a.mean > 5 * s.mean && a.mean > 1.0, "arap %.3f px, asap %.3f px", a.mean, s.mean);
    /* e^z's scale runs from 100 to 272 px per unit: ASAP's triangles span it */
    CHECK(s.smin < 110 && s.smax > 250);
    gm_mesh_free(m);
}

static void test_scale_range_clamps(void)
{
    gm_mesh *m = sheet();
    if (!m)
        return;
    outcome c = solve(m, exp_2z, GM_UV_SOLVE_ASAP, (knobs){2, 0.01, 1, 0}, 2, NULL),
            u = solve(m, exp_2z, GM_UV_SOLVE_ASAP, (knobs){100, 0.01, 1, 0}, 2, NULL);
    fprintf(stderr,
            "e^2z targets: range 2 scales %.0f..%.0f (x%.2f, global %.1f), mean %.2f px; range "
            "100 scales %.0f..%.0f (x%.2f), mean %.3f px\n",
            c.smin, c.smax, c.smax / c.smin, c.st.scale, c.mean, u.smin, u.smax, u.smax / u.smin,
            u.mean);
    CHECK(c.st.last_move < 1e-7 && u.st.last_move < 1e-7);
    CHECK_MSG(u.mean < 0.5, "range 100: %.3f px from e^2z", u.mean);
    CHECK_MSG(c.mean > 5 * u.mean, "range 2: %.3f px from e^2z, unclamped %.3f", c.mean, u.mean);
    CHECK_MSG(c.smax / c.smin < 6.2, "range 2: scales over x%.2f", c.smax / c.smin);
    CHECK_MSG(u.smax / u.smin > 6.8, "range 100: scales over x%.2f", u.smax / u.smin);
    gm_mesh_free(m);
}

static void test_unclamped_is_pinned_lscm(void)
{
    gm_mesh *m = sheet();
    if (!m)
        return;
    static double out[2 * N * N], lscm[2 * N * N];
    const double *pos = gm_mesh_positions(m);
    map_fn fs[2] = {exp_z, exp_z_mirrored};
    for (int f = 0; f < 2; f++) {
        /* no data: the pins alone, as LSCM's */
        outcome o = solve(m, fs[f], GM_UV_SOLVE_ASAP, (knobs){1e9, 0, 1, 1}, 5, out);
        gm_constraint pc[5];
        for (int c = 0; c < 5; c++) {
            pc[c].vertex = pins[c];
            fs[f](pos[3 * pins[c]], pos[3 * pins[c] + 1], &pc[c].x, &pc[c].y);
        }
        gmt_lscm_info li;
        gm_error e;
        CHECK_OK(gmt_lscm(m, NULL, pc, 5, GMT_LSCM_AUTO, lscm, &li, &e), &e);
        double d = 0;
        for (size_t v = 0; v < N * N; v++)
            d = fmax(d, hypot(out[2 * v] - lscm[2 * v], out[2 * v + 1] - lscm[2 * v + 1]));
        fprintf(stderr,
                "%s: unclamped asap (%d iterations, mirrored %d) vs pinned LSCM (parity %d): "
                "max %.2e px\n",
                f ? "e^z mirrored" : "e^z", o.st.iterations, o.st.mirrored, li.parity, d);
        CHECK_EQ_INT(o.st.mirrored, f);
        CHECK_EQ_INT(li.parity, f ? -1 : 1);
        CHECK(o.st.converged);
        CHECK_MSG(d < 1e-5, "unclamped asap %.3g px from pinned LSCM", d);
    }
    gm_mesh_free(m);
}

static void test_mirrored_map_as_well_as_direct(void)
{
    gm_mesh *m = sheet();
    if (!m)
        return;
    outcome d = solve(m, exp_z, GM_UV_SOLVE_ASAP, (knobs){0}, 5, NULL),
            r = solve(m, exp_z_mirrored, GM_UV_SOLVE_ASAP, (knobs){0}, 5, NULL);
    fprintf(stderr, "e^z asap mean %.4f max %.4f px; mirrored mean %.4f max %.4f px\n", d.mean,
            d.max, r.mean, r.max);
    CHECK_EQ_INT(r.st.mirrored, 1);
    CHECK_NEAR(r.st.scale, d.st.scale, 1e-9);
    CHECK_NEAR(r.mean, d.mean, 1e-6);
    CHECK_NEAR(r.max, d.max, 1e-6);
    gm_mesh_free(m);
}

static void test_defaults_and_names(void)
{
    gm_uv_solve_params a, s;
    gm_uv_solve_params_init(&a, GM_UV_SOLVE_ARAP);
    gm_uv_solve_params_init(&s, GM_UV_SOLVE_ASAP);
    CHECK_NEAR(a.data_weight, 0.002, 0);
    CHECK_NEAR(a.scale_range, 1, 0);
    CHECK_NEAR(s.data_weight, 1e-4, 0);
    CHECK_NEAR(s.scale_range, 2, 0);
    const char *names[] = {"arap", "none", "asap", "auto"};
    for (int i = 0; i < 4; i++) {
        gm_uv_solve_mode mo;
        CHECK_STR_EQ(gm_uv_solve_name((gm_uv_solve_mode)i), names[i]);
        CHECK(gm_uv_solve_parse(names[i], &mo) == 0 && mo == (gm_uv_solve_mode)i);
    }
    gm_uv_solve_mode mo = GM_UV_SOLVE_NONE;
    CHECK(gm_uv_solve_parse("lscm", &mo) == -1 && mo == GM_UV_SOLVE_NONE);
}

GMT_MAIN(GMT_CASE(test_rigid_map_both_energies), GMT_CASE(test_conformal_map_needs_similarity),
         GMT_CASE(test_scale_range_clamps), GMT_CASE(test_unclamped_is_pinned_lscm),
         GMT_CASE(test_mirrored_map_as_well_as_direct), GMT_CASE(test_defaults_and_names))
