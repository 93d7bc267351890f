/* libxhap internals: the bundle reader (bundle.c) and the models (models.c) behind the public
 * receiver and decoder (libxhap.c). Not installed. */
#ifndef XHAP_INTERNAL_H
#define XHAP_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "include/xhap.h"
#include "xhap_kernel.h"

#define XB_MAGIC "XHAPBNDL"
#define XB_HEADER 256   /* bytes of the fixed header */
#define XB_ENTRY 96     /* bytes of one tensor-table entry */
#define XB_MAX_TENSORS 4096
#define XB_MAX_WINDOW 256

enum { XB_F32 = 0, XB_F64 = 1, XB_U8 = 2 };

typedef struct {
    char name[48];
    int dtype, ndim;
    uint32_t shape[4];
    uint64_t count;        /* product of the shape */
    const unsigned char *data;
} xb_tensor;

/* A parsed bundle: views into `bytes` (which it owns). */
typedef struct {
    unsigned char *bytes;
    size_t size;
    uint32_t version;
    char model[32];
    int window, output, base;  /* output 0 absolute 1 delta; base 0 none 1 zoh 2 ridge */
    float norm[21];            /* force_mean[3] force_std[3] op_mean[6] op_std[6] delta_std[3] */
    int config[8];             /* xhap: d_top, d_op, d_model, n_heads, d_hidden */
    char dataset[64];
    uint32_t n_tensors;
    xb_tensor *tensors;
} xb_bundle;

uint32_t xb_crc32(const unsigned char *p, size_t n);
/* Parse `size` bytes (taken over: freed by xb_free even on failure). 0 or an XHAP_E_*. */
int xb_parse(xb_bundle *b, unsigned char *bytes, size_t size, xhap_error *err);
void xb_free(xb_bundle *b);
/* The tensor `name` of this dtype and shape (ndim entries; 0 matches any extent), or NULL with
 * *err filled. */
const xb_tensor *xb_get(const xb_bundle *b, const char *name, int dtype, int ndim,
                        const uint32_t *shape, xhap_error *err);
int xb_fail(xhap_error *err, int code, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* ---- models: an estimate from a window ---------------------------------------------------- */

enum { XM_ZOH, XM_LINEAR, XM_RIDGE, XM_KALMAN, XM_XHAP };

typedef struct {
    double *mean, *std, *W, b[3]; /* n = 9L + 3 features, W [n][3] */
    int n;
    double *x;                     /* scratch [n] */
} xm_ridge;

typedef struct {
    int kind, window;
    int64_t n_params;
    char name[32], output[16], base[16], dataset[64];
    xm_ridge ridge;                /* XM_RIDGE, and xhap's ridge base */
    double *gains;                 /* XM_KALMAN: [L][2] */
    xhap_kernel *kernel;           /* XM_XHAP */
    int delta, ridge_base;         /* xhap: delta output; added to ridge (else to f[t-1]) */
    float da[3], db[3];            /* delta: out * da + db + anchor */
    uint64_t ticket;               /* bumped by every kernel call that replaces the prepared */
    float last[3];                 /* the prepared estimate's anchor (or ridge partial) */
    double rpart[3];
    int ho_n, ho_m;                /* the hand-over in a burst: after n losses (-1: never),
                                      blended over m (the bundle's "handover" tensor) */
} xm_model;

/* What is shown at the k-th loss of a run (k >= 1): the estimate `est` until loss n, then the
 * hold (the last force received), blended over m losses in float64 (xhap.handover).
 * Writes `out`; the estimate stays what the window keeps. */
void xm_handover(const xm_model *m, uint64_t k, const float *est, const float *hold, float *out);

int xm_open(xm_model *m, const xb_bundle *b, xhap_error *err);
void xm_close(xm_model *m);
/* force [L][3], op [L][6] -> out [3] (float32, as the Python receivers return) */
void xm_predict(xm_model *m, const float *force, const float *op, float *out);
/* xhap only: prepare from force [L][3] and the L-1 older operator states; finish from the
 * newest. */
int xm_prepare(xm_model *m, const float *force, const float *op_prefix);
int xm_finish(xm_model *m, const float *op_last, float *out);

#endif
