/*
 * JPEG decoding: gray and RGB, baseline and progressive (written here with libjpeg at
 * quality 100) within a small tolerance, CMYK conversion, unsupported colour spaces,
 * limits, every truncated prefix, the digest, and allocation failures.
 */
#include <stdio.h>

#include <jpeglib.h>

#include <geomask/hash.h>
#include <geomask/image.h>

#include "harness.h"

#define W 48
#define H 40

typedef struct jspec {
    int components; /* 1 gray, 2 unknown, 3 RGB (stored YCbCr), 4 CMYK */
    int progressive;
    int w, h;
} jspec;

/* A smooth picture (JPEG's error on it is small and predictable). */
static unsigned char value(int x, int y, int c)
{
    return (unsigned char)(40 + x * 3 + y * 2 + c * 25);
}

static unsigned char *encode(const jspec *s, size_t *size)
{
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr jerr;
    c.err = jpeg_std_error(&jerr);
    jpeg_create_compress(&c);
    unsigned char *out = NULL;
    unsigned long n = 0;
    jpeg_mem_dest(&c, &out, &n);
    c.image_width = (JDIMENSION)s->w;
    c.image_height = (JDIMENSION)s->h;
    c.input_components = s->components;
    c.in_color_space = s->components == 1   ? JCS_GRAYSCALE
                       : s->components == 3 ? JCS_RGB
                       : s->components == 4 ? JCS_CMYK
                                            : JCS_UNKNOWN;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, 100, TRUE);
    for (int k = 0; k < c.num_components; k++) /* 4:4:4 */
        c.comp_info[k].h_samp_factor = c.comp_info[k].v_samp_factor = 1;
    if (s->progressive)
        jpeg_simple_progression(&c);
    jpeg_start_compress(&c, TRUE);
    unsigned char *row = malloc((size_t)(s->w * s->components));
    while (c.next_scanline < c.image_height) {
        for (int x = 0; x < s->w; x++)
            for (int k = 0; k < s->components; k++)
                row[x * s->components + k] = value(x, (int)c.next_scanline, k);
        JSAMPROW r = row;
        jpeg_write_scanlines(&c, &r, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    free(row);
    *size = n;
    return out;
}

static void test_gray_and_rgb_baseline_and_progressive(void)
{
    for (int comps = 1; comps <= 3; comps += 2)
        for (int prog = 0; prog < 2; prog++) {
            jspec s = {comps, prog, W, H};
            size_t size;
            unsigned char *file = encode(&s, &size);
            gm_image *im = NULL;
            gm_error e;
            CHECK_OK(gm_image_decode(file, size, NULL, &im, &e), &e);
            if (!im) {
                free(file);
                continue;
            }
            const gm_image_info *info = gm_image_source_info(im);
            CHECK_EQ_INT(info->format, GM_IMAGE_FORMAT_JPEG);
            CHECK_EQ_INT(info->source_channels, comps);
            CHECK_EQ_INT(info->source_bit_depth, 8);
            CHECK_EQ_INT(info->interlaced, prog);
            CHECK_EQ_INT(info->palette, 0);
            CHECK_EQ_INT(gm_image_channels(im), 3);
            CHECK_EQ_INT(gm_image_width(im), W);
            CHECK_EQ_INT(gm_image_height(im), H);
            const unsigned char *p = gm_image_pixels(im);
            int worst = 0;
            double total = 0;
            for (int y = 0; y < H; y++)
                for (int x = 0; x < W; x++)
                    for (int k = 0; k < 3; k++) {
                        int want = value(x, y, comps == 1 ? 0 : k);
                        int d = abs(p[(y * W + x) * 3 + k] - want);
                        worst = d > worst ? d : worst;
                        total += d;
                    }
            CHECK_MSG(worst <= 3, "components %d progressive %d: max error %d", comps, prog, worst);
            CHECK_MSG(total / (W * H * 3) < 1.0, "mean error %g", total / (W * H * 3));
            if (comps == 1) /* gray widened: R = G = B exactly */
                for (int i = 0; i < W * H; i++)
                    CHECK(p[3 * i] == p[3 * i + 1] && p[3 * i] == p[3 * i + 2]);

            uint8_t digest[GM_SHA256_SIZE];
            gm_sha256(file, size, digest);
            CHECK(!memcmp(digest, gm_image_digest(im), GM_SHA256_SIZE));
            gm_image_info probed;
            CHECK_OK(gm_image_probe(file, size, NULL, &probed, &e), &e);
            CHECK(!memcmp(&probed, info, sizeof probed));
            gm_image_free(im);
            free(file);
        }
}

static void test_cmyk_converted_to_rgb(void)
{
    jspec s = {4, 0, W, H};
    size_t size;
    unsigned char *file = encode(&s, &size);
    gm_image *im = NULL;
    gm_error e;
    CHECK_OK(gm_image_decode(file, size, NULL, &im, &e), &e);
    if (im) {
        CHECK_EQ_INT(gm_image_source_info(im)->source_channels, 4);
        CHECK_EQ_INT(gm_image_channels(im), 3);
        /* libjpeg writes an Adobe marker with CMYK, whose samples read as inverted inks */
        const unsigned char *p = gm_image_pixels(im);
        int worst = 0;
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++)
                for (int k = 0; k < 3; k++) {
                    int want = (value(x, y, k) * value(x, y, 3) + 127) / 255;
                    int d = abs(p[(y * W + x) * 3 + k] - want);
                    worst = d > worst ? d : worst;
                }
        CHECK_MSG(worst <= 4, "max error %d", worst);
    }
    gm_image_free(im);
    free(file);
}

static void test_unknown_colour_space_unsupported(void)
{
    jspec s = {2, 0, 16, 16};
    size_t size;
    unsigned char *file = encode(&s, &size);
    gm_image *im = NULL;
    gm_image_info info;
    gm_error e;
    CHECK_EQ_INT(gm_image_decode(file, size, NULL, &im, &e), GM_E_UNSUPPORTED);
    CHECK_CONTAINS(e.msg, "2 colour components");
    CHECK(im == NULL);
    CHECK_EQ_INT(gm_image_probe(file, size, NULL, &info, &e), GM_E_UNSUPPORTED);
    free(file);
}

/* Rewrite the SOF's height and width (16-bit big-endian each). */
static void patch_sof(unsigned char *file, size_t size, unsigned w, unsigned h)
{
    for (size_t i = 2; i + 8 < size; i++)
        if (file[i] == 0xFF && (file[i + 1] == 0xC0 || file[i + 1] == 0xC2)) {
            file[i + 5] = (unsigned char)(h >> 8);
            file[i + 6] = (unsigned char)h;
            file[i + 7] = (unsigned char)(w >> 8);
            file[i + 8] = (unsigned char)w;
            return;
        }
}

static void test_limits(void)
{
    jspec s = {3, 1, W, H};
    size_t size;
    unsigned char *file = encode(&s, &size);
    gm_image *im = NULL;
    gm_image_info info;
    gm_error e;
    gm_image_limits l = {.max_width = W - 1};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "48 x 40 pixels, over the 47 x 10000 limit");
    CHECK_EQ_INT(gm_image_probe(file, size, &l, &info, &e), GM_E_LIMIT);
    l = (gm_image_limits){.max_pixels = W * H - 1};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    l = (gm_image_limits){.max_width = W, .max_height = H, .max_pixels = W * H};
    CHECK_OK(gm_image_decode(file, size, &l, &im, &e), &e);
    gm_image_free(im);

    /* SOF claiming 60000 x 60000: refused from the header, nothing decoded */
    patch_sof(file, size, 60000, 60000);
    im = NULL;
    CHECK_EQ_INT(gm_image_decode(file, size, NULL, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "60000 x 60000");
    CHECK(im == NULL);
    free(file);
}

static void test_header_larger_than_its_data(void)
{
    /* 9000 × 9000 is within the limits, but 1.3 M blocks need more than the file's bits:
     * refused from the header, before libjpeg's coefficient buffer or our pixels */
    for (int prog = 0; prog < 2; prog++) {
        jspec s = {3, prog, W, H};
        size_t size;
        unsigned char *file = encode(&s, &size);
        patch_sof(file, size, 9000, 9000);
        gm_image *im = NULL;
        gm_image_info info;
        gm_error e;
        gmt_fault_arm(0);
        gm_status st = gm_image_decode(file, size, NULL, &im, &e);
        long calls = atomic_load(&gmt_alloc_calls);
        gmt_fault_disarm();
        CHECK_EQ_INT(st, GM_E_PARSE);
        CHECK_CONTAINS(e.msg, "cannot hold the pixels of a 9000 x 9000 image");
        CHECK_EQ_INT(calls, 0);
        CHECK_EQ_INT(gm_image_probe(file, size, NULL, &info, &e), GM_E_PARSE);
        /* the real size passes the same bound */
        patch_sof(file, size, W, H);
        CHECK_OK(gm_image_decode(file, size, NULL, &im, &e), &e);
        gm_image_free(im);
        free(file);
    }
}

static void test_every_truncated_prefix_fails_cleanly(void)
{
    for (int prog = 0; prog < 2; prog++) {
        jspec s = {3, prog, 24, 16};
        size_t size;
        unsigned char *file = encode(&s, &size);
        int bad = 0;
        for (size_t n = 0; n < size; n++) {
            unsigned char *cut = malloc(n ? n : 1);
            memcpy(cut, file, n);
            gm_image *im = NULL;
            gm_error e;
            gm_status st = gm_image_decode(cut, n, NULL, &im, &e);
            if (st != GM_E_PARSE || im || !e.msg[0]) {
                fprintf(stderr, "progressive %d, prefix %zu of %zu: %s %s\n", prog, n, size,
                        gm_status_name(st), e.msg);
                bad++;
            }
            gm_image_info info;
            st = gm_image_probe(cut, n, NULL, &info, &e);
            bad += st != GM_OK && st != GM_E_PARSE;
            free(cut);
        }
        CHECK_EQ_INT(bad, 0);
        gm_image *im = NULL;
        gm_error e;
        CHECK_EQ_INT(gm_image_decode(file, size / 2, NULL, &im, &e), GM_E_PARSE);
        CHECK_CONTAINS(e.msg, "truncated JPEG");
        free(file);
    }
}

static const unsigned char *fault_file;
static size_t fault_size;

static gm_status decode_body(void *ctx)
{
    (void)ctx;
    gm_image *im = NULL;
    gm_status st = gm_image_decode(fault_file, fault_size, NULL, &im, NULL);
    gm_image_free(im);
    return st;
}

static void test_allocation_failures(void)
{
    for (int comps = 3; comps <= 4; comps++) {
        jspec s = {comps, 1, 16, 16};
        size_t size;
        unsigned char *file = encode(&s, &size);
        fault_file = file;
        fault_size = size;
        /* image, pixels (and the CMYK row); libjpeg's own memory is the C library's */
        CHECK_EQ_INT(gmt_fault_loop(decode_body, NULL, GM_OK), comps == 4 ? 3 : 2);
        free(file);
    }
}

GMT_MAIN(GMT_CASE(test_gray_and_rgb_baseline_and_progressive), GMT_CASE(test_cmyk_converted_to_rgb),
         GMT_CASE(test_unknown_colour_space_unsupported), GMT_CASE(test_limits),
         GMT_CASE(test_header_larger_than_its_data),
         GMT_CASE(test_every_truncated_prefix_fails_cleanly), GMT_CASE(test_allocation_failures))
