/*
 * "%.9g" without the C library's general conversion (core/decimal.h). glibc's printf
 * converts through exact multi-precision arithmetic, 145 ns a number here: a third of the
 * time of writing textured.obj (Igea 33K: 34 ms of the write stage) and, with strtod, 14 ms of
 * every job's uv stage (the uv are rounded to what the file will say).
 *
 * The nine digits are the integer nearest to |v| · 10^(8−E) (E the decimal exponent): one
 * multiplication or division in long double by an exact power of ten (10^k has a 64-bit
 * significand up to k = 27), so the scaled value is within 2^-64 of its size (≤ 6e-11 at
 * 1e9) of the true one, and its rounding to an integer is certain unless its fraction lies
 * within 1e-7 of one half. Those (about 2 in 10^7), zero, infinities, NaN, subnormals and
 * exponents outside -19..35 go to snprintf itself. Reading back (gmi_round9) is Clinger's
 * fast path: the 9-digit integer and 10^|E−8| ≤ 10^22 are exact doubles, so one IEEE
 * multiplication or division is the correctly rounded value strtod gives.
 */
#include "core/decimal.h"

#include <locale.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const long double pow10l_exact[28] = {1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,
                                             1e7L,  1e8L,  1e9L,  1e10L, 1e11L, 1e12L, 1e13L,
                                             1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L, 1e20L,
                                             1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L};

static const double pow10_exact[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* a · 10^(8−e) in long double; 0 when the power is not exact. */
static long double scaled(double a, int e)
{
    int p = 8 - e;
    if (p >= 0)
        return p <= 27 ? (long double)a * pow10l_exact[p] : 0.0L;
    return -p <= 27 ? (long double)a / pow10l_exact[-p] : 0.0L;
}

/* The nine digits d (10^8 ≤ d < 10^9) and exponent *e of a > 0 (normal, finite): a rounds
 * to d · 10^(*e − 8). 0 when the fast path cannot be sure. */
static int nine(double a, uint32_t *d, int *e)
{
    if (!(a >= 0x1p-1022) || !(a <= 1e35))
        return 0;
    int x = (int)floor(log10(a));
    long double y = scaled(a, x);
    if (y < 99999999.5L) /* log10 rounded up across a power of ten */
        y = scaled(a, --x);
    else if (y >= 999999999.5L)
        y = scaled(a, ++x);
    if (!(y >= 99999999.5L && y < 999999999.5L))
        return 0;
    long double f = y - floorl(y);
    if (fabsl(f - 0.5L) < 1e-7L)
        return 0;
    uint64_t r = (uint64_t)(y + 0.5L);
    if (r == 1000000000u) { /* 9.999999995e… rounds to the next power of ten */
        r = 100000000u;
        x++;
    }
    if (r < 100000000u || r > 999999999u)
        return 0;
    *d = (uint32_t)r;
    *e = x;
    return 1;
}

void gmi_decimal_point_dot(char *s, int n)
{
    const char *dp = localeconv()->decimal_point;
    if (dp && dp[0] && dp[0] != '.' && !dp[1])
        for (int i = 0; i < n; i++)
            if (s[i] == dp[0])
                s[i] = '.';
}

/* snprintf's own, with the locale's decimal point made '.'. */
static int fallback(double v, char *s, size_t cap)
{
    int n = snprintf(s, cap, "%.9g", v);
    if (n <= 0 || (size_t)n >= cap)
        return 0;
    gmi_decimal_point_dot(s, n);
    return n;
}

int gmi_g9(double v, char *s, size_t cap)
{
    uint32_t d;
    int e;
    if (cap < 32 || !nine(fabs(v), &d, &e))
        return fallback(v, s, cap);
    char dig[9];
    for (int i = 8; i >= 0; i--) {
        dig[i] = (char)('0' + d % 10);
        d /= 10;
    }
    int nd = 9; /* significant digits once trailing zeros are dropped */
    while (nd > 1 && dig[nd - 1] == '0')
        nd--;
    int n = 0;
    if (signbit(v))
        s[n++] = '-';
    if (e < -4 || e >= 9) { /* d.ddde±XX */
        s[n++] = dig[0];
        if (nd > 1) {
            s[n++] = '.';
            memcpy(s + n, dig + 1, (size_t)(nd - 1));
            n += nd - 1;
        }
        s[n++] = 'e';
        s[n++] = e < 0 ? '-' : '+';
        int ae = e < 0 ? -e : e;
        if (ae >= 100)
            s[n++] = (char)('0' + ae / 100);
        s[n++] = (char)('0' + ae / 10 % 10);
        s[n++] = (char)('0' + ae % 10);
    } else if (e >= 0) { /* e + 1 integer digits, then what is left */
        memcpy(s + n, dig, (size_t)(e + 1));
        n += e + 1;
        if (nd > e + 1) {
            s[n++] = '.';
            memcpy(s + n, dig + e + 1, (size_t)(nd - e - 1));
            n += nd - e - 1;
        }
    } else { /* 0.000ddd */
        s[n++] = '0';
        s[n++] = '.';
        for (int i = 0; i < -e - 1; i++)
            s[n++] = '0';
        memcpy(s + n, dig, (size_t)nd);
        n += nd;
    }
    s[n] = 0;
    return n;
}

double gmi_round9(double v)
{
    uint32_t d;
    int e;
    if (nine(fabs(v), &d, &e) && e - 8 >= -22 && e - 8 <= 22) {
        double r = e >= 8 ? (double)d * pow10_exact[e - 8] : (double)d / pow10_exact[8 - e];
        return signbit(v) ? -r : r;
    }
    char b[40];
    snprintf(b, sizeof b, "%.9g", v); /* read back in the same locale it was written in */
    return strtod(b, NULL);
}
