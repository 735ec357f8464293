/*
 * Nine significant decimal digits (core/decimal.c): the numbers of the text artifacts
 * (textured.obj) and the uv those artifacts carry, which the uv stage rounds to what the
 * file will say (pipeline/texture.c).
 */
#ifndef GM_CORE_DECIMAL_H
#define GM_CORE_DECIMAL_H

#include <stddef.h>

/* v as the C locale's "%.9g" prints it ('.' decimal point whatever LC_NUMERIC says), into
 * s (cap ≥ 32); returns the length. Byte for byte the same as snprintf. */
int gmi_g9(double v, char *s, size_t cap);

/* The double that "%.9g" of v reads back as (strtod of it), the same bits. */
double gmi_round9(double v);

/* The C library's decimal point in s[0 .. n) made '.' (a host that set LC_NUMERIC must not
 * break a file). */
void gmi_decimal_point_dot(char *s, int n);

#endif
