/* Status names, error buffers, progress ticking, the membuf sink, allocator hooks, order
 * statistics (percentile and median by selection against a sort), nine-digit decimals
 * against snprintf and strtod. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/geomask.h>

#include "core/decimal.h"
#include "core/dense.h"
#include "core/internal.h"
#include "harness.h"

static void test_status_names_cover_every_value(void)
{
    for (int s = 0; s < GM_STATUS_COUNT; s++) {
        CHECK(strcmp(gm_status_name((gm_status)s), "unknown") != 0);
        CHECK(strcmp(gm_status_str((gm_status)s), "unknown status") != 0);
    }
    CHECK_STR_EQ(gm_status_name(GM_OK), "ok");
    CHECK_STR_EQ(gm_status_name(GM_E_PARSE), "parse");
    CHECK_STR_EQ(gm_status_name((gm_status)GM_STATUS_COUNT), "unknown");
}

static void test_error_helpers_fill_line_and_element(void)
{
    gm_error e;
    gm_error_clear(&e);
    CHECK_EQ_INT(e.element, -1);
    CHECK_EQ_INT(gmi_error_line(&e, GM_E_PARSE, 12, "bad %s", "token"), GM_E_PARSE);
    CHECK_STR_EQ(e.msg, "bad token");
    CHECK_EQ_INT(e.line, 12);
    CHECK_EQ_INT(gmi_error_element(&e, GM_E_LIMIT, 3, "too big"), GM_E_LIMIT);
    CHECK_EQ_INT(e.element, 3);
    CHECK_EQ_INT(e.line, 0);
    CHECK_EQ_INT(gmi_error(NULL, GM_E_SOLVER, "no buffer"), GM_E_SOLVER);
}

static void test_stage_names(void)
{
    CHECK_STR_EQ(gm_stage_name(GM_STAGE_LOAD), "load");
    CHECK_STR_EQ(gm_stage_name(GM_STAGE_GEODESICS_IMAGE), "geodesics_image");
    CHECK_STR_EQ(gm_stage_name(GM_STAGE_WRITE), "write");
    CHECK_STR_EQ(gm_stage_name(GM_STAGE_COUNT), "unknown");
}

typedef struct tick_log {
    int calls;
    double last;
} tick_log;

static void on_tick(void *user, gm_stage stage, double f)
{
    tick_log *l = user;
    l->calls++;
    l->last = f;
    (void)stage;
}

static void test_ticker_rate_limits_and_cancels(void)
{
    atomic_int cancel = 0;
    tick_log log = {0, 0};
    gm_progress p = {on_tick, &log, &cancel};
    gmi_ticker t;
    gmi_ticker_init(&t, &p, GM_STAGE_MATCHING);
    for (int i = 0; i <= 10000; i++)
        CHECK_EQ_INT(gmi_tick(&t, i / 10000.0), GM_OK);
    /* one report per 1 %, plus possibly a few time-based ones */
    CHECK(log.calls >= 100 && log.calls <= 110);
    CHECK_NEAR(log.last, 1.0, 0.011);
    atomic_store(&cancel, 1);
    CHECK_EQ_INT(gmi_tick(&t, 0.5), GM_E_CANCELED);
    CHECK(gmi_canceled(&p));
    gmi_ticker_init(&t, NULL, GM_STAGE_LOAD);
    CHECK_EQ_INT(gmi_tick(&t, 0.5), GM_OK);
}

static void test_membuf_grows(void)
{
    gm_membuf b = {0};
    gm_sink s = gm_membuf_sink(&b);
    char chunk[1000];
    memset(chunk, 'x', sizeof chunk);
    for (int i = 0; i < 100; i++)
        CHECK_EQ_INT(s.write(s.user, chunk, sizeof chunk), 0);
    CHECK_EQ_INT(b.size, 100000);
    CHECK(b.data[99999] == 'x');
    gm_membuf_free(&b);
    CHECK(b.data == NULL && b.size == 0);
}

static gm_status membuf_body(void *ctx)
{
    (void)ctx;
    gm_membuf b = {0};
    char chunk[5000] = {0};
    gm_status st = GM_OK;
    for (int i = 0; i < 20 && st == GM_OK; i++)
        st = gm_membuf_append(&b, chunk, sizeof chunk);
    gm_membuf_free(&b);
    return st;
}

static void test_fault_loop_on_membuf(void)
{
    long calls = gmt_fault_loop(membuf_body, NULL, GM_OK);
    CHECK(calls >= 2);
}

static void test_system_info_reports_openblas(void)
{
    gm_system_info si;
    gm_system_info_get(&si);
    CHECK(si.cpus >= 1);
    CHECK(si.cholmod[0] != 0);
    CHECK_MSG(si.blas_is_openblas, "dgemm_ comes from %s (%s)", si.blas_library, si.blas);
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* numpy's linear percentile of a sorted array: the reference */
static double sorted_percentile(const double *v, size_t n, double q)
{
    double pos = q / 100.0 * (double)(n - 1);
    size_t i = (size_t)pos;
    return i + 1 >= n ? v[n - 1] : v[i] + (pos - (double)i) * (v[i + 1] - v[i]);
}

static void test_percentile_and_median_against_a_sort(void)
{
    static const double qs[] = {0, 5, 37.5, 50, 95, 99.9, 100};
    double v[301], w[301], ref[301];
    srand(3);
    for (int trial = 0; trial < 200; trial++) {
        size_t n = 1 + (size_t)(rand() % 300);
        int levels = trial % 3 == 0 ? 4 : 100000; /* many ties, or few */
        for (size_t i = 0; i < n; i++)
            v[i] = (double)(rand() % levels) / 7.0;
        memcpy(ref, v, n * sizeof *v);
        qsort(ref, n, sizeof *ref, cmp_d);
        for (size_t k = 0; k < sizeof qs / sizeof *qs; k++) {
            memcpy(w, v, n * sizeof *v);
            double got = gmi_percentile(w, n, qs[k]), want = sorted_percentile(ref, n, qs[k]);
            CHECK_MSG(got == want, "n %zu q %g: %.17g, sorted %.17g", n, qs[k], got, want);
            qsort(w, n, sizeof *w, cmp_d); /* reordered, nothing lost */
            CHECK(memcmp(w, ref, n * sizeof *w) == 0);
        }
        memcpy(w, v, n * sizeof *v);
        double med = n % 2 ? ref[n / 2] : 0.5 * (ref[n / 2 - 1] + ref[n / 2]);
        CHECK(gmi_median(w, n) == med);
    }
}

/* gmi_g9 prints what snprintf's "%.9g" prints and gmi_round9 reads back what strtod reads
 * from it, over random bit patterns (every exponent, subnormals, zeros, infinities and NaN
 * among them), uv-like values, values from floats, integers, powers of ten and their
 * neighbours, and exact ties of the ninth digit (which snprintf rounds to even). */
static unsigned long long g9_rng = 0x2545F4914F6CDD1DULL;
static uint64_t g9_next(void)
{
    g9_rng ^= g9_rng << 13, g9_rng ^= g9_rng >> 7, g9_rng ^= g9_rng << 17;
    return g9_rng;
}

static int g9_check(double v)
{
    char a[40], b[40];
    int na = gmi_g9(v, a, sizeof a), nb = snprintf(b, sizeof b, "%.9g", v);
    double ra = gmi_round9(v), rb = strtod(b, NULL);
    int ok =
        na == nb && !strcmp(a, b) && (memcmp(&ra, &rb, sizeof ra) == 0 || (isnan(ra) && isnan(rb)));
    if (!ok)
        printf("  %.17g: gmi_g9 \"%s\" snprintf \"%s\"; round9 %.17g strtod %.17g\n", v, a, b, ra,
               rb);
    return ok;
}

static void test_g9_matches_snprintf(void)
{
    int bad = 0;
    for (int i = 0; i < 300000 && bad < 5; i++) {
        uint64_t u = g9_next();
        double v;
        memcpy(&v, &u, sizeof v);
        bad += !g9_check(v);
        double w = (double)(u >> 11) / 9007199254740992.0; /* [0, 1): uv */
        bad += !g9_check(w) + !g9_check(-w * 3e3) + !g9_check(w * 1e-6);
        float f = (float)((double)(int64_t)u / 9.2e18 * 5.0);
        bad += !g9_check((double)f);
        bad += !g9_check((double)(int64_t)(u % 4000000000ULL) - 2e9);
    }
    for (int p = -40; p <= 40 && bad < 5; p++) {
        double t = pow(10.0, p);
        bad += !g9_check(t) + !g9_check(nextafter(t, 0)) + !g9_check(nextafter(t, INFINITY));
        bad += !g9_check(-t) + !g9_check(9.9999999949999 * t) + !g9_check(9.999999995 * t);
        bad += !g9_check(9.9999999951 * t) + !g9_check(1.00000000049 * t);
    }
    /* ties: ten significant digits ending in 5, exactly representable */
    static const double ties[] = {1234567.125,
                                  2.5,
                                  12345678.25,
                                  123456789.5,
                                  987654321.5,
                                  1.2345678125,
                                  0.000123456789,
                                  1e-5,
                                  99999999.5,
                                  999999999.5,
                                  0.0001,
                                  0.00001,
                                  1e9,
                                  123456789e9,
                                  0.0,
                                  -0.0};
    for (size_t i = 0; i < sizeof ties / sizeof ties[0]; i++)
        bad += !g9_check(ties[i]);
    bad += !g9_check(INFINITY) + !g9_check(-INFINITY) + !g9_check(NAN) + !g9_check(5e-324);
    CHECK_EQ_INT(bad, 0);
}

GMT_MAIN(GMT_CASE(test_status_names_cover_every_value),
         GMT_CASE(test_error_helpers_fill_line_and_element), GMT_CASE(test_stage_names),
         GMT_CASE(test_ticker_rate_limits_and_cancels), GMT_CASE(test_membuf_grows),
         GMT_CASE(test_fault_loop_on_membuf), GMT_CASE(test_system_info_reports_openblas),
         GMT_CASE(test_percentile_and_median_against_a_sort), GMT_CASE(test_g9_matches_snprintf))
