/*
 * The public images (../shared/data/images, README table): every file decodes to its
 * listed size and kind; astronaut.png's pixels match a checksum computed independently (a
 * plain Python zlib + unfilter decoder); the JPEG Blue Marble matches its lossless PNG
 * copy. Decode times are printed (speed is measured, never asserted).
 */
#include <dirent.h>
#include <time.h>

#include <geomask/hash.h>
#include <geomask/image.h>

#include "harness.h"

static const struct {
    const char *file;
    int width, height;
    gm_image_format format;
    int source_channels;
} table[] = {
    {"astronaut.png", 512, 512, GM_IMAGE_FORMAT_PNG, 3},
    {"astronaut_200.png", 200, 200, GM_IMAGE_FORMAT_PNG, 3},
    {"astronaut_256.png", 256, 256, GM_IMAGE_FORMAT_PNG, 3},
    {"chelsea.png", 451, 300, GM_IMAGE_FORMAT_PNG, 3},
    {"coffee.png", 600, 400, GM_IMAGE_FORMAT_PNG, 3},
    {"brick.png", 512, 512, GM_IMAGE_FORMAT_PNG, 1},
    {"rocket.jpg", 640, 427, GM_IMAGE_FORMAT_JPEG, 3},
    {"hubble_deep_field.jpg", 1000, 872, GM_IMAGE_FORMAT_JPEG, 3},
    {"retina.jpg", 1411, 1411, GM_IMAGE_FORMAT_JPEG, 3},
    {"starry_night_google.jpg", 1280, 1014, GM_IMAGE_FORMAT_JPEG, 3},
    {"land_shallow_topo_2048.jpg", 2048, 1024, GM_IMAGE_FORMAT_JPEG, 3},
    {"land_shallow_topo_2048.png", 2048, 1024, GM_IMAGE_FORMAT_PNG, 3},
    {"spot_texture.png", 1024, 1024, GM_IMAGE_FORMAT_PNG, 3},
};
#define N_TABLE (sizeof table / sizeof table[0])

static gm_image *load(const char *name, double *seconds)
{
    char rel[128];
    snprintf(rel, sizeof rel, "images/%s", name);
    const char *path = gmt_shared(rel);
    size_t size;
    unsigned char *data = path ? gmt_read_file(path, &size) : NULL;
    if (!data)
        return NULL;
    gm_image *im = NULL;
    gm_error e;
    double best = 1e9;
    for (int rep = 0; rep < 3; rep++) { /* best of three, for the printed figure */
        gm_image_free(im);
        im = NULL;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        gm_status st = gm_image_decode(data, size, NULL, &im, &e);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        CHECK_MSG(st == GM_OK, "%s: %s: %s", name, gm_status_name(st), e.msg);
        double s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        best = s < best ? s : best;
    }
    if (im) {
        uint8_t digest[GM_SHA256_SIZE];
        gm_sha256(data, size, digest);
        CHECK_MSG(!memcmp(digest, gm_image_digest(im), GM_SHA256_SIZE), "%s: digest", name);
    }
    free(data);
    *seconds = best;
    return im;
}

static void test_every_image_decodes_with_its_size(void)
{
    if (!gmt_shared("images"))
        GMT_SKIP("../shared/data/images is absent");
    for (size_t i = 0; i < N_TABLE; i++) {
        double s = 0;
        gm_image *im = load(table[i].file, &s);
        CHECK_MSG(im != NULL, "%s did not load", table[i].file);
        if (!im)
            continue;
        const gm_image_info *info = gm_image_source_info(im);
        CHECK_MSG(gm_image_width(im) == table[i].width && gm_image_height(im) == table[i].height,
                  "%s: %lld x %lld", table[i].file, (long long)gm_image_width(im),
                  (long long)gm_image_height(im));
        CHECK_EQ_INT(info->format, table[i].format);
        CHECK_EQ_INT(info->source_channels, table[i].source_channels);
        CHECK_EQ_INT(info->source_bit_depth, 8);
        CHECK_EQ_INT(info->interlaced, 0); /* README: none interlaced or progressive */
        CHECK_EQ_INT(gm_image_channels(im), 3);
        fprintf(stderr, "  %-28s %5d x %-5d %7.1f ms\n", table[i].file, table[i].width,
                table[i].height, 1e3 * s);
        gm_image_free(im);
    }
    /* every file in the folder is in the table */
    DIR *d = opendir(gmt_shared("images"));
    struct dirent *ent;
    while (d && (ent = readdir(d))) {
        if (ent->d_name[0] == '.')
            continue;
        int known = 0;
        for (size_t i = 0; i < N_TABLE; i++)
            known |= !strcmp(ent->d_name, table[i].file);
        CHECK_MSG(known, "images/%s is not in the table", ent->d_name);
    }
    if (d)
        closedir(d);
}

static void test_astronaut_pixel_checksum(void)
{
    double s;
    if (!gmt_shared("images/astronaut.png"))
        GMT_SKIP("astronaut.png is absent");
    gm_image *im = load("astronaut.png", &s);
    CHECK(im != NULL);
    if (!im)
        return;
    uint8_t digest[GM_SHA256_SIZE];
    char hex[2 * GM_SHA256_SIZE + 1];
    gm_sha256(gm_image_pixels(im), 512 * 512 * 3, digest);
    gm_sha256_hex(digest, hex);
    CHECK_STR_EQ(hex, "a8c429c18afa7b0fd5673e598d73a21225d94c864a71bbb3885126fdecb41071");
    gm_image_free(im);

    /* gray widened to RGB: same independent decoder */
    im = load("brick.png", &s);
    CHECK(im != NULL);
    if (!im)
        return;
    gm_sha256(gm_image_pixels(im), 512 * 512 * 3, digest);
    gm_sha256_hex(digest, hex);
    CHECK_STR_EQ(hex, "3501e216fb0968c378803347d3a13e3cc04021eaecc44b64c6528088c7ea0f64");
    gm_image_free(im);
}

static void test_jpeg_matches_its_lossless_copy(void)
{
    double s;
    if (!gmt_shared("images/land_shallow_topo_2048.jpg") ||
        !gmt_shared("images/land_shallow_topo_2048.png"))
        GMT_SKIP("Blue Marble images are absent");
    gm_image *jpg = load("land_shallow_topo_2048.jpg", &s);
    gm_image *png = load("land_shallow_topo_2048.png", &s);
    CHECK(jpg && png);
    if (jpg && png) {
        const uint8_t *a = gm_image_pixels(jpg), *b = gm_image_pixels(png);
        size_t n = 2048 * 1024 * 3, differ = 0;
        int worst = 0;
        for (size_t i = 0; i < n; i++) {
            int d = abs(a[i] - b[i]);
            differ += d != 0;
            worst = d > worst ? d : worst;
        }
        fprintf(stderr, "  jpeg vs png copy: %zu of %zu samples differ, max %d\n", differ, n,
                worst);
        /* a different IDCT or upsampler would leave ±1 noise nearly everywhere */
        CHECK_MSG(worst <= 2 && differ < n / 100, "%zu differ, max %d", differ, worst);
    }
    gm_image_free(jpg);
    gm_image_free(png);
}

GMT_MAIN(GMT_CASE(test_every_image_decodes_with_its_size), GMT_CASE(test_astronaut_pixel_checksum),
         GMT_CASE(test_jpeg_matches_its_lossless_copy))
