/*
 * Images: PNG (libpng: every colour type, 1–16 bit, palette, gray, alpha, interlaced) and
 * JPEG (libjpeg-turbo) decoded to 8-bit RGB or RGBA, rows top to bottom; PNG encoding for
 * the texture artifact.
 *
 * Size limits are checked from the header, before any pixel is decoded, so a
 * decompression bomb is refused without allocating its pixels (libpng's user limits are
 * set too).
 */
#ifndef GM_IMAGE_H
#define GM_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "sink.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct gm_image gm_image;

typedef enum gm_image_format {
    GM_IMAGE_FORMAT_UNKNOWN = 0,
    GM_IMAGE_FORMAT_PNG,
    GM_IMAGE_FORMAT_JPEG,
    GM_IMAGE_FORMAT_MEMORY /* made by gm_image_create */
} gm_image_format;

/* "png", "jpeg", "memory", "unknown". */
const char *gm_image_format_name(gm_image_format format);

/* A zero field takes the default in brackets (SPEC section 1). */
typedef struct gm_image_limits {
    int64_t max_width;  /* [10,000] */
    int64_t max_height; /* [10,000] */
    int64_t max_pixels; /* [100,000,000] */
    size_t max_bytes;   /* encoded input size [256 MiB] */
} gm_image_limits;

/* What the header says, without decoding pixels. */
typedef struct gm_image_info {
    gm_image_format format;
    int64_t width, height;
    int source_channels;  /* channels in the file: 1 gray, 2 gray+alpha, 3, 4 */
    int source_bit_depth; /* 1, 2, 4, 8 or 16 */
    int palette;          /* PNG palette image */
    int interlaced;       /* PNG Adam7 / progressive JPEG */
    int channels;         /* channels after decoding: 3 (RGB) or 4 (RGBA) */
} gm_image_info;

/*
 * Read the header only. GM_E_PARSE (not PNG/JPEG, malformed header), GM_E_LIMIT (over the
 * limits, checked here), GM_E_UNSUPPORTED (e.g. CMYK JPEG), GM_E_NOMEM.
 */
gm_status gm_image_probe(const void *data, size_t size, const gm_image_limits *limits,
                         gm_image_info *info, gm_error *err);

/*
 * Decode to 8 bits per channel: gray → RGB, palette → RGB(A), 16-bit → 8-bit (rounded),
 * alpha kept (RGBA) when the file has alpha or a tRNS chunk. Errors as gm_image_probe,
 * plus GM_E_PARSE for a truncated or corrupt pixel stream.
 */
gm_status gm_image_decode(const void *data, size_t size, const gm_image_limits *limits,
                          gm_image **out, gm_error *err);

/* Make an image from pixels (copied): channels 3 or 4, rows top to bottom, tightly packed. */
gm_status gm_image_create(int64_t width, int64_t height, int channels, const uint8_t *pixels,
                          gm_image **out, gm_error *err);

void gm_image_free(gm_image *image);

int64_t gm_image_width(const gm_image *image);
int64_t gm_image_height(const gm_image *image);
int gm_image_channels(const gm_image *image);
/* width × height × channels bytes. */
const uint8_t *gm_image_pixels(const gm_image *image);
/* The header facts of the source (format and source_* fields of the decoded file). */
const gm_image_info *gm_image_source_info(const gm_image *image);
/* SHA-256 of the bytes given to gm_image_decode (of the shape and pixels for
 * gm_image_create). */
const uint8_t *gm_image_digest(const gm_image *image);

/*
 * Bilinear colour at pixel coordinates (x, y) (SPEC section 1: the centre of pixel (i, j)
 * is (i + 0.5, j + 0.5)); clamped at the border. Writes `channels` bytes to rgba.
 */
void gm_image_sample(const gm_image *image, double x, double y, uint8_t *rgba);

/* Encode as an 8-bit RGB/RGBA PNG, non-interlaced. GM_E_CALLBACK when the sink fails. */
gm_status gm_image_write_png(const gm_image *image, const gm_sink *sink, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
