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

static const uint32_t CRC_TABLE[256] = { /* zlib's CRC-32, polynomial 0xEDB88320 */
    0x00000000u, 0x77073096u, 0xEE0E612Cu, 0x990951BAu, 0x076DC419u, 0x706AF48Fu,
    0xE963A535u, 0x9E6495A3u, 0x0EDB8832u, 0x79DCB8A4u, 0xE0D5E91Eu, 0x97D2D988u,
    0x09B64C2Bu, 0x7EB17CBDu, 0xE7B82D07u, 0x90BF1D91u, 0x1DB71064u, 0x6AB020F2u,
    0xF3B97148u, 0x84BE41DEu, 0x1ADAD47Du, 0x6DDDE4EBu, 0xF4D4B551u, 0x83D385C7u,
    0x136C9856u, 0x646BA8C0u, 0xFD62F97Au, 0x8A65C9ECu, 0x14015C4Fu, 0x63066CD9u,
    0xFA0F3D63u, 0x8D080DF5u, 0x3B6E20C8u, 0x4C69105Eu, 0xD56041E4u, 0xA2677172u,
    0x3C03E4D1u, 0x4B04D447u, 0xD20D85FDu, 0xA50AB56Bu, 0x35B5A8FAu, 0x42B2986Cu,
    0xDBBBC9D6u, 0xACBCF940u, 0x32D86CE3u, 0x45DF5C75u, 0xDCD60DCFu, 0xABD13D59u,
    0x26D930ACu, 0x51DE003Au, 0xC8D75180u, 0xBFD06116u, 0x21B4F4B5u, 0x56B3C423u,
    0xCFBA9599u, 0xB8BDA50Fu, 0x2802B89Eu, 0x5F058808u, 0xC60CD9B2u, 0xB10BE924u,
    0x2F6F7C87u, 0x58684C11u, 0xC1611DABu, 0xB6662D3Du, 0x76DC4190u, 0x01DB7106u,
    0x98D220BCu, 0xEFD5102Au, 0x71B18589u, 0x06B6B51Fu, 0x9FBFE4A5u, 0xE8B8D433u,
    0x7807C9A2u, 0x0F00F934u, 0x9609A88Eu, 0xE10E9818u, 0x7F6A0DBBu, 0x086D3D2Du,
    0x91646C97u, 0xE6635C01u, 0x6B6B51F4u, 0x1C6C6162u, 0x856530D8u, 0xF262004Eu,
    0x6C0695EDu, 0x1B01A57Bu, 0x8208F4C1u, 0xF50FC457u, 0x65B0D9C6u, 0x12B7E950u,
    0x8BBEB8EAu, 0xFCB9887Cu, 0x62DD1DDFu, 0x15DA2D49u, 0x8CD37CF3u, 0xFBD44C65u,
    0x4DB26158u, 0x3AB551CEu, 0xA3BC0074u, 0xD4BB30E2u, 0x4ADFA541u, 0x3DD895D7u,
    0xA4D1C46Du, 0xD3D6F4FBu, 0x4369E96Au, 0x346ED9FCu, 0xAD678846u, 0xDA60B8D0u,
    0x44042D73u, 0x33031DE5u, 0xAA0A4C5Fu, 0xDD0D7CC9u, 0x5005713Cu, 0x270241AAu,
    0xBE0B1010u, 0xC90C2086u, 0x5768B525u, 0x206F85B3u, 0xB966D409u, 0xCE61E49Fu,
    0x5EDEF90Eu, 0x29D9C998u, 0xB0D09822u, 0xC7D7A8B4u, 0x59B33D17u, 0x2EB40D81u,
    0xB7BD5C3Bu, 0xC0BA6CADu, 0xEDB88320u, 0x9ABFB3B6u, 0x03B6E20Cu, 0x74B1D29Au,
    0xEAD54739u, 0x9DD277AFu, 0x04DB2615u, 0x73DC1683u, 0xE3630B12u, 0x94643B84u,
    0x0D6D6A3Eu, 0x7A6A5AA8u, 0xE40ECF0Bu, 0x9309FF9Du, 0x0A00AE27u, 0x7D079EB1u,
    0xF00F9344u, 0x8708A3D2u, 0x1E01F268u, 0x6906C2FEu, 0xF762575Du, 0x806567CBu,
    0x196C3671u, 0x6E6B06E7u, 0xFED41B76u, 0x89D32BE0u, 0x10DA7A5Au, 0x67DD4ACCu,
    0xF9B9DF6Fu, 0x8EBEEFF9u, 0x17B7BE43u, 0x60B08ED5u, 0xD6D6A3E8u, 0xA1D1937Eu,
    0x38D8C2C4u, 0x4FDFF252u, 0xD1BB67F1u, 0xA6BC5767u, 0x3FB506DDu, 0x48B2364Bu,
    0xD80D2BDAu, 0xAF0A1B4Cu, 0x36034AF6u, 0x41047A60u, 0xDF60EFC3u, 0xA867DF55u,
    0x316E8EEFu, 0x4669BE79u, 0xCB61B38Cu, 0xBC66831Au, 0x256FD2A0u, 0x5268E236u,
    0xCC0C7795u, 0xBB0B4703u, 0x220216B9u, 0x5505262Fu, 0xC5BA3BBEu, 0xB2BD0B28u,
    0x2BB45A92u, 0x5CB36A04u, 0xC2D7FFA7u, 0xB5D0CF31u, 0x2CD99E8Bu, 0x5BDEAE1Du,
    0x9B64C2B0u, 0xEC63F226u, 0x756AA39Cu, 0x026D930Au, 0x9C0906A9u, 0xEB0E363Fu,
    0x72076785u, 0x05005713u, 0x95BF4A82u, 0xE2B87A14u, 0x7BB12BAEu, 0x0CB61B38u,
    0x92D28E9Bu, 0xE5D5BE0Du, 0x7CDCEFB7u, 0x0BDBDF21u, 0x86D3D2D4u, 0xF1D4E242u,
    0x68DDB3F8u, 0x1FDA836Eu, 0x81BE16CDu, 0xF6B9265Bu, 0x6FB077E1u, 0x18B74777u,
    0x88085AE6u, 0xFF0F6A70u, 0x66063BCAu, 0x11010B5Cu, 0x8F659EFFu, 0xF862AE69u,
    0x616BFFD3u, 0x166CCF45u, 0xA00AE278u, 0xD70DD2EEu, 0x4E048354u, 0x3903B3C2u,
    0xA7672661u, 0xD06016F7u, 0x4969474Du, 0x3E6E77DBu, 0xAED16A4Au, 0xD9D65ADCu,
    0x40DF0B66u, 0x37D83BF0u, 0xA9BCAE53u, 0xDEBB9EC5u, 0x47B2CF7Fu, 0x30B5FFE9u,
    0xBDBDF21Cu, 0xCABAC28Au, 0x53B39330u, 0x24B4A3A6u, 0xBAD03605u, 0xCDD70693u,
    0x54DE5729u, 0x23D967BFu, 0xB3667A2Eu, 0xC4614AB8u, 0x5D681B02u, 0x2A6F2B94u,
    0xB40BBE37u, 0xC30C8EA1u, 0x5A05DF1Bu, 0x2D02EF8Du,
};

uint32_t xb_crc32(const unsigned char *p, size_t n) {
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) c = CRC_TABLE[(c ^ p[i]) & 0xFF] ^ (c >> 8);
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
    const uint32_t output = rd32(bytes + 64), base = rd32(bytes + 68);
    if (output > 1 || base > 2)
        FAIL(XHAP_E_FORMAT, "bundle output/base codes %u/%u unknown", output, base);
    b->output = (int)output, b->base = (int)base;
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
