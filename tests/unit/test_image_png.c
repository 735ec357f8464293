/*
 * PNG decoding and encoding: every colour type × bit depth × interlace against pixels known
 * in advance (the files are written here with libpng's write API), exact 16 → 8 rounding,
 * tRNS, limits and decompression bombs, truncation, CRC damage, allocation failures, and
 * the gm_image_write_png round trip.
 */
#include <png.h>

#include <geomask/hash.h>
#include <geomask/image.h>

#include "harness.h"

/* ---- writing test files ---- */

typedef struct mbuf {
    unsigned char *data;
    size_t size, cap;
} mbuf;

static void mbuf_put(mbuf *b, const void *p, size_t n)
{
    if (b->size + n > b->cap) {
        b->cap = (b->size + n) * 2 + 256;
        b->data = realloc(b->data, b->cap);
        if (!b->data)
            abort();
    }
    memcpy(b->data + b->size, p, n);
    b->size += n;
}

static void write_cb(png_structp png, png_bytep p, size_t n)
{
    mbuf_put(png_get_io_ptr(png), p, n);
}

static void flush_cb(png_structp png)
{
    (void)png;
}

typedef struct spec {
    int w, h, color_type, depth, interlace;
    int trns;         /* write a tRNS chunk */
    int n_palette;    /* palette entries */
    int n_trans;      /* palette alpha entries when trns */
    png_color_16 key; /* gray/RGB tRNS colour (source depth) */
    const char *ztxt; /* optional compressed text chunk */
} spec;

static int channels_of(int ct)
{
    switch (ct) {
    case PNG_COLOR_TYPE_GRAY:
    case PNG_COLOR_TYPE_PALETTE:
        return 1;
    case PNG_COLOR_TYPE_GRAY_ALPHA:
        return 2;
    case PNG_COLOR_TYPE_RGB:
        return 3;
    default:
        return 4;
    }
}

/* A deterministic sample in [0, 2^depth) (palette: an index below n_palette). */
static unsigned sample(const spec *s, int x, int y, int c)
{
    unsigned v;
    if (s->depth == 16)
        v = ((unsigned)x * 7919u + (unsigned)y * 104729u + (unsigned)c * 40503u +
             (unsigned)(x * y) * 31u) &
            0xFFFFu;
    else
        v = ((unsigned)(x * 7 + y * 13 + c * 5 + x * y)) % (1u << s->depth);
    if (s->color_type == PNG_COLOR_TYPE_PALETTE)
        v %= (unsigned)s->n_palette;
    return v;
}

static png_color palette_entry(int i)
{
    return (png_color){(png_byte)(i * 37 + 1), (png_byte)(255 - i * 11), (png_byte)(i * i)};
}

static png_byte palette_alpha(int i)
{
    return (png_byte)(i * 53 + 7);
}

static unsigned char *encode(const spec *s, size_t *size)
{
    mbuf b = {0};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png)))
        abort();
    png_set_write_fn(png, &b, write_cb, flush_cb);
    png_set_IHDR(png, info, (png_uint_32)s->w, (png_uint_32)s->h, s->depth, s->color_type,
                 s->interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (s->color_type == PNG_COLOR_TYPE_PALETTE) {
        png_color pal[256];
        for (int i = 0; i < s->n_palette; i++)
            pal[i] = palette_entry(i);
        png_set_PLTE(png, info, pal, s->n_palette);
    }
    if (s->trns) {
        png_byte alpha[256];
        for (int i = 0; i < 256; i++)
            alpha[i] = palette_alpha(i);
        png_color_16 key = s->key;
        png_set_tRNS(png, info, alpha, s->n_trans, &key);
    }
    if (s->ztxt) {
        png_text t = {.compression = PNG_TEXT_COMPRESSION_zTXt,
                      .key = "Comment",
                      .text = (char *)s->ztxt,
                      .text_length = strlen(s->ztxt)};
        png_set_text(png, info, &t, 1);
    }
    png_write_info(png, info);
    int ch = channels_of(s->color_type);
    size_t rowbytes = ((size_t)s->w * (size_t)ch * (size_t)s->depth + 7) / 8;
    png_bytep *rows = calloc((size_t)s->h, sizeof *rows);
    for (int y = 0; y < s->h; y++) {
        rows[y] = calloc(rowbytes, 1);
        for (int x = 0; x < s->w; x++)
            for (int c = 0; c < ch; c++) {
                unsigned v = sample(s, x, y, c);
                size_t bit = ((size_t)x * (size_t)ch + (size_t)c) * (size_t)s->depth;
                if (s->depth == 16) {
                    rows[y][bit / 8] = (png_byte)(v >> 8);
                    rows[y][bit / 8 + 1] = (png_byte)v;
                } else if (s->depth == 8) {
                    rows[y][bit / 8] = (png_byte)v;
                } else { /* MSB first */
                    rows[y][bit / 8] |= (png_byte)(v << (8 - s->depth - bit % 8));
                }
            }
    }
    png_write_image(png, rows);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    for (int y = 0; y < s->h; y++)
        free(rows[y]);
    free(rows);
    *size = b.size;
    return b.data;
}

static unsigned to8(unsigned v, int depth)
{
    if (depth == 16)
        return (v * 255u + 32767u) / 65535u;
    return v * 255u / ((1u << depth) - 1u);
}

/* What the decoder must produce for pixel (x, y). */
static int expected(const spec *s, int x, int y, unsigned char *px)
{
    int ct = s->color_type;
    unsigned v[4];
    for (int c = 0; c < channels_of(ct); c++)
        v[c] = sample(s, x, y, c);
    if (ct == PNG_COLOR_TYPE_PALETTE) {
        png_color e = palette_entry((int)v[0]);
        px[0] = e.red;
        px[1] = e.green;
        px[2] = e.blue;
        px[3] = (int)v[0] < s->n_trans ? palette_alpha((int)v[0]) : 255;
        return s->trns ? 4 : 3;
    }
    if (ct == PNG_COLOR_TYPE_GRAY || ct == PNG_COLOR_TYPE_GRAY_ALPHA) {
        px[0] = px[1] = px[2] = (unsigned char)to8(v[0], s->depth);
        if (ct == PNG_COLOR_TYPE_GRAY_ALPHA) {
            px[3] = (unsigned char)to8(v[1], s->depth);
            return 4;
        }
        px[3] = v[0] == s->key.gray ? 0 : 255;
        return s->trns ? 4 : 3;
    }
    for (int c = 0; c < 3; c++)
        px[c] = (unsigned char)to8(v[c], s->depth);
    if (ct == PNG_COLOR_TYPE_RGB_ALPHA) {
        px[3] = (unsigned char)to8(v[3], s->depth);
        return 4;
    }
    px[3] = v[0] == s->key.red && v[1] == s->key.green && v[2] == s->key.blue ? 0 : 255;
    return s->trns ? 4 : 3;
}

/* Decode s's file and compare every pixel and header fact; returns the failures. */
static int check_spec(const spec *s)
{
    size_t size;
    unsigned char *file = encode(s, &size);
    gm_image *im = NULL;
    gm_error e;
    gm_status st = gm_image_decode(file, size, NULL, &im, &e);
    int bad = 0;
    if (st != GM_OK) {
        fprintf(stderr, "ct %d depth %d interlace %d trns %d %dx%d: %s: %s\n", s->color_type,
                s->depth, s->interlace, s->trns, s->w, s->h, gm_status_name(st), e.msg);
        free(file);
        return 1;
    }
    unsigned char want[4];
    int ch = expected(s, 0, 0, want);
    const gm_image_info *info = gm_image_source_info(im);
    bad += gm_image_width(im) != s->w || gm_image_height(im) != s->h;
    bad += gm_image_channels(im) != ch || info->channels != ch;
    bad += info->format != GM_IMAGE_FORMAT_PNG || info->source_bit_depth != s->depth;
    bad += info->interlaced != s->interlace;
    bad += info->palette != (s->color_type == PNG_COLOR_TYPE_PALETTE);
    int src_ch = s->color_type == PNG_COLOR_TYPE_PALETTE ? 3 : channels_of(s->color_type);
    bad += info->source_channels != src_ch;
    const unsigned char *p = gm_image_pixels(im);
    for (int y = 0; y < s->h; y++)
        for (int x = 0; x < s->w; x++) {
            expected(s, x, y, want);
            if (memcmp(p + ((size_t)y * (size_t)s->w + (size_t)x) * (size_t)ch, want, (size_t)ch) !=
                0) {
                if (!bad)
                    fprintf(stderr, "ct %d depth %d interlace %d: pixel (%d, %d) differs\n",
                            s->color_type, s->depth, s->interlace, x, y);
                bad++;
            }
        }
    uint8_t digest[GM_SHA256_SIZE];
    gm_sha256(file, size, digest);
    bad += memcmp(digest, gm_image_digest(im), GM_SHA256_SIZE) != 0;

    gm_image_info probed;
    st = gm_image_probe(file, size, NULL, &probed, &e);
    bad += st != GM_OK || memcmp(&probed, info, sizeof probed) != 0;
    gm_image_free(im);
    free(file);
    return bad;
}

static const struct {
    int color_type, depth;
} combos[] = {
    {PNG_COLOR_TYPE_GRAY, 1},        {PNG_COLOR_TYPE_GRAY, 2},       {PNG_COLOR_TYPE_GRAY, 4},
    {PNG_COLOR_TYPE_GRAY, 8},        {PNG_COLOR_TYPE_GRAY, 16},      {PNG_COLOR_TYPE_GRAY_ALPHA, 8},
    {PNG_COLOR_TYPE_GRAY_ALPHA, 16}, {PNG_COLOR_TYPE_RGB, 8},        {PNG_COLOR_TYPE_RGB, 16},
    {PNG_COLOR_TYPE_RGB_ALPHA, 8},   {PNG_COLOR_TYPE_RGB_ALPHA, 16}, {PNG_COLOR_TYPE_PALETTE, 1},
    {PNG_COLOR_TYPE_PALETTE, 2},     {PNG_COLOR_TYPE_PALETTE, 4},    {PNG_COLOR_TYPE_PALETTE, 8},
};

static const int sizes[][2] = {{13, 11}, {1, 1}, {3, 2}, {9, 17}};

static void test_every_colour_type_depth_and_interlace(void)
{
    int cases = 0;
    for (size_t k = 0; k < sizeof combos / sizeof combos[0]; k++)
        for (int il = 0; il < 2; il++)
            for (size_t z = 0; z < sizeof sizes / sizeof sizes[0]; z++) {
                spec s = {.w = sizes[z][0],
                          .h = sizes[z][1],
                          .color_type = combos[k].color_type,
                          .depth = combos[k].depth,
                          .interlace = il};
                if (s.color_type == PNG_COLOR_TYPE_PALETTE)
                    s.n_palette = s.depth == 8 ? 200 : 1 << s.depth;
                CHECK_EQ_INT(check_spec(&s), 0);
                cases++;
            }
    CHECK_EQ_INT(cases, 15 * 2 * 4);
}

static void test_trns_gives_rgba(void)
{
    for (int il = 0; il < 2; il++) {
        /* palette with a shorter alpha table: the rest are opaque */
        for (int depth = 1; depth <= 8; depth *= 2) {
            spec s = {13, 11, PNG_COLOR_TYPE_PALETTE, depth, il, .trns = 1};
            s.n_palette = depth == 8 ? 200 : 1 << depth;
            s.n_trans = s.n_palette > 1 ? s.n_palette - 1 : 1;
            CHECK_EQ_INT(check_spec(&s), 0);
        }
        /* gray with a transparent key, at every depth */
        for (int depth = 1; depth <= 16; depth *= 2) {
            spec s = {13, 11, PNG_COLOR_TYPE_GRAY, depth, il, .trns = 1};
            s.key.gray = (png_uint_16)sample(&s, 1, 0, 0);
            CHECK_EQ_INT(check_spec(&s), 0);
        }
        for (int depth = 8; depth <= 16; depth *= 2) {
            spec s = {13, 11, PNG_COLOR_TYPE_RGB, depth, il, .trns = 1};
            s.key.red = (png_uint_16)sample(&s, 2, 3, 0);
            s.key.green = (png_uint_16)sample(&s, 2, 3, 1);
            s.key.blue = (png_uint_16)sample(&s, 2, 3, 2);
            CHECK_EQ_INT(check_spec(&s), 0);
        }
    }
}

static void test_16_bit_rounds_every_value(void)
{
    /* 256 × 256 gray, 16-bit: pixel (x, y) = y * 256 + x covers all 65536 values */
    mbuf b = {0};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png)))
        abort();
    png_set_write_fn(png, &b, write_cb, flush_cb);
    png_set_IHDR(png, info, 256, 256, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    png_byte row[512];
    for (int y = 0; y < 256; y++) {
        for (int x = 0; x < 256; x++) {
            row[2 * x] = (png_byte)y;
            row[2 * x + 1] = (png_byte)x;
        }
        png_write_row(png, row);
    }
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);

    gm_image *im = NULL;
    gm_error e;
    CHECK_OK(gm_image_decode(b.data, b.size, NULL, &im, &e), &e);
    if (im) {
        const unsigned char *p = gm_image_pixels(im);
        int wrong = 0;
        for (unsigned v = 0; v < 65536; v++) {
            unsigned want = (v * 255u + 32767u) / 65535u; /* round(v × 255 / 65535) */
            wrong += p[3 * v] != want || p[3 * v + 1] != want || p[3 * v + 2] != want;
        }
        CHECK_EQ_INT(wrong, 0);
    }
    gm_image_free(im);
    free(b.data);
}

/* ---- hand-made files: headers that lie ---- */

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = c & 1 ? (c >> 1) ^ 0xEDB88320u : c >> 1;
    }
    return c ^ 0xFFFFFFFFu;
}

static void put32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* Recompute the CRC of the chunk starting at `chunk` (its length field). */
static void fix_crc(unsigned char *chunk)
{
    uint32_t len =
        (uint32_t)chunk[0] << 24 | (uint32_t)chunk[1] << 16 | (uint32_t)chunk[2] << 8 | chunk[3];
    put32(chunk + 8 + len, crc32_of(chunk + 4, 4 + len));
}

/* Signature, IHDR (8-bit RGB, w × h), an IDAT holding an empty stored deflate block, IEND. */
static size_t lying_png(unsigned char *out, uint32_t w, uint32_t h)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char idat[] = {0x78, 0x01, 0x01, 0x00, 0x00, 0xFF,
                                         0xFF, 0x00, 0x00, 0x00, 0x01};
    size_t n = 0;
    memcpy(out, sig, 8);
    n = 8;
    put32(out + n, 13);
    memcpy(out + n + 4, "IHDR", 4);
    put32(out + n + 8, w);
    put32(out + n + 12, h);
    memcpy(out + n + 16, "\x08\x02\x00\x00\x00", 5);
    fix_crc(out + n);
    n += 25;
    put32(out + n, sizeof idat);
    memcpy(out + n + 4, "IDAT", 4);
    memcpy(out + n + 8, idat, sizeof idat);
    fix_crc(out + n);
    n += 12 + sizeof idat;
    put32(out + n, 0);
    memcpy(out + n + 4, "IEND", 4);
    fix_crc(out + n);
    return n + 12;
}

/* An allocator that records the largest request. */
static size_t largest_request;
static long requests;
static void *rec_malloc(size_t s)
{
    requests++;
    if (s > largest_request)
        largest_request = s;
    return malloc(s);
}
static void *rec_calloc(size_t c, size_t s)
{
    requests++;
    if (c * s > largest_request)
        largest_request = c * s;
    return calloc(c, s);
}
static void *rec_realloc(void *p, size_t s)
{
    requests++;
    if (s > largest_request)
        largest_request = s;
    return realloc(p, s);
}
static const gm_allocator recorder = {rec_malloc, rec_calloc, rec_realloc, free};

static void test_bomb_header_refused_before_allocating(void)
{
    unsigned char file[128];
    size_t n = lying_png(file, 100000, 100000);
    gm_image *im = NULL;
    gm_image_info info;
    gm_error e;
    largest_request = 0;
    requests = 0;
    gm_set_allocator(&recorder);
    gm_status st = gm_image_decode(file, n, NULL, &im, &e);
    gm_status pst = gm_image_probe(file, n, NULL, &info, &e);
    gm_set_allocator(NULL);
    CHECK_EQ_INT(st, GM_E_LIMIT);
    CHECK_EQ_INT(pst, GM_E_LIMIT);
    CHECK(im == NULL);
    CHECK_CONTAINS(e.msg, "100000 x 100000");
    CHECK_CONTAINS(e.msg, "10000 x 10000 limit");
    CHECK_EQ_INT(requests, 0); /* refused on the raw IHDR: libpng never started */

    /* Within the limits but a few bytes long: refused as truncated, pixels never allocated */
    n = lying_png(file, 10000, 10000);
    largest_request = 0;
    gm_set_allocator(&recorder);
    st = gm_image_decode(file, n, NULL, &im, &e);
    gm_set_allocator(NULL);
    CHECK_EQ_INT(st, GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "truncated PNG");
    CHECK_MSG(largest_request < (1u << 20), "largest allocation %zu bytes", largest_request);
}

static void test_maximally_compressed_image_is_not_refused(void)
{
    /* 3000 × 3000 black at zlib level 9 comes close to deflate's 1032:1: the truncation
     * bound must still let it through */
    mbuf b = {0};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png)))
        abort();
    png_set_write_fn(png, &b, write_cb, flush_cb);
    png_set_compression_level(png, 9);
    png_set_filter(png, 0, PNG_FILTER_NONE);
    png_set_IHDR(png, info, 3000, 3000, 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    png_byte *row = calloc(3000, 1);
    for (int y = 0; y < 3000; y++)
        png_write_row(png, row);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    free(row);
    CHECK_MSG(b.size * 1000 < 3000u * 3001u, "only %zu bytes", b.size); /* ratio over 1000 */
    gm_image *im = NULL;
    gm_error e;
    CHECK_OK(gm_image_decode(b.data, b.size, NULL, &im, &e), &e);
    gm_image_free(im);
    free(b.data);
}

static void test_compressed_text_bomb_is_not_inflated(void)
{
    /* 32 MB of text deflates to ~32 KB; libpng would inflate it while reading the header */
    size_t big = (size_t)32 << 20;
    char *text = malloc(big + 1);
    memset(text, 'a', big);
    text[big] = 0;
    spec s = {.w = 13, .h = 11, .color_type = PNG_COLOR_TYPE_RGB, .depth = 8};
    s.ztxt = text;
    size_t size;
    unsigned char *file = encode(&s, &size);
    free(text);
    CHECK(size < ((size_t)1 << 20));
    gm_image *im = NULL;
    gm_error e;
    largest_request = 0;
    gm_set_allocator(&recorder);
    gm_status st = gm_image_decode(file, size, NULL, &im, &e);
    gm_set_allocator(NULL);
    CHECK_OK(st, &e);
    CHECK_MSG(largest_request < (1u << 20), "largest allocation %zu bytes", largest_request);
    gm_image_free(im);
    free(file);
}

static void test_custom_limits(void)
{
    spec s = {.w = 13, .h = 11, .color_type = PNG_COLOR_TYPE_RGB, .depth = 8};
    size_t size;
    unsigned char *file = encode(&s, &size);
    gm_image *im = NULL;
    gm_error e;
    gm_image_limits l = {.max_width = 12};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "13 x 11 pixels, over the 12 x 10000 limit");
    l = (gm_image_limits){.max_height = 10};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    l = (gm_image_limits){.max_pixels = 142};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "143 pixels, over the limit of 142");
    l = (gm_image_limits){.max_bytes = size - 1};
    CHECK_EQ_INT(gm_image_decode(file, size, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "bytes, over the limit of");
    CHECK(im == NULL);
    /* exactly at every limit is allowed */
    l = (gm_image_limits){13, 11, 143, size};
    CHECK_OK(gm_image_decode(file, size, &l, &im, &e), &e);
    gm_image_free(im);

    /* the defaults: 10,000 on a side */
    unsigned char lie[128];
    size_t n = lying_png(lie, 10001, 1);
    CHECK_EQ_INT(gm_image_decode(lie, n, NULL, &im, &e), GM_E_LIMIT);
    n = lying_png(lie, 1, 10001);
    CHECK_EQ_INT(gm_image_decode(lie, n, NULL, &im, &e), GM_E_LIMIT);
    l = (gm_image_limits){.max_width = 20000, .max_height = 20000};
    n = lying_png(lie, 10001, 10001); /* sides allowed, 100,020,001 pixels are not */
    CHECK_EQ_INT(gm_image_decode(lie, n, &l, &im, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "over the limit of 100000000");
    free(file);
}

static void test_every_truncated_prefix_fails_cleanly(void)
{
    spec s = {9, 7, PNG_COLOR_TYPE_PALETTE, 4, 1, .trns = 1, .n_palette = 16, .n_trans = 5};
    size_t size;
    unsigned char *file = encode(&s, &size);
    int bad = 0;
    for (size_t n = 0; n < size; n++) {
        /* a copy of exactly n bytes, so ASan sees any read past the end */
        unsigned char *cut = malloc(n ? n : 1);
        memcpy(cut, file, n);
        gm_image *im = NULL;
        gm_error e;
        gm_status st = gm_image_decode(cut, n, NULL, &im, &e);
        if (st != GM_E_PARSE || im != NULL || !e.msg[0]) {
            fprintf(stderr, "prefix %zu of %zu: %s\n", n, size, gm_status_name(st));
            bad++;
        }
        gm_image_info info;
        st = gm_image_probe(cut, n, NULL, &info, &e);
        bad += st != GM_OK && st != GM_E_PARSE;
        free(cut);
        gm_image_free(im);
    }
    CHECK_EQ_INT(bad, 0);
    gm_image *im = NULL;
    gm_error e;
    CHECK_EQ_INT(gm_image_decode(file, size - 12, NULL, &im, &e), GM_E_PARSE); /* no IEND */
    CHECK_CONTAINS(e.msg, "truncated PNG");
    free(file);
}

/* Offset of the first chunk of this type, or 0. */
static size_t find_chunk(const unsigned char *p, size_t size, const char *type)
{
    for (size_t at = 8; at + 12 <= size;) {
        uint32_t len = (uint32_t)p[at] << 24 | (uint32_t)p[at + 1] << 16 |
                       (uint32_t)p[at + 2] << 8 | p[at + 3];
        if (!memcmp(p + at + 4, type, 4))
            return at;
        at += 12 + len;
    }
    return 0;
}

static void test_damage_is_an_error(void)
{
    spec s = {.w = 13, .h = 11, .color_type = PNG_COLOR_TYPE_RGB, .depth = 8};
    s.ztxt = "a comment";
    size_t size;
    unsigned char *file = encode(&s, &size);
    gm_image *im = NULL;
    gm_error e;
    size_t idat = find_chunk(file, size, "IDAT"), ztxt = find_chunk(file, size, "zTXt");
    CHECK(idat > 0 && ztxt > 0);

    uint32_t len = (uint32_t)file[idat + 2] << 8 | file[idat + 3];
    file[idat + 8 + len] ^= 0x01; /* the critical chunk's CRC itself */
    CHECK_EQ_INT(gm_image_decode(file, size, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "IDAT: CRC error");
    fix_crc(file + idat);
    CHECK_OK(gm_image_decode(file, size, NULL, &im, &e), &e);
    gm_image_free(im);
    im = NULL;

    file[idat + 10] ^= 0x20; /* CRC right, deflate stream damaged */
    fix_crc(file + idat);
    CHECK_EQ_INT(gm_image_decode(file, size, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "PNG: IDAT:");
    CHECK(im == NULL);
    file[idat + 10] ^= 0x20;
    fix_crc(file + idat);
    CHECK_OK(gm_image_decode(file, size, NULL, &im, &e), &e);
    gm_image_free(im);
    im = NULL;

    file[ztxt + 9] ^= 1; /* an ancillary chunk we skip: still checked */
    CHECK_EQ_INT(gm_image_decode(file, size, NULL, &im, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "CRC");
    free(file);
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
    spec s = {13, 11, PNG_COLOR_TYPE_PALETTE, 8, 1, .trns = 1, .n_palette = 200, .n_trans = 150};
    size_t size;
    unsigned char *file = encode(&s, &size);
    fault_file = file;
    fault_size = size;
    /* libpng's own structures, zlib's state, our image, rows: well over a few */
    CHECK(gmt_fault_loop(decode_body, NULL, GM_OK) >= 6);
    free(file);
}

/* ---- encoding ---- */

static int failing_write(void *user, const void *data, size_t size)
{
    size_t *budget = user;
    (void)data;
    if (size > *budget)
        return -1;
    *budget -= size;
    return 0;
}

static gm_image *test_image(int w, int h, int ch)
{
    unsigned char *px = malloc((size_t)(w * h * ch));
    for (int i = 0; i < w * h * ch; i++)
        px[i] = (unsigned char)(i * 31 + i / 7);
    gm_image *im = NULL;
    gm_image_create(w, h, ch, px, &im, NULL);
    free(px);
    return im;
}

static int mbuf_sink_write(void *user, const void *data, size_t size)
{
    mbuf_put(user, data, size);
    return 0;
}

static gm_status write_body(void *ctx)
{
    /* A sink outside the engine's allocator: a gm_membuf's own failures would be sink
     * failures (GM_E_CALLBACK), not the encoder's. */
    mbuf buf = {0};
    gm_sink sink = {mbuf_sink_write, &buf};
    gm_status st = gm_image_write_png(ctx, &sink, NULL);
    free(buf.data);
    return st;
}

static void test_write_round_trip(void)
{
    for (int ch = 3; ch <= 4; ch++) {
        gm_image *im = test_image(37, 23, ch);
        CHECK(im != NULL);
        gm_membuf buf = {0};
        gm_sink sink = gm_membuf_sink(&buf);
        gm_error e;
        CHECK_OK(gm_image_write_png(im, &sink, &e), &e);
        gm_image *back = NULL;
        CHECK_OK(gm_image_decode(buf.data, buf.size, NULL, &back, &e), &e);
        if (back) {
            CHECK_EQ_INT(gm_image_width(back), 37);
            CHECK_EQ_INT(gm_image_height(back), 23);
            CHECK_EQ_INT(gm_image_channels(back), ch);
            CHECK(!memcmp(gm_image_pixels(back), gm_image_pixels(im), (size_t)(37 * 23 * ch)));
            CHECK_EQ_INT(gm_image_source_info(back)->source_channels, ch);
            CHECK(!gm_image_source_info(back)->interlaced);
        }
        gm_image_free(back);

        /* a sink that fails part-way */
        size_t budget = buf.size / 2;
        gm_sink bad = {failing_write, &budget};
        CHECK_EQ_INT(gm_image_write_png(im, &bad, &e), GM_E_CALLBACK);
        CHECK_CONTAINS(e.msg, "sink");
        gm_membuf_free(&buf);

        CHECK(gmt_fault_loop(write_body, im, GM_OK) >= 3);
        gm_image_free(im);
    }
}

GMT_MAIN(GMT_CASE(test_every_colour_type_depth_and_interlace), GMT_CASE(test_trns_gives_rgba),
         GMT_CASE(test_16_bit_rounds_every_value),
         GMT_CASE(test_bomb_header_refused_before_allocating),
         GMT_CASE(test_maximally_compressed_image_is_not_refused),
         GMT_CASE(test_compressed_text_bomb_is_not_inflated), GMT_CASE(test_custom_limits),
         GMT_CASE(test_every_truncated_prefix_fails_cleanly), GMT_CASE(test_damage_is_an_error),
         GMT_CASE(test_allocation_failures), GMT_CASE(test_write_round_trip))
