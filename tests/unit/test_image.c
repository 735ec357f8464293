/* The image object: creation, accessors, digest, format detection, bilinear sampling. */
#include <geomask/hash.h>
#include <geomask/image.h>

#include "harness.h"

static void test_create_and_accessors(void)
{
    uint8_t px[2 * 3 * 4];
    for (int i = 0; i < 24; i++)
        px[i] = (uint8_t)(i * 10);
    gm_image *im = NULL;
    gm_error e;
    CHECK_OK(gm_image_create(3, 2, 4, px, &im, &e), &e);
    CHECK_EQ_INT(gm_image_width(im), 3);
    CHECK_EQ_INT(gm_image_height(im), 2);
    CHECK_EQ_INT(gm_image_channels(im), 4);
    CHECK(gm_image_pixels(im) != px && !memcmp(gm_image_pixels(im), px, sizeof px));
    const gm_image_info *info = gm_image_source_info(im);
    CHECK_EQ_INT(info->format, GM_IMAGE_FORMAT_MEMORY);
    CHECK_EQ_INT(info->width, 3);
    CHECK_EQ_INT(info->height, 2);
    CHECK_EQ_INT(info->channels, 4);
    CHECK_EQ_INT(info->source_channels, 4);
    CHECK_EQ_INT(info->source_bit_depth, 8);
    /* the digest covers the shape as well as the bytes: 3 x 2 and 2 x 3 differ */
    uint8_t digest[GM_SHA256_SIZE];
    gm_sha256(px, sizeof px, digest);
    CHECK(memcmp(digest, gm_image_digest(im), GM_SHA256_SIZE) != 0);
    gm_image *same = NULL, *turned = NULL;
    CHECK_OK(gm_image_create(3, 2, 4, px, &same, &e), &e);
    CHECK_OK(gm_image_create(2, 3, 4, px, &turned, &e), &e);
    CHECK(!memcmp(gm_image_digest(same), gm_image_digest(im), GM_SHA256_SIZE));
    CHECK(memcmp(gm_image_digest(turned), gm_image_digest(im), GM_SHA256_SIZE) != 0);
    gm_image_free(same);
    gm_image_free(turned);
    gm_image_free(im);
    gm_image_free(NULL);

    CHECK_EQ_INT(gm_image_create(3, 2, 2, px, &im, &e), GM_E_INVALID_ARG);
    CHECK(im == NULL);
    CHECK_EQ_INT(gm_image_create(0, 2, 3, px, &im, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(gm_image_create(3, -1, 3, px, &im, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(gm_image_create(3, 2, 3, NULL, &im, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(gm_image_create(INT64_MAX / 2, 4, 3, px, &im, &e), GM_E_LIMIT);
    CHECK(im == NULL);
}

static void test_format_names_and_detection(void)
{
    CHECK_STR_EQ(gm_image_format_name(GM_IMAGE_FORMAT_PNG), "png");
    CHECK_STR_EQ(gm_image_format_name(GM_IMAGE_FORMAT_JPEG), "jpeg");
    CHECK_STR_EQ(gm_image_format_name(GM_IMAGE_FORMAT_MEMORY), "memory");
    CHECK_STR_EQ(gm_image_format_name(GM_IMAGE_FORMAT_UNKNOWN), "unknown");
    CHECK_STR_EQ(gm_image_format_name((gm_image_format)42), "unknown");

    gm_image *im = NULL;
    gm_image_info info;
    gm_error e;
    const char gif[] = "GIF89a\x01\x00\x01\x00";
    CHECK_EQ_INT(gm_image_decode(gif, sizeof gif, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "not a PNG or JPEG");
    CHECK_EQ_INT(gm_image_probe(gif, sizeof gif, NULL, &info, &e), GM_E_PARSE);
    CHECK_EQ_INT(info.format, GM_IMAGE_FORMAT_UNKNOWN);
    CHECK_EQ_INT(gm_image_decode(gif, 0, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "empty");
    /* a PNG signature alone is a PNG cut short, not an unknown file */
    const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    CHECK_EQ_INT(gm_image_decode(sig, sizeof sig, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "truncated PNG");
    const unsigned char soi[4] = {0xFF, 0xD8, 0xFF, 0xE0};
    CHECK_EQ_INT(gm_image_decode(soi, sizeof soi, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "JPEG");
    gm_image_limits l = {.max_bytes = 4};
    CHECK_EQ_INT(gm_image_decode(gif, sizeof gif, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "11 bytes, over the limit of 4");
    CHECK(im == NULL);
}

static void test_sample_bilinear(void)
{
    /* 3 × 2 gray-ish RGB image: channel 0 = 10 × (x + 3y), channel 1 = 200, channel 2 = x */
    uint8_t px[3 * 2 * 3];
    for (int y = 0; y < 2; y++)
        for (int x = 0; x < 3; x++) {
            uint8_t *p = px + (y * 3 + x) * 3;
            p[0] = (uint8_t)(10 * (x + 3 * y));
            p[1] = 200;
            p[2] = (uint8_t)x;
        }
    gm_image *im = NULL;
    CHECK_OK(gm_image_create(3, 2, 3, px, &im, NULL), NULL);
    uint8_t c[4] = {0, 0, 0, 77};

    gm_image_sample(im, 1.5, 0.5, c); /* centre of pixel (1, 0): exact */
    CHECK_EQ_INT(c[0], 10);
    CHECK_EQ_INT(c[1], 200);
    CHECK_EQ_INT(c[2], 1);
    CHECK_EQ_INT(c[3], 77); /* only `channels` bytes written */

    gm_image_sample(im, 2.0, 1.0, c); /* between pixels (1..2, 0..1): mean of 10, 20, 40, 50 */
    CHECK_EQ_INT(c[0], 30);
    gm_image_sample(im, 1.0, 0.5, c); /* halfway between (0, 0) and (1, 0): 5 */
    CHECK_EQ_INT(c[0], 5);
    gm_image_sample(im, 0.75, 1.25, c); /* rows give 2.5 and 32.5; 0.25·2.5 + 0.75·32.5 */
    CHECK_EQ_INT(c[0], 25);

    /* clamped: at and beyond the borders the edge pixel's value */
    gm_image_sample(im, 0.0, 0.0, c);
    CHECK_EQ_INT(c[0], 0);
    gm_image_sample(im, -5.0, 0.25, c);
    CHECK_EQ_INT(c[0], 0);
    gm_image_sample(im, 3.0, 2.0, c);
    CHECK_EQ_INT(c[0], 50);
    gm_image_sample(im, 1e300, 1e300, c);
    CHECK_EQ_INT(c[0], 50);
    gm_image_sample(im, 2.5, -3.0, c);
    CHECK_EQ_INT(c[0], 20);
    gm_image_sample(im, NAN, NAN, c); /* defined, not a crash */
    CHECK_EQ_INT(c[0], 0);
    gm_image_free(im);

    /* rounding to nearest and RGBA: 0 and 255 halfway give 128 (127.5 rounds up) */
    uint8_t two[2 * 4] = {0, 0, 0, 0, 255, 255, 255, 255};
    CHECK_OK(gm_image_create(2, 1, 4, two, &im, NULL), NULL);
    gm_image_sample(im, 1.0, 0.5, c);
    CHECK(c[0] == 128 && c[1] == 128 && c[2] == 128 && c[3] == 128);
    gm_image_sample(im, 1.3, 0.5, c); /* 0.8 × 255 = 204 */
    CHECK_EQ_INT(c[3], 204);
    gm_image_free(im);

    /* a 1 × 1 image is constant everywhere */
    uint8_t one[3] = {9, 8, 7};
    CHECK_OK(gm_image_create(1, 1, 3, one, &im, NULL), NULL);
    gm_image_sample(im, 0.9, 0.1, c);
    CHECK(c[0] == 9 && c[1] == 8 && c[2] == 7);
    gm_image_free(im);
}

static gm_status create_body(void *ctx)
{
    (void)ctx;
    uint8_t px[12] = {0};
    gm_image *im = NULL;
    gm_status st = gm_image_create(2, 2, 3, px, &im, NULL);
    gm_image_free(im);
    return st;
}

static void test_allocation_failures(void)
{
    CHECK_EQ_INT(gmt_fault_loop(create_body, NULL, GM_OK), 2);
}

GMT_MAIN(GMT_CASE(test_create_and_accessors), GMT_CASE(test_format_names_and_detection),
         GMT_CASE(test_sample_bilinear), GMT_CASE(test_allocation_failures))
