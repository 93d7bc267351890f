/* The models behind a receiver, opened from a bundle: the classical receivers (zoh, linear,
 * ridge, kalman) in the arithmetic of their Python definitions (float64 where those are, so
 * the estimates agree to the float32 rounding), and xhap through the kernel (xhap_kernel.c)
 * with the output parametrisations of xhap.estimators.base.Normalized (absolute, delta on the
 * last force, delta on a ridge base). Everything is allocated at open; nothing per call. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xhap_internal.h"

static int copy_f64(const xb_tensor *t, double **out) {
    *out = malloc((size_t)t->count * sizeof(double));
    if (!*out) return -1;
    memcpy(*out, t->data, (size_t)t->count * sizeof(double));
    return 0;
}

/* index of the first non-finite of n values, or -1 */
static long nonfinite_f64(const double *x, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return (long)i;
    return -1;
}
static long nonfinite_f32(const float *x, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return (long)i;
    return -1;
}

static int ridge_open(xm_ridge *r, const xb_bundle *b, const char *prefix, xhap_error *err) {
    const int n = 9 * b->window + 3;
    char name[64];
    const uint32_t vec[1] = {(uint32_t)n}, mat[2] = {(uint32_t)n, 3}, three[1] = {3};
    const char *keys[] = {"mean", "std", "W", "b"};
    const xb_tensor *t[4];
    for (int i = 0; i < 4; i++) {
        snprintf(name, sizeof name, "%s%s", prefix, keys[i]);
        t[i] = xb_get(b, name, XB_F64, i == 2 ? 2 : 1, i == 2 ? mat : i == 3 ? three : vec, err);
        if (!t[i]) return XHAP_E_FORMAT;
    }
    r->n = n;
    if (copy_f64(t[0], &r->mean) || copy_f64(t[1], &r->std) || copy_f64(t[2], &r->W) ||
        !(r->x = malloc((size_t)n * sizeof(double))))
        return xb_fail(err, XHAP_E_NOMEM, "out of memory opening the ridge receiver");
    memcpy(r->b, t[3]->data, sizeof r->b);
    for (int i = 0; i < n; i++)
        if (!(r->std[i] > 0) || !isfinite(r->std[i]))
            return xb_fail(err, XHAP_E_FORMAT, "%sstd[%d] is not positive and finite", prefix, i);
    const double *vals[3] = {r->mean, r->W, r->b};
    const size_t sizes[3] = {(size_t)n, 3 * (size_t)n, 3};
    for (int i = 0; i < 3; i++) {
        const long at = nonfinite_f64(vals[i], sizes[i]);
        if (at >= 0)
            return xb_fail(err, XHAP_E_FORMAT, "%s%s[%ld] is not finite", prefix,
                           (const char *[]){"mean", "W", "b"}[i], at);
    }
    return 0;
}

static void ridge_close(xm_ridge *r) {
    free(r->mean), free(r->std), free(r->W), free(r->x);
    memset(r, 0, sizeof *r);
}

/* features of xhap.estimators.classical.Ridge: f - f[L-1] (L x 3), f[L-1], op (L x 6; here its
 * first `rows` rows). The first `k1` features' terms, standardised and weighted, added to acc
 * [3] (double). */
static void ridge_terms(const xm_ridge *r, const float *f, const float *op, int rows, int L,
                        int k1, double *acc) {
    double *x = r->x;
    const double l0 = f[3 * (L - 1)], l1 = f[3 * (L - 1) + 1], l2 = f[3 * (L - 1) + 2];
    for (int t = 0; t < L; t++) {
        x[3 * t] = (double)f[3 * t] - l0;
        x[3 * t + 1] = (double)f[3 * t + 1] - l1;
        x[3 * t + 2] = (double)f[3 * t + 2] - l2;
    }
    x[3 * L] = l0, x[3 * L + 1] = l1, x[3 * L + 2] = l2;
    for (int i = 0; i < 6 * rows; i++) x[3 * L + 3 + i] = op[i];
    for (int j = 0; j < k1; j++) {
        const double z = (x[j] - r->mean[j]) / r->std[j], *w = r->W + 3 * (size_t)j;
        acc[0] += z * w[0], acc[1] += z * w[1], acc[2] += z * w[2];
    }
}

/* ridge: last + Z W + b */
static void ridge_predict(const xm_ridge *r, const float *f, const float *op, int L, float *out) {
    double acc[3] = {0, 0, 0};
    ridge_terms(r, f, op, L, L, r->n, acc);
    for (int c = 0; c < 3; c++) out[c] = (float)((double)f[3 * (L - 1) + c] + acc[c] + r->b[c]);
}

/* the kernel's parameters in the order xhapk_create reads them */
static const char *XHAP_TENSORS[] = {
    "core.gru_top.weight_ih_l0", "core.gru_top.weight_hh_l0", "core.gru_top.bias_ih_l0",
    "core.gru_top.bias_hh_l0",   "core.gru_op.weight_ih_l0",  "core.gru_op.weight_hh_l0",
    "core.gru_op.bias_ih_l0",    "core.gru_op.bias_hh_l0",    "core.w_q.weight",
    "core.w_q.bias",             "core.w_k.weight",           "core.w_k.bias",
    "core.w_v.weight",           "core.w_v.bias",             "core.w_o.weight",
    "core.w_o.bias",             "core.head.0.weight",        "core.head.0.bias",
    "core.head.2.weight",        "core.head.2.bias"};

/* the first x86 extension the kernel was compiled for that this CPU lacks, or NULL */
static const char *missing_isa(void) {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define XHAP_NEED(name)                                                                       \
    if (strstr(xhapk_isa, " " name " ") && !__builtin_cpu_supports(name)) return name;
    __builtin_cpu_init();
    XHAP_NEED("avx512f") XHAP_NEED("avx512bw") XHAP_NEED("avx512vl") XHAP_NEED("avx512dq")
    XHAP_NEED("avx2") XHAP_NEED("fma") XHAP_NEED("avx") XHAP_NEED("bmi2")
#undef XHAP_NEED
#endif
    return NULL;
}

static int xhap_open_kernel(xm_model *m, const xb_bundle *b, xhap_error *err) {
    const char *isa = missing_isa();
    if (isa)
        return xb_fail(err, XHAP_E_UNSUPPORTED,
                       "this libxhap's xhap kernel was built for a CPU with %s (-march of the "
                       "build machine) and this CPU lacks it: rebuild with -DXHAP_ARCH= (or "
                       "for this CPU)", isa);
    const int dt = b->config[0], dop = b->config[1], D = b->config[2], H = b->config[3],
              hid = b->config[4];
    if (dt != 3 || dop != 6 || D < 1 || D > 1024 || H < 1 || H > 64 || D % H || hid < 1 ||
        hid > 4096)
        return xb_fail(err, XHAP_E_UNSUPPORTED,
                       "xhap dimensions d_top %d, d_op %d, d_model %d, heads %d, hidden %d are "
                       "not supported (3, 6, d_model <= 1024 divisible by heads <= 64)",
                       dt, dop, D, H, hid);
    const uint32_t G = 3 * (uint32_t)D, d = (uint32_t)D;
    const uint32_t shapes[20][2] = {{G, 3}, {G, d}, {G, 0}, {G, 0}, {G, 6}, {G, d}, {G, 0},
                                    {G, 0}, {d, d}, {d, 0}, {d, d}, {d, 0}, {d, d}, {d, 0},
                                    {d, d}, {d, 0}, {(uint32_t)hid, 2 * d}, {(uint32_t)hid, 0},
                                    {3, (uint32_t)hid}, {3, 0}};
    size_t total = 18;
    const xb_tensor *t[20];
    for (int i = 0; i < 20; i++) {
        t[i] = xb_get(b, XHAP_TENSORS[i], XB_F32, shapes[i][1] ? 2 : 1, shapes[i], err);
        if (!t[i]) return XHAP_E_FORMAT;
        total += (size_t)t[i]->count;
    }
    float *flat = malloc(total * sizeof(float));
    if (!flat) return xb_fail(err, XHAP_E_NOMEM, "out of memory opening xhap");
    memcpy(flat, b->norm, 18 * sizeof(float));
    size_t at = 18;
    for (int i = 0; i < 20; i++) {
        memcpy(flat + at, t[i]->data, (size_t)t[i]->count * sizeof(float));
        at += (size_t)t[i]->count;
    }
    m->n_params = (int64_t)(total - 18);
    /* flat = normaliser [18] + weights; norm[18..20] is delta_std */
    const char *bad = NULL;
    if (nonfinite_f32(flat, total) >= 0 || nonfinite_f32(b->norm, 21) >= 0)
        bad = "xhap: a weight or normaliser value is not finite";
    for (int c = 0; c < 3 && !bad; c++) /* the stds divide */
        if (!(b->norm[3 + c] > 0)) bad = "xhap: a normaliser std is not positive";
    for (int c = 0; c < 6 && !bad; c++)
        if (!(b->norm[12 + c] > 0)) bad = "xhap: a normaliser std is not positive";
    for (int c = 0; c < 3 && !bad && b->output == 1; c++)
        if (!(b->norm[18 + c] > 0)) bad = "xhap: delta_std is not positive";
    if (bad) {
        free(flat);
        return xb_fail(err, XHAP_E_FORMAT, "%s", bad);
    }
    const int dims[6] = {dt, dop, D, H, hid, XB_MAX_WINDOW};
    m->kernel = xhapk_create(flat, dims);
    free(flat);
    if (!m->kernel) return xb_fail(err, XHAP_E_NOMEM, "out of memory creating the xhap kernel");
    m->delta = b->output == 1;
    if (m->delta) /* as xhap.realtime.native.NativeXHap: a = delta_std / force_std, b = -mean a */
        for (int c = 0; c < 3; c++) {
            m->da[c] = b->norm[18 + c] / b->norm[3 + c];
            m->db[c] = -b->norm[c] * m->da[c];
        }
    if (b->base == 2) {
        if (!m->delta) return xb_fail(err, XHAP_E_FORMAT, "a ridge base needs a delta output");
        m->ridge_base = 1;
        int rc = ridge_open(&m->ridge, b, "anchor.", err);
        if (rc) return rc;
        m->n_params += 3 * (int64_t)m->ridge.n + 3;
    }
    return 0;
}

/* the optional tensor "handover" (float64 [2]: n, m; n = -1 never): whole numbers in range */
static int handover_open(xm_model *m, const xb_bundle *b, xhap_error *err) {
    m->ho_n = -1, m->ho_m = 0;
    for (uint32_t i = 0; i < b->n_tensors; i++)
        if (!strcmp(b->tensors[i].name, "handover")) {
            const uint32_t shape[1] = {2};
            const xb_tensor *t = xb_get(b, "handover", XB_F64, 1, shape, err);
            if (!t) return XHAP_E_FORMAT;
            double v[2];
            memcpy(v, t->data, sizeof v);
            if (!(v[0] >= -1 && v[0] <= 1e9 && v[0] == floor(v[0]) && v[1] >= 0 &&
                  v[1] <= 1e9 && v[1] == floor(v[1])))
                return xb_fail(err, XHAP_E_FORMAT, "bundle hand-over (%g, %g) is not two whole "
                               "numbers n >= -1, m >= 0", v[0], v[1]);
            m->ho_n = (int)v[0], m->ho_m = (int)v[1];
        }
    return 0;
}

int xm_open(xm_model *m, const xb_bundle *b, xhap_error *err) {
    static const char *names[] = {"zoh", "linear", "ridge", "kalman", "xhap"};
    memset(m, 0, sizeof *m);
    m->kind = -1;
    for (int i = 0; i < 5; i++)
        if (!strcmp(b->model, names[i])) m->kind = i;
    if (m->kind < 0)
        return xb_fail(err, XHAP_E_UNSUPPORTED,
                       "model '%s' is not in libxhap (it runs zoh, linear, ridge, kalman and "
                       "xhap); run it from Python", b->model);
    m->window = b->window;
    strcpy(m->name, b->model);
    strcpy(m->dataset, b->dataset);
    strcpy(m->output, m->kind == XM_XHAP ? (b->output ? "delta" : "absolute") : "");
    strcpy(m->base, b->base == 2 ? "ridge" : b->base == 1 ? "zoh" : "none");
    int rc = 0;
    if (m->kind == XM_RIDGE) {
        rc = ridge_open(&m->ridge, b, "", err);
        m->n_params = 3 * (int64_t)m->ridge.n + 3;
    } else if (m->kind == XM_KALMAN) {
        const uint32_t shape[2] = {(uint32_t)b->window, 2};
        const xb_tensor *t = xb_get(b, "gains", XB_F64, 2, shape, err);
        rc = !t ? XHAP_E_FORMAT
                : copy_f64(t, &m->gains) ? xb_fail(err, XHAP_E_NOMEM, "out of memory") : 0;
        if (!rc && nonfinite_f64(m->gains, 2 * (size_t)b->window) >= 0)
            rc = xb_fail(err, XHAP_E_FORMAT, "kalman gains are not finite");
        m->n_params = 2;
    } else if (m->kind == XM_XHAP) {
        rc = xhap_open_kernel(m, b, err);
    }
    if (!rc) rc = handover_open(m, b, err);
    if (rc) xm_close(m);
    return rc;
}

void xm_handover(const xm_model *m, uint64_t k, const float *est, const float *hold,
                 float *out) {
    if (m->ho_n < 0 || k <= (uint64_t)m->ho_n) {
        if (out != est) memcpy(out, est, 3 * sizeof(float)); /* out may be est */
    } else if (m->ho_m == 0 || k - (uint64_t)m->ho_n >= (uint64_t)m->ho_m) {
        memmove(out, hold, 3 * sizeof(float));
    } else {
        const double w = (double)(k - (uint64_t)m->ho_n) / (double)m->ho_m;
        for (int c = 0; c < 3; c++) out[c] = (float)((1.0 - w) * (double)est[c] + w * hold[c]);
    }
}

void xm_close(xm_model *m) {
    ridge_close(&m->ridge);
    free(m->gains);
    if (m->kernel) xhapk_destroy(m->kernel);
    memset(m, 0, sizeof *m);
}

/* xhap's output as the estimate: absolute as is, delta as out * a + b + anchor (float32 in the
 * order NativeXHap._undelta runs it) */
static void undelta(const xm_model *m, float *out, const float *anchor) {
    if (!m->delta) return;
    for (int c = 0; c < 3; c++) {
        float y = out[c] * m->da[c];
        y = y + m->db[c];
        out[c] = y + anchor[c];
    }
}

void xm_predict(xm_model *m, const float *f, const float *op, float *out) {
    const int L = m->window;
    const float *last = f + 3 * (L - 1);
    switch (m->kind) {
    case XM_ZOH:
        memcpy(out, last, 3 * sizeof(float));
        break;
    case XM_LINEAR:
        for (int c = 0; c < 3; c++) out[c] = L < 2 ? last[c] : 2.0f * last[c] - last[c - 3];
        break;
    case XM_RIDGE:
        ridge_predict(&m->ridge, f, op, L, out);
        break;
    case XM_KALMAN:
        for (int c = 0; c < 3; c++) { /* predict_window of xhap.estimators.kalman */
            double x0 = 0, x1 = 0;
            for (int k = 0; k < L; k++) {
                if (k) x0 = x0 + x1;
                const double e = (double)f[3 * k + c] - x0;
                x0 = x0 + m->gains[2 * k] * e;
                x1 = x1 + m->gains[2 * k + 1] * e;
            }
            out[c] = (float)(x0 + x1);
        }
        break;
    default: { /* XM_XHAP */
        m->ticket++;
        xhapk_forward(m->kernel, f, op, L, out);
        float anchor[3];
        if (m->ridge_base)
            ridge_predict(&m->ridge, f, op, L, anchor);
        else
            memcpy(anchor, last, sizeof anchor);
        undelta(m, out, anchor);
    }
    }
}

int xm_prepare(xm_model *m, const float *f, const float *op_prefix) {
    if (m->kind != XM_XHAP) return XHAP_E_STATE;
    const int L = m->window;
    if (xhapk_prepare(m->kernel, f, op_prefix, L)) return XHAP_E_ARG;
    memcpy(m->last, f + 3 * (L - 1), sizeof m->last);
    if (m->ridge_base) { /* every ridge term but the newest operator state's */
        double acc[3] = {0, 0, 0};
        ridge_terms(&m->ridge, f, op_prefix, L - 1, L, m->ridge.n - 6, acc);
        for (int c = 0; c < 3; c++) m->rpart[c] = (double)m->last[c] + acc[c] + m->ridge.b[c];
    }
    return 0;
}

int xm_finish(xm_model *m, const float *op_last, float *out) {
    if (m->kind != XM_XHAP || xhapk_finish(m->kernel, op_last, out)) return XHAP_E_STATE;
    float anchor[3];
    memcpy(anchor, m->last, sizeof anchor);
    if (m->ridge_base) {
        const xm_ridge *r = &m->ridge;
        double acc[3] = {0, 0, 0};
        for (int j = r->n - 6; j < r->n; j++) {
            const double z = ((double)op_last[j - (r->n - 6)] - r->mean[j]) / r->std[j];
            const double *w = r->W + 3 * (size_t)j;
            acc[0] += z * w[0], acc[1] += z * w[1], acc[2] += z * w[2];
        }
        for (int c = 0; c < 3; c++) anchor[c] = (float)(m->rpart[c] + acc[c]);
    }
    undelta(m, out, anchor);
    return 0;
}
