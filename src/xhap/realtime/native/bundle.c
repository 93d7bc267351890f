/* The bundle reader: one little-endian file, everything checked before it is used.
 *
 *   0   8  magic "XHAPBNDL"          56  4  u32 window           72  84 f32 normaliser[21]
 *   8   4  u32 format version (1)    60  4  u32 tensors          156 32 i32 config[8]
 *   12  4  u32 header bytes (256)    64  4  u32 output           188 64 dataset fingerprint
 *   16  8  u64 file bytes            68  4  u32 base             252 4  reserved (0)
 *   24  32 model name
 *   256    tensor table, 96 bytes an entry: name[48], u32 dtype (0 f32, 1 f64, 2 u8),
 *          u32 ndim (<= 4), u32 shape[4], u64 offset, u64 bytes, 8 reserved
 *   ...    tensor data, each at a 64-byte aligned offset
 *   end-4  u32 CRC-32 (zlib's) of every byte before it
 * Strings are NUL-padded. Written by xhap.realtime.bundle (Python); docs/libxhap.md. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xhap_internal.h"

int xb_fail(xhap_error *err, int code, const char *fmt, ...) {
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
        err->code = code;
    }
    return code;
}

uint32_t xb_crc32(const unsigned char *p, size_t n) {
    static uint32_t table[256];
    static int ready = 0; /* benign race: every thread computes the same table */
    if (!ready) {
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t c = i;
            for (int k = 0; k < 8; k++) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        ready = 1;
    }
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) c = table[(c ^ p[i]) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}

static uint32_t rd32(const unsigned char *p) {
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static uint64_t rd64(const unsigned char *p) { return rd32(p) | (uint64_t)rd32(p + 4) << 32; }

/* a NUL-padded string field of n bytes (at most n - 1 characters) into out [n]; -1 if it is
 * not printable ASCII or not terminated */
static int rdstr(const unsigned char *p, size_t n, char *out) {
    size_t k = 0;
    while (k < n - 1 && p[k]) {
        if (p[k] < 32 || p[k] > 126) return -1;
        out[k] = (char)p[k];
        k++;
    }
    out[k] = 0;
    for (size_t j = k; j < n; j++)
        if (p[j]) return -1; /* garbage after the terminator */
    return 0;
}

static int little_endian_ieee(void) {
    const uint32_t one = 1;
    const float x = 1.0f;
    uint32_t bits;
    memcpy(&bits, &x, 4);
    return *(const unsigned char *)&one == 1 && bits == 0x3F800000u;
}

void xb_free(xb_bundle *b) {
    free(b->bytes);
    free(b->tensors);
    memset(b, 0, sizeof *b);
}

int xb_parse(xb_bundle *b, unsigned char *bytes, size_t size, xhap_error *err) {
    memset(b, 0, sizeof *b);
    b->bytes = bytes, b->size = size;
    int rc;
#define FAIL(code, ...)                          \
    do {                                         \
        rc = xb_fail(err, code, __VA_ARGS__);    \
        xb_free(b);                              \
        return rc;                               \
    } while (0)
    if (!little_endian_ieee())
        FAIL(XHAP_E_UNSUPPORTED, "this machine is not little-endian IEEE 754: bundles are");
    if (size < 8 || memcmp(bytes, XB_MAGIC, 8) != 0)
        FAIL(XHAP_E_FORMAT, "not an xhap bundle (no XHAPBNDL magic)");
    if (size < XB_HEADER + 4)
        FAIL(XHAP_E_FORMAT, "truncated bundle: %zu bytes, shorter than its header", size);
    b->version = rd32(bytes + 8);
    if (b->version != XHAP_BUNDLE_VERSION)
        FAIL(XHAP_E_UNSUPPORTED, "bundle format version %u; this library (%s) reads version %d",
             b->version, XHAP_VERSION, XHAP_BUNDLE_VERSION);
    if (rd32(bytes + 12) != XB_HEADER)
        FAIL(XHAP_E_FORMAT, "bundle header size %u, expected %d", rd32(bytes + 12), XB_HEADER);
    const uint64_t declared = rd64(bytes + 16);
    if (declared != size)
        FAIL(XHAP_E_FORMAT, "truncated or padded bundle: its header says %llu bytes, it has %zu",
             (unsigned long long)declared, size);
    const uint32_t crc = rd32(bytes + size - 4);
    if (xb_crc32(bytes, size - 4) != crc)
        FAIL(XHAP_E_CHECKSUM, "bundle checksum mismatch: the file is corrupt");
    if (rdstr(bytes + 24, 32, b->model) || !b->model[0])
        FAIL(XHAP_E_FORMAT, "bundle model name is not a printable string");
    if (rdstr(bytes + 188, 64, b->dataset))
        FAIL(XHAP_E_FORMAT, "bundle dataset fingerprint is not a printable string");
    const uint32_t window = rd32(bytes + 56);
    if (window < 1 || window > XB_MAX_WINDOW)
        FAIL(XHAP_E_FORMAT, "bundle window %u out of range 1..%d", window, XB_MAX_WINDOW);
    b->window = (int)window;
    b->output = (int)rd32(bytes + 64);
    b->base = (int)rd32(bytes + 68);
    if (b->output > 1 || b->base > 2)
        FAIL(XHAP_E_FORMAT, "bundle output/base codes %d/%d unknown", b->output, b->base);
    memcpy(b->norm, bytes + 72, sizeof b->norm);
    for (int i = 0; i < 8; i++) b->config[i] = (int)rd32(bytes + 156 + 4 * i);
    b->n_tensors = rd32(bytes + 60);
    if (b->n_tensors > XB_MAX_TENSORS)
        FAIL(XHAP_E_FORMAT, "bundle lists %u tensors (at most %d)", b->n_tensors, XB_MAX_TENSORS);
    const uint64_t table_end = XB_HEADER + (uint64_t)b->n_tensors * XB_ENTRY;
    if (table_end > size - 4)
        FAIL(XHAP_E_FORMAT, "bundle tensor table (%u entries) runs past the file", b->n_tensors);
    b->tensors = calloc(b->n_tensors ? b->n_tensors : 1, sizeof *b->tensors);
    if (!b->tensors) FAIL(XHAP_E_NOMEM, "out of memory reading the bundle");
    for (uint32_t i = 0; i < b->n_tensors; i++) {
        const unsigned char *e = bytes + XB_HEADER + (size_t)i * XB_ENTRY;
        xb_tensor *t = &b->tensors[i];
        if (rdstr(e, 48, t->name) || !t->name[0])
            FAIL(XHAP_E_FORMAT, "bundle tensor %u: name is not a printable string", i);
        t->dtype = (int)rd32(e + 48);
        t->ndim = (int)rd32(e + 52);
        if (t->dtype < 0 || t->dtype > 2 || t->ndim < 0 || t->ndim > 4)
            FAIL(XHAP_E_FORMAT, "bundle tensor '%s': dtype %d / ndim %d unknown", t->name,
                 t->dtype, t->ndim);
        uint64_t count = 1;
        const uint64_t limit = (uint64_t)size; /* no tensor holds more elements than bytes */
        for (int d = 0; d < 4; d++) {
            t->shape[d] = rd32(e + 56 + 4 * d);
            if (d < t->ndim) {
                if (t->shape[d] && count > limit / t->shape[d])
                    FAIL(XHAP_E_FORMAT, "bundle tensor '%s': shape too large for the file",
                         t->name);
                count *= t->shape[d];
            } else if (t->shape[d]) {
                FAIL(XHAP_E_FORMAT, "bundle tensor '%s': extent past its %d dimensions", t->name,
                     t->ndim);
            }
        }
        t->count = count;
        const uint64_t off = rd64(e + 72), nbytes = rd64(e + 80);
        const uint64_t item = t->dtype == XB_F64 ? 8 : t->dtype == XB_F32 ? 4 : 1;
        if (nbytes != count * item)
            FAIL(XHAP_E_FORMAT, "bundle tensor '%s': %llu bytes for %llu elements", t->name,
                 (unsigned long long)nbytes, (unsigned long long)count);
        if (off < table_end || off % 64 || off > size - 4 || nbytes > size - 4 - off)
            FAIL(XHAP_E_FORMAT, "bundle tensor '%s': data out of the file's bounds", t->name);
        t->data = bytes + off;
        for (uint32_t j = 0; j < i; j++)
            if (!strcmp(b->tensors[j].name, t->name))
                FAIL(XHAP_E_FORMAT, "bundle tensor '%s' listed twice", t->name);
    }
#undef FAIL
    return 0;
}

const xb_tensor *xb_get(const xb_bundle *b, const char *name, int dtype, int ndim,
                        const uint32_t *shape, xhap_error *err) {
    static const char *dtypes[] = {"float32", "float64", "uint8"};
    for (uint32_t i = 0; i < b->n_tensors; i++) {
        const xb_tensor *t = &b->tensors[i];
        if (strcmp(t->name, name)) continue;
        int ok = t->dtype == dtype && t->ndim == ndim;
        for (int d = 0; ok && d < ndim; d++) ok = !shape[d] || shape[d] == t->shape[d];
        if (ok) return t;
        char want[64] = "", got[64] = "";
        for (int d = 0; d < ndim; d++)
            snprintf(want + strlen(want), sizeof want - strlen(want), d ? ", %u" : "%u",
                     shape[d]);
        for (int d = 0; d < t->ndim; d++)
            snprintf(got + strlen(got), sizeof got - strlen(got), d ? ", %u" : "%u", t->shape[d]);
        xb_fail(err, XHAP_E_FORMAT, "bundle tensor '%s' is %s [%s], expected %s [%s]", name,
                dtypes[t->dtype], got, dtypes[dtype], want);
        return NULL;
    }
    xb_fail(err, XHAP_E_FORMAT, "bundle of model '%s' lacks tensor '%s'", b->model, name);
    return NULL;
}
