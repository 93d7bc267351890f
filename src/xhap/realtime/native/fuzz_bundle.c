/* xhap-fuzz: open a bundle's corrupted copies through xhap_open_memory, built with
 * AddressSanitizer and UBSan by the test suite (tests/test_libxhap.py).
 *
 *   xhap-fuzz BUNDLE [ROUNDS]
 *
 * Mutations: every truncation of the first 4 KiB and ROUNDS random ones; ROUNDS random bit
 * flips (the checksum must catch them); ROUNDS flips of header and table bytes with the checksum
 * recomputed (the parser's own checks must); huge or inconsistent shapes, offsets, sizes,
 * dimension counts, tensor counts and windows (checksum recomputed). A copy that opens is
 * stepped through 28 ticks with losses. Each refusal must come with a negative code and a
 * message. Prints one JSON line of counts; exit 1 on a refusal without a message (a crash or a
 * sanitizer report ends it earlier). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xhap_internal.h"

static unsigned long long rng = 88172645463325252ull;
static unsigned long long next(void) { /* xorshift64 */
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return rng;
}

static long opened, refused, bad;
static long by_code[8];

static void wr32(unsigned char *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> 8 * i);
}
static void wr64(unsigned char *p, uint64_t v) {
    for (int i = 0; i < 8; i++) p[i] = (unsigned char)(v >> 8 * i);
}
static void fix_crc(unsigned char *b, size_t n) {
    if (n >= 4) wr32(b + n - 4, xb_crc32(b, n - 4));
}

static void try_open(const unsigned char *b, size_t n) {
    xhap_error err = {0, ""};
    xhap_receiver *r = xhap_open_memory(b, n, &err);
    if (!r) {
        refused++;
        if (err.code >= 0 || !err.message[0]) {
            bad++;
            fprintf(stderr, "refused without a code or message (size %zu)\n", n);
        } else if (-err.code < 8) {
            by_code[-err.code]++;
        }
        return;
    }
    opened++;
    xhap_info_t info;
    xhap_info(r, &info);
    double f[3] = {0.1, -0.2, 0.3}, op[6] = {0.01, 0, 0, 0, 0, 0}, out[3];
    for (int t = 0; t < 28; t++) {
        xhap_step(r, t % 7 < 4 ? f : NULL, op, out);
        xhap_prepare_next(r);
    }
    xhap_close(r);
}

/* a copy of orig with the `width`-byte field at `at` set to v, the checksum recomputed, opened */
static void poke(unsigned char *b, const unsigned char *orig, size_t n, size_t at, uint64_t v,
                 int width) {
    memcpy(b, orig, n);
    if (width == 8)
        wr64(b + at, v);
    else
        wr32(b + at, (uint32_t)v);
    fix_crc(b, n);
    try_open(b, n);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: xhap-fuzz BUNDLE [ROUNDS]\n");
        return 2;
    }
    const long rounds = argc > 2 ? atol(argv[2]) : 300;
    FILE *fh = fopen(argv[1], "rb");
    if (!fh) {
        perror(argv[1]);
        return 2;
    }
    fseek(fh, 0, SEEK_END);
    const size_t n = (size_t)ftell(fh);
    fseek(fh, 0, SEEK_SET);
    unsigned char *orig = malloc(n), *b = malloc(n);
    if (!orig || !b || fread(orig, 1, n, fh) != n) return 2;
    fclose(fh);
    try_open(orig, n);
    if (opened != 1) {
        fprintf(stderr, "the original bundle does not open\n");
        return 2;
    }
    for (size_t k = 0; k < n && k < 4096; k++) try_open(orig, k); /* truncations */
    for (long i = 0; i < rounds; i++) try_open(orig, (size_t)(next() % n));
    for (long i = 0; i < rounds; i++) { /* bit flips anywhere */
        memcpy(b, orig, n);
        b[next() % n] ^= (unsigned char)(1u << next() % 8);
        try_open(b, n);
    }
    const uint32_t nt = (uint32_t)orig[60] | (uint32_t)orig[61] << 8 |
                        (uint32_t)orig[62] << 16 | (uint32_t)orig[63] << 24;
    const size_t meta = XB_HEADER + (size_t)nt * XB_ENTRY;
    for (long i = 0; i < rounds; i++) { /* header / table flips past the checksum */
        memcpy(b, orig, n);
        for (int j = 0; j < 1 + (int)(next() % 4); j++)
            b[8 + next() % (meta - 8)] ^= (unsigned char)(1u << next() % 8);
        fix_crc(b, n);
        try_open(b, n);
    }
    const uint64_t huge[] = {0xFFFFFFFFull, 0x80000000ull, 0x10000ull, 0, 1, 0xFFFFFFFFFFFFFFFFull,
                             (uint64_t)n, (uint64_t)n - 4, (uint64_t)n + 64};
    for (uint32_t e = 0; e < nt; e++) { /* shapes, offsets, sizes, ndim, dtype of each tensor */
        const size_t ent = XB_HEADER + (size_t)e * XB_ENTRY;
        for (size_t h = 0; h < sizeof huge / sizeof *huge; h++) {
            const int fields[] = {48, 52, 56, 60, 64, 68};
            for (size_t f = 0; f < sizeof fields / sizeof *fields; f++)
                poke(b, orig, n, ent + fields[f], huge[h], 4);
            poke(b, orig, n, ent + 72, huge[h], 8); /* offset */
            poke(b, orig, n, ent + 80, huge[h], 8); /* bytes */
        }
    }
    for (size_t h = 0; h < sizeof huge / sizeof *huge; h++) { /* header counts */
        const int fields[] = {12, 56, 60, 64, 68, 156, 160, 164, 168, 172};
        for (size_t f = 0; f < sizeof fields / sizeof *fields; f++)
            poke(b, orig, n, fields[f], huge[h], 4);
        poke(b, orig, n, 16, huge[h], 8); /* file size */
    }
    /* non-finite values in the weights (the checksum recomputed): every one refused */
    long nan_opened = 0;
    const char *isxhap = (const char *)orig + 24;
    const int norm_slots = !strcmp(isxhap, "xhap") ? 21 : 0; /* the normaliser xhap reads */
    for (uint32_t e = 0; e < nt + (uint32_t)norm_slots; e++) {
        size_t at;
        int item;
        if (e < nt) { /* the first element of each float tensor */
            const unsigned char *ent = orig + XB_HEADER + (size_t)e * XB_ENTRY;
            const uint32_t dtype = (uint32_t)ent[48];
            uint64_t off = 0;
            for (int k = 0; k < 8; k++) off |= (uint64_t)ent[72 + k] << 8 * k;
            const uint32_t count0 = (uint32_t)ent[56] | (uint32_t)ent[57] << 8;
            if (dtype > 1 || (ent[52] && !count0)) continue; /* uint8, or empty */
            at = (size_t)off, item = dtype ? 8 : 4;
        } else { /* each of the 21 normaliser floats */
            at = 72 + 4 * (size_t)(e - nt), item = 4;
        }
        for (int v = 0; v < 2; v++) {
            memcpy(b, orig, n);
            if (item == 8) {
                const double x = v ? (double)INFINITY : (double)NAN;
                memcpy(b + at, &x, 8);
            } else {
                const float x = v ? INFINITY : NAN;
                memcpy(b + at, &x, 4);
            }
            fix_crc(b, n);
            const long before = opened;
            try_open(b, n);
            nan_opened += opened > before;
        }
    }
    printf("{\"nonfinite_opened\":%ld,", nan_opened);
    printf("\"opened\":%ld,\"refused\":%ld,\"without_message\":%ld,\"format\":%ld,"
           "\"checksum\":%ld,\"unsupported\":%ld,\"nomem\":%ld}\n",
           opened, refused, bad, by_code[3], by_code[4], by_code[5], by_code[6]);
    free(orig), free(b);
    return bad || nan_opened ? 1 : 0;
}
