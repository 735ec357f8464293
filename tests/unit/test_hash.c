/* SHA-256 against the FIPS 180-4 / NIST example vectors and against split updates. */
#include <geomask/hash.h>

#include "harness.h"

static void hex_of(const void *data, size_t n, char out[65])
{
    uint8_t d[32];
    gm_sha256(data, n, d);
    gm_sha256_hex(d, out);
}

static void test_nist_vectors(void)
{
    char hex[65];
    hex_of("", 0, hex);
    CHECK_STR_EQ(hex, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    hex_of("abc", 3, hex);
    CHECK_STR_EQ(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    const char *m = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    hex_of(m, strlen(m), hex);
    CHECK_STR_EQ(hex, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    /* one million 'a' */
    static char a[1000000];
    memset(a, 'a', sizeof a);
    hex_of(a, sizeof a, hex);
    CHECK_STR_EQ(hex, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

static void test_split_updates_agree(void)
{
    unsigned char buf[1000];
    for (int i = 0; i < 1000; i++)
        buf[i] = (unsigned char)(i * 7 + 3);
    uint8_t whole[32], parts[32];
    gm_sha256(buf, sizeof buf, whole);
    for (size_t step = 1; step < 130; step += 13) {
        gm_sha256_ctx h;
        gm_sha256_init(&h);
        for (size_t off = 0; off < sizeof buf; off += step)
            gm_sha256_update(&h, buf + off, off + step > sizeof buf ? sizeof buf - off : step);
        gm_sha256_final(&h, parts);
        CHECK(memcmp(whole, parts, 32) == 0);
    }
}

GMT_MAIN(GMT_CASE(test_nist_vectors), GMT_CASE(test_split_updates_agree))
