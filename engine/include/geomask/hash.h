/*
 * SHA-256 (FIPS 180-4), for content addressing: mesh and image digests, cache keys and
 * the service's blob store. Hand-written (about a hundred lines) rather than a dependency,
 * and checked against the NIST test vectors.
 */
#ifndef GM_HASH_H
#define GM_HASH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define GM_SHA256_SIZE 32

typedef struct gm_sha256_ctx {
    uint32_t state[8];
    uint64_t length; /* bytes hashed so far */
    uint8_t block[64];
    size_t used; /* bytes in block */
} gm_sha256_ctx;

void gm_sha256_init(gm_sha256_ctx *h);
void gm_sha256_update(gm_sha256_ctx *h, const void *data, size_t size);
void gm_sha256_final(gm_sha256_ctx *h, uint8_t digest[GM_SHA256_SIZE]);
/* One-shot. */
void gm_sha256(const void *data, size_t size, uint8_t digest[GM_SHA256_SIZE]);
/* 64 lowercase hex digits + NUL into hex[65]. */
void gm_sha256_hex(const uint8_t digest[GM_SHA256_SIZE], char hex[2 * GM_SHA256_SIZE + 1]);

#ifdef __cplusplus
}
#endif

#endif
