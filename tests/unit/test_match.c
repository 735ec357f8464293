/*
 * Matching: the hierarchy search must agree with brute force on every vertex (SPEC 2.4),
 * with and without flagged constraint pairs; subpixel refinement must recover fractional
 * positions; TH must cut; cancellation and allocation failures must be clean.
 *
 * Synthetic case: the "image" is a W × H grid in the plane, FS_j = Euclidean distances from
 * node centre j to k constraint pixels; the "mesh" vertices are points of the plane with
 * FM_i = distances to the same pixels (plus noise), so each vertex's true match is known.
 */
#include <geomask/match.h>

#include "harness.h"

static unsigned long rs = 99;
static double rnd(void)
{
    rs = rs * 6364136223846793005UL + 1442695040888963407UL;
    return (double)(rs >> 11) / 9007199254740992.0;
}

typedef struct synth {
    size_t k, nv;
    int64_t w, h;
    float *fm, *fs;
    int64_t *cv;
    double *cp;
    uint8_t *cand;
    double *truth; /* 2 per vertex */
} synth;

static void synth_make(synth *s, int64_t w, int64_t h, size_t k, size_t nv, double noise)
{
    s->k = k, s->nv = nv, s->w = w, s->h = h;
    s->fm = malloc(k * nv * sizeof *s->fm);
    s->fs = malloc(k * (size_t)(w * h) * sizeof *s->fs);
    s->cv = malloc(k * sizeof *s->cv);
    s->cp = malloc(2 * k * sizeof *s->cp);
    s->cand = malloc(nv);
    s->truth = malloc(2 * nv * sizeof *s->truth);
    for (size_t a = 0; a < k; a++) {
        s->cp[2 * a] = 1 + rnd() * (double)(w - 2);
        s->cp[2 * a + 1] = 1 + rnd() * (double)(h - 2);
        s->cv[a] = (int64_t)a; /* the first k vertices sit on the constraint pixels */
    }
    for (size_t v = 0; v < nv; v++) {
        double x = v < k ? s->cp[2 * v] : 0.5 + rnd() * (double)(w - 1);
        double y = v < k ? s->cp[2 * v + 1] : 0.5 + rnd() * (double)(h - 1);
        s->truth[2 * v] = x;
        s->truth[2 * v + 1] = y;
        s->cand[v] = v >= k;
        for (size_t a = 0; a < k; a++)
            s->fm[a * nv + v] = (float)(hypot(x - s->cp[2 * a], y - s->cp[2 * a + 1]) *
                                        (1 + noise * (rnd() - 0.5)));
    }
    for (int64_t j = 0; j < w * h; j++) {
        double x = (double)(j % w) + 0.5, y = (double)(j / w) + 0.5;
        for (size_t a = 0; a < k; a++)
            s->fs[a * (size_t)(w * h) + (size_t)j] =
                (float)hypot(x - s->cp[2 * a], y - s->cp[2 * a + 1]);
    }
}

static void synth_free(synth *s)
{
    free(s->fm), free(s->fs), free(s->cv), free(s->cp), free(s->cand), free(s->truth);
}

static gm_match_input input_of(const synth *s)
{
    gm_match_input in = {s->k, s->nv, s->fm, s->w, s->h, s->fs, s->cv, s->cp, s->cand, NULL, NULL};
    return in;
}

static void run(const synth *s, gm_match_params p, double *pix, float *score, size_t *matched,
                size_t *pairs)
{
    gm_match_input in = input_of(s);
    double ratio[64 * 64];
    uint32_t pr[2 * 64 * 64];
    gm_match_output out = {pix, score, ratio, pr, 0, 0, 0, 0, 0, 0, 0};
    gm_error e;
    CHECK_OK(gm_match(&in, &p, &out, NULL, &e), &e);
    *matched = out.matched;
    *pairs = out.n_pairs;
}

static void compare_with_brute(synth *s, double threshold)
{
    gm_match_params p = {threshold, 0.8, 1.25, 0, 2, 0};
    double *a = malloc(2 * s->nv * sizeof *a), *b = malloc(2 * s->nv * sizeof *b);
    float *sa = malloc(s->nv * sizeof *sa), *sb = malloc(s->nv * sizeof *sb);
    size_t ma, mb, pa, pb;
    run(s, p, a, sa, &ma, &pa);
    p.brute_force = 1;
    run(s, p, b, sb, &mb, &pb);
    CHECK_EQ_INT(ma, mb);
    CHECK_EQ_INT(pa, pb);
    size_t differ = 0;
    for (size_t v = 0; v < s->nv; v++) {
        int same_nan = isnan(a[2 * v]) && isnan(b[2 * v]);
        if (!same_nan && (a[2 * v] != b[2 * v] || a[2 * v + 1] != b[2 * v + 1]))
            differ++;
        /* scores are exact within TH; beyond it only "beyond" is promised */
        int both_beyond = sa[v] > threshold && sb[v] > threshold;
        if (sa[v] != sb[v] && !both_beyond)
            differ++;
    }
    CHECK_EQ_INT(differ, 0);
    free(a), free(b), free(sa), free(sb);
}

static void test_agrees_with_brute_force(void)
{
    synth s;
    synth_make(&s, 61, 47, 12, 3000, 0.02);
    compare_with_brute(&s, 1e9);
    compare_with_brute(&s, 5.0); /* some vertices beyond TH */
    synth_free(&s);
}

static void test_agrees_with_brute_force_when_pairs_are_flagged(void)
{
    synth s;
    synth_make(&s, 50, 40, 8, 2000, 0.01);
    /* constraint 3's mesh distances are stretched: every pair (3, b) is flagged */
    for (size_t v = 0; v < s.nv; v++)
        s.fm[3 * s.nv + v] *= 1.6f;
    gm_match_params p = {1e9, 0.8, 1.25, 0, 2, 0};
    double *pix = malloc(2 * s.nv * sizeof *pix);
    float *sc = malloc(s.nv * sizeof *sc);
    size_t m, pairs;
    run(&s, p, pix, sc, &m, &pairs);
    CHECK(pairs >= 5);
    compare_with_brute(&s, 1e9);
    free(pix), free(sc);
    synth_free(&s);
}

static void test_subpixel_recovers_fractional_positions(void)
{
    synth s;
    synth_make(&s, 64, 64, 10, 1500, 0.0);
    double *pix = malloc(2 * s.nv * sizeof *pix);
    float *sc = malloc(s.nv * sizeof *sc);
    size_t m, pairs;
    double err_int = 0, err_sub = 0;
    gm_match_params p = {1e9, 0.8, 1.25, 0, 2, 0};
    run(&s, p, pix, sc, &m, &pairs);
    CHECK_EQ_INT(m, s.nv - s.k);
    for (size_t v = s.k; v < s.nv; v++)
        err_int += hypot(pix[2 * v] - s.truth[2 * v], pix[2 * v + 1] - s.truth[2 * v + 1]);
    p.subpixel = 1;
    run(&s, p, pix, sc, &m, &pairs);
    for (size_t v = s.k; v < s.nv; v++)
        err_sub += hypot(pix[2 * v] - s.truth[2 * v], pix[2 * v + 1] - s.truth[2 * v + 1]);
    err_int /= (double)(s.nv - s.k);
    err_sub /= (double)(s.nv - s.k);
    /* integer matches are off by ~0.38 px on average; bilinear refinement gets close */
    CHECK_MSG(err_int > 0.3 && err_int < 0.5, "integer error %g", err_int);
    CHECK_MSG(err_sub < 0.1, "subpixel error %g", err_sub);
    free(pix), free(sc);
    synth_free(&s);
}

static void test_threshold_and_candidates(void)
{
    synth s;
    synth_make(&s, 30, 30, 6, 400, 0.0);
    /* vertex 10 is far from anything: its distances are huge */
    for (size_t a = 0; a < s.k; a++)
        s.fm[a * s.nv + 10] = 1000.0f;
    s.cand[11] = 0;
    double *pix = malloc(2 * s.nv * sizeof *pix);
    float *sc = malloc(s.nv * sizeof *sc);
    size_t m, pairs;
    gm_match_params p = {10.0, 0.8, 1.25, 1, 1, 0};
    run(&s, p, pix, sc, &m, &pairs);
    CHECK(isnan(pix[20]) && sc[10] > 10.0f);
    CHECK(isnan(pix[22]) && isinf(sc[11]));
    CHECK(isnan(pix[0])); /* constraints are not candidates */
    CHECK_EQ_INT(m, s.nv - s.k - 2);
    CHECK_EQ_INT(pairs, 0);
    free(pix), free(sc);
    synth_free(&s);
}

static void on_progress(void *user, gm_stage st, double f)
{
    (void)st;
    if (f > 0.05)
        atomic_store((atomic_int *)user, 1);
}

static void test_cancel(void)
{
    synth s;
    synth_make(&s, 80, 80, 10, 20000, 0.0);
    atomic_int cancel = 0;
    gm_progress pr = {on_progress, &cancel, &cancel};
    gm_match_input in = input_of(&s);
    gm_match_params p = {1e9, 0.8, 1.25, 1, 2, 0};
    double *pix = malloc(2 * s.nv * sizeof *pix);
    gm_match_output out = {pix, NULL, NULL, NULL, 0, 0, 0, 0, 0, 0, 0};
    gm_error e;
    CHECK_EQ_INT(gm_match(&in, &p, &out, &pr, &e), GM_E_CANCELED);
    free(pix);
    synth_free(&s);
}

static synth fault_case;

static gm_status fault_body(void *ctx)
{
    (void)ctx;
    gm_match_input in = input_of(&fault_case);
    gm_match_params p = {1e9, 0.8, 1.25, 1, 1, 0};
    double pix[2 * 300];
    gm_match_output out = {pix, NULL, NULL, NULL, 0, 0, 0, 0, 0, 0, 0};
    return gm_match(&in, &p, &out, NULL, NULL);
}

static void test_allocation_failures(void)
{
    synth_make(&fault_case, 20, 20, 5, 300, 0.0);
    CHECK(gmt_fault_loop(fault_body, NULL, GM_OK) > 5);
    synth_free(&fault_case);
}

GMT_MAIN(GMT_CASE(test_agrees_with_brute_force),
         GMT_CASE(test_agrees_with_brute_force_when_pairs_are_flagged),
         GMT_CASE(test_subpixel_recovers_fractional_positions),
         GMT_CASE(test_threshold_and_candidates), GMT_CASE(test_cancel),
         GMT_CASE(test_allocation_failures))
