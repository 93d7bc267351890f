/* xHAP forward pass for one window at a time, for the 1 kHz loop (batch 1, one thread).
 *
 * The same function as xhap.estimators.xhap_model.XHap wrapped in Normalized (physical units in
 * and out), restructured for latency:
 *   - the GRU recurrent weights are repacked j-major in blocks of 128 outputs, so the 384 x 128
 *     matrix-vector product of each step is 128 broadcast-FMAs into 8 register accumulators
 *     per block, streaming the weights once (AVX-512 path) or a plain loop gcc vectorises;
 *   - the input projections W_ih x_t + b_ih of all L steps are computed up front;
 *   - the first step skips W_hh h (h0 = 0); the steps walk the weights forwards and backwards
 *     in turn, so each starts on the lines still in L1 from the one before (~7 % faster);
 *   - the single-query attention is folded per head: with u_i = W_K,i^T q_i the scores are
 *     S_op u_i (the bias term b_K,i . q_i is the same for every key and cancels in the softmax),
 *     and since the weights sum to one, a_i = W_V,i (sum_l alpha_il s_l) + b_V,i.
 * Parameter order (one float32 array; see __init__.py beside this file): force_mean, force_std, op_mean, op_std,
 * gru_top {w_ih, w_hh, b_ih, b_hh}, gru_op {...}, w_q {W, b}, w_k, w_v, w_o, head.0 {W, b},
 * head.2 {W, b}; matrices row-major [out][in] as torch stores them.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include "xhap_kernel.h"
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
#include <immintrin.h>
#endif

#define BLK 128 /* outputs per recurrent block: 8 AVX-512 registers */

/* The x86 extensions this file was compiled for, as data (libxhap reads it before it runs any
 * of the kernel's code and refuses a CPU that lacks one: a clear error at open instead of an
 * illegal instruction in the servo thread). */
const char xhapk_isa[] = " "
#ifdef __AVX512F__
                         "avx512f "
#endif
#ifdef __AVX512BW__
                         "avx512bw "
#endif
#ifdef __AVX512VL__
                         "avx512vl "
#endif
#ifdef __AVX512DQ__
                         "avx512dq "
#endif
#ifdef __AVX2__
                         "avx2 "
#endif
#ifdef __FMA__
                         "fma "
#endif
#ifdef __AVX__
                         "avx "
#endif
#ifdef __BMI2__
                         "bmi2 "
#endif
    ;

typedef struct {
    int din, D, nblk;     /* input size, hidden size, ceil(3D / BLK) */
    float *w_ih;          /* [din][3D] (transposed) */
    float *b_ih, *b_hh;   /* [3D] */
    float *wb;            /* [nblk][D][BLK], zero padded: wb[c][j][k] = w_hh[c*BLK + k][j] */
    float *bh_pad;        /* b_hh zero padded to [nblk*BLK] */
} Gru;

struct xhap_kernel {
    int dt, dop, D, H, hid, Lmax;
    float fm[8], fs[8], om[16], os[16];
    Gru top, op;
    float *wq, *bq, *wk, *wv, *bv, *wo, *bo, *w1, *b1, *w2, *b2;
    /* scratch */
    float *gi_top, *gi_op, *gh, *xbuf, *heads, *a, *z, *hidden, *sb1;
    /* prepared state (xhapk_prepare -> xhapk_finish) */
    int prepared, L;
    float *r_top, *q, *u, *s_op, *sbar; /* [D], [D], [H][D], [Lmax][D], [H][D] */
    float smax[64], ssum[64];           /* per head: running max score, sum of exp */
};
typedef struct xhap_kernel Model;

/* A 64-byte aligned copy of the next n floats of *p (advancing it), or zeros if *p is NULL. */
static float *alloc64(size_t bytes) { /* C99 + POSIX: posix_memalign, freed by free() */
    void *p = NULL;
    return posix_memalign(&p, 64, bytes ? bytes : 64) ? NULL : (float *)p;
}

static float *take(const float **p, size_t n) {
    size_t bytes = ((n * sizeof(float) + 63) / 64) * 64;
    float *out = alloc64(bytes);
    if (!out) return NULL;
    memset(out, 0, bytes);
    if (*p) {
        memcpy(out, *p, n * sizeof(float));
        *p += n;
    }
    return out;
}

static int gru_init(Gru *g, const float **p, int din, int D) {
    g->din = din;
    g->D = D;
    g->nblk = (3 * D + BLK - 1) / BLK;
    /* w_ih transposed to [din][3D]: the input projection then vectorises over outputs */
    const float *none = NULL, *w_ih = *p;
    g->w_ih = take(&none, (size_t)3 * D * din);
    if (g->w_ih)
        for (int r = 0; r < 3 * D; r++)
            for (int c = 0; c < din; c++) g->w_ih[(size_t)c * 3 * D + r] = w_ih[r * din + c];
    *p += (size_t)3 * D * din;
    const float *w_hh = *p;
    *p += (size_t)3 * D * D;
    g->b_ih = take(p, 3 * D);
    g->b_hh = take(p, 3 * D);
    size_t n = (size_t)g->nblk * D * BLK;
    g->wb = alloc64(n * sizeof(float));
    g->bh_pad = take(&none, (size_t)g->nblk * BLK);
    if (!g->w_ih || !g->b_ih || !g->b_hh || !g->wb || !g->bh_pad) return -1;
    memcpy(g->bh_pad, g->b_hh, 3 * D * sizeof(float));
    memset(g->wb, 0, n * sizeof(float));
    for (int r = 0; r < 3 * D; r++)
        for (int j = 0; j < D; j++)
            g->wb[((size_t)(r / BLK) * D + j) * BLK + r % BLK] = w_hh[(size_t)r * D + j];
    return 0;
}

static void gru_free(Gru *g) {
    free(g->w_ih);
    free(g->b_ih);
    free(g->b_hh);
    free(g->wb);
    free(g->bh_pad);
}

/* ---- elementwise nonlinearities --------------------------------------------------------- */

#ifdef __AVX512F__
/* exp(x): x = n ln2 + r, |r| <= ln2/2, degree-6 polynomial, 2^n by scalef (rel. err ~2e-7). */
static inline __m512 exp512(__m512 x) {
    x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-87.0f)), _mm512_set1_ps(87.0f));
    __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                    _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693145751953125f), x);
    r = _mm512_fnmadd_ps(n, _mm512_set1_ps(1.428606765330187045e-06f), r);
    __m512 y = _mm512_set1_ps(1.0f / 720.0f);
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(1.0f / 120.0f));
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(1.0f / 24.0f));
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(1.0f / 6.0f));
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(0.5f));
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(1.0f));
    y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(1.0f));
    return _mm512_scalef_ps(y, n);
}
/* 1/d by the 14-bit estimate and one Newton step (a zmm division costs ~16 cycles) */
static inline __m512 recip512(__m512 d) {
    __m512 y = _mm512_rcp14_ps(d);
    return _mm512_mul_ps(y, _mm512_fnmadd_ps(d, y, _mm512_set1_ps(2.0f)));
}
static inline __m512 sigmoid512(__m512 x) {
    __m512 one = _mm512_set1_ps(1.0f);
    return recip512(_mm512_add_ps(one, exp512(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}
static inline __m512 tanh512(__m512 x) { /* tanh x = 2 sigmoid(2x) - 1 */
    __m512 s = sigmoid512(_mm512_add_ps(x, x));
    return _mm512_sub_ps(_mm512_add_ps(s, s), _mm512_set1_ps(1.0f));
}
#endif

#if !defined(__AVX512F__) && defined(__AVX2__) && defined(__FMA__)
#define XHAP_AVX2 1
/* The AVX-512 path's exp, sigmoid and tanh on 8 lanes (2^n built in the exponent bits: the
 * clamp keeps n in [-126, 126]). */
static inline __m256 exp256(__m256 x) {
    x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.0f)), _mm256_set1_ps(87.0f));
    __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                               _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693145751953125f), x);
    r = _mm256_fnmadd_ps(n, _mm256_set1_ps(1.428606765330187045e-06f), r);
    __m256 y = _mm256_set1_ps(1.0f / 720.0f);
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.0f / 120.0f));
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.0f / 24.0f));
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.0f / 6.0f));
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(0.5f));
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.0f));
    y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.0f));
    __m256i e = _mm256_slli_epi32(
        _mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_mul_ps(y, _mm256_castsi256_ps(e));
}
static inline __m256 recip256(__m256 d) { /* the 12-bit estimate and one Newton step */
    __m256 y = _mm256_rcp_ps(d);
    return _mm256_mul_ps(y, _mm256_fnmadd_ps(d, y, _mm256_set1_ps(2.0f)));
}
static inline __m256 sigmoid256(__m256 x) {
    __m256 one = _mm256_set1_ps(1.0f);
    return recip256(_mm256_add_ps(one, exp256(_mm256_sub_ps(_mm256_setzero_ps(), x))));
}
static inline __m256 tanh256(__m256 x) {
    __m256 s = sigmoid256(_mm256_add_ps(x, x));
    return _mm256_sub_ps(_mm256_add_ps(s, s), _mm256_set1_ps(1.0f));
}
#endif

static inline float sigmoidf(float x) { return 1.0f / (1.0f + expf(-x)); }

/* ---- one GRU step: h <- GRU(gi, h), gi = W_ih x_t + b_ih ----------------------------------- */

static void recurrent(const Gru *g, const float *h, float *gh, int rev) {
    /* gh[0 : nblk*BLK] = W_hh h + b_hh (zeros in the padding past 3D). rev: walk the weights
     * backwards. Alternating the direction from step to step starts each step on the lines the
     * previous one read last, which are still in L1: fewer bytes from L2. */
    const int D = g->D;
    const ptrdiff_t dw = rev ? -BLK : BLK;
    const int dj = rev ? -1 : 1;
    for (int cc = 0; cc < g->nblk; cc++) {
        const int c = rev ? g->nblk - 1 - cc : cc;
        const float *w = g->wb + ((size_t)c * D + (rev ? D - 1 : 0)) * BLK;
        float *y = gh + c * BLK;
#ifdef __AVX512F__
        const float *b = g->bh_pad + c * BLK;
        __m512 a0 = _mm512_load_ps(b), a1 = _mm512_load_ps(b + 16), a2 = _mm512_load_ps(b + 32),
               a3 = _mm512_load_ps(b + 48), a4 = _mm512_load_ps(b + 64),
               a5 = _mm512_load_ps(b + 80), a6 = _mm512_load_ps(b + 96),
               a7 = _mm512_load_ps(b + 112);
        for (int k = 0, j = rev ? D - 1 : 0; k < D; k++, j += dj, w += dw) {
            __m512 hj = _mm512_set1_ps(h[j]);
            a0 = _mm512_fmadd_ps(_mm512_load_ps(w + 0), hj, a0);
            a1 = _mm512_fmadd_ps(_mm512_load_ps(w + 16), hj, a1);
            a2 = _mm512_fmadd_ps(_mm512_load_ps(w + 32), hj, a2);
            a3 = _mm512_fmadd_ps(_mm512_load_ps(w + 48), hj, a3);
            a4 = _mm512_fmadd_ps(_mm512_load_ps(w + 64), hj, a4);
            a5 = _mm512_fmadd_ps(_mm512_load_ps(w + 80), hj, a5);
            a6 = _mm512_fmadd_ps(_mm512_load_ps(w + 96), hj, a6);
            a7 = _mm512_fmadd_ps(_mm512_load_ps(w + 112), hj, a7);
        }
        _mm512_storeu_ps(y + 0, a0);
        _mm512_storeu_ps(y + 16, a1);
        _mm512_storeu_ps(y + 32, a2);
        _mm512_storeu_ps(y + 48, a3);
        _mm512_storeu_ps(y + 64, a4);
        _mm512_storeu_ps(y + 80, a5);
        _mm512_storeu_ps(y + 96, a6);
        _mm512_storeu_ps(y + 112, a7);
#elif defined(XHAP_AVX2)
        /* 16 ymm registers: the block's 128 outputs in two passes of 64 (8 accumulators),
         * each pass reading its half of every weight row once */
        const float *b = g->bh_pad + c * BLK;
        for (int half = 0; half < BLK; half += 64) {
            const float *ww = w + half;
            __m256 a0 = _mm256_loadu_ps(b + half), a1 = _mm256_loadu_ps(b + half + 8),
                   a2 = _mm256_loadu_ps(b + half + 16), a3 = _mm256_loadu_ps(b + half + 24),
                   a4 = _mm256_loadu_ps(b + half + 32), a5 = _mm256_loadu_ps(b + half + 40),
                   a6 = _mm256_loadu_ps(b + half + 48), a7 = _mm256_loadu_ps(b + half + 56);
            for (int k = 0, j = rev ? D - 1 : 0; k < D; k++, j += dj, ww += dw) {
                __m256 hj = _mm256_broadcast_ss(h + j);
                a0 = _mm256_fmadd_ps(_mm256_load_ps(ww + 0), hj, a0);
                a1 = _mm256_fmadd_ps(_mm256_load_ps(ww + 8), hj, a1);
                a2 = _mm256_fmadd_ps(_mm256_load_ps(ww + 16), hj, a2);
                a3 = _mm256_fmadd_ps(_mm256_load_ps(ww + 24), hj, a3);
                a4 = _mm256_fmadd_ps(_mm256_load_ps(ww + 32), hj, a4);
                a5 = _mm256_fmadd_ps(_mm256_load_ps(ww + 40), hj, a5);
                a6 = _mm256_fmadd_ps(_mm256_load_ps(ww + 48), hj, a6);
                a7 = _mm256_fmadd_ps(_mm256_load_ps(ww + 56), hj, a7);
            }
            float *yy = y + half;
            _mm256_storeu_ps(yy + 0, a0);
            _mm256_storeu_ps(yy + 8, a1);
            _mm256_storeu_ps(yy + 16, a2);
            _mm256_storeu_ps(yy + 24, a3);
            _mm256_storeu_ps(yy + 32, a4);
            _mm256_storeu_ps(yy + 40, a5);
            _mm256_storeu_ps(yy + 48, a6);
            _mm256_storeu_ps(yy + 56, a7);
        }
#else
        float acc[BLK];
        memcpy(acc, g->bh_pad + c * BLK, sizeof acc);
        for (int k = 0, j = rev ? D - 1 : 0; k < D; k++, j += dj, w += dw) {
            const float hj = h[j];
            for (int k = 0; k < BLK; k++) acc[k] += w[k] * hj;
        }
        memcpy(y, acc, sizeof acc);
#endif
    }
}

static void gates(int D, const float *gi, const float *gh, float *h) {
    /* r = s(gi_r + gh_r), z = s(gi_z + gh_z), n = tanh(gi_n + r gh_n), h = (1 - z) n + z h */
    int k = 0;
#ifdef __AVX512F__
    for (; k + 16 <= D; k += 16) {
        __m512 r = sigmoid512(_mm512_add_ps(_mm512_loadu_ps(gi + k), _mm512_loadu_ps(gh + k)));
        __m512 z = sigmoid512(
            _mm512_add_ps(_mm512_loadu_ps(gi + D + k), _mm512_loadu_ps(gh + D + k)));
        __m512 n = tanh512(_mm512_fmadd_ps(r, _mm512_loadu_ps(gh + 2 * D + k),
                                           _mm512_loadu_ps(gi + 2 * D + k)));
        __m512 hp = _mm512_loadu_ps(h + k);
        _mm512_storeu_ps(h + k, _mm512_fmadd_ps(z, _mm512_sub_ps(hp, n), n));
    }
#elif defined(XHAP_AVX2)
    for (; k + 8 <= D; k += 8) {
        __m256 r = sigmoid256(_mm256_add_ps(_mm256_loadu_ps(gi + k), _mm256_loadu_ps(gh + k)));
        __m256 z = sigmoid256(
            _mm256_add_ps(_mm256_loadu_ps(gi + D + k), _mm256_loadu_ps(gh + D + k)));
        __m256 n = tanh256(_mm256_fmadd_ps(r, _mm256_loadu_ps(gh + 2 * D + k),
                                           _mm256_loadu_ps(gi + 2 * D + k)));
        __m256 hp = _mm256_loadu_ps(h + k);
        _mm256_storeu_ps(h + k, _mm256_fmadd_ps(z, _mm256_sub_ps(hp, n), n));
    }
#endif
    for (; k < D; k++) {
        float r = sigmoidf(gi[k] + gh[k]);
        float z = sigmoidf(gi[D + k] + gh[D + k]);
        float n = tanhf(gi[2 * D + k] + r * gh[2 * D + k]);
        h[k] = n + z * (h[k] - n);
    }
}

/* gi [n][3D] = W_ih x_t + b_ih for the n rows of x [n][din] */
static void gru_inputs(const Gru *g, const float *x, int n, float *gi) {
    const int D = g->D, din = g->din;
    for (int t = 0; t < n; t++) {
        float *y = gi + t * 3 * D;
        memcpy(y, g->b_ih, 3 * D * sizeof(float));
        for (int c = 0; c < din; c++) {
            const float xc = x[t * din + c], *w = g->w_ih + (size_t)c * 3 * D;
            for (int r = 0; r < 3 * D; r++) y[r] += w[r] * xc;
        }
    }
}

/* One step: h_out <- GRU(gi, h_in); h_in NULL means h0 = 0 (W_hh h is then skipped).
 * h_out may equal h_in. gh: scratch [nblk*BLK]. */
static void gru_step(const Gru *g, const float *gi, const float *h_in, float *h_out, float *gh,
                     int t) {
    const int D = g->D;
    if (h_in) {
        recurrent(g, h_in, gh, t & 1);
        if (h_out != h_in) memcpy(h_out, h_in, D * sizeof(float));
    } else {
        memcpy(gh, g->b_hh, 3 * D * sizeof(float));
        memset(h_out, 0, D * sizeof(float));
    }
    gates(D, gi, gh, h_out);
}

/* y [n_out] = W [n_out][n_in] x + b */
static void linear(const float *W, const float *b, const float *x, int n_out, int n_in,
                   float *y) {
    for (int r = 0; r < n_out; r++) {
        float acc = 0.0f;
        const float *w = W + (size_t)r * n_in;
        for (int c = 0; c < n_in; c++) acc += w[c] * x[c];
        y[r] = acc + (b ? b[r] : 0.0f);
    }
}

/* ---- public API -------------------------------------------------------------------------- */

void xhapk_destroy(Model *m) {
    if (!m) return;
    gru_free(&m->top);
    gru_free(&m->op);
    float *bufs[] = {m->wq, m->bq, m->wk, m->wv, m->bv, m->wo, m->bo, m->w1, m->b1, m->w2,
                     m->b2, m->gi_top, m->gi_op, m->gh, m->xbuf, m->heads, m->a, m->z,
                     m->hidden, m->sb1, m->r_top, m->q, m->u, m->s_op, m->sbar};
    for (size_t i = 0; i < sizeof bufs / sizeof *bufs; i++) free(bufs[i]);
    free(m);
}

/* dims: d_top, d_op, d_model, n_heads, d_hidden, L_max (<= 256). Returns NULL on bad dims or no memory. */
Model *xhapk_create(const float *params, const int *dims) {
    int dt = dims[0], dop = dims[1], D = dims[2], H = dims[3], hid = dims[4], Lmax = dims[5];
    if (dt < 1 || dt > 8 || dop < 1 || dop > 16 || D < 1 || H < 1 || H > 64 || D % H || hid < 1 ||
        Lmax < 1 || Lmax > 256) /* 256: the softmax's stack buffer */
        return NULL;
    Model *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->dt = dt, m->dop = dop, m->D = D, m->H = H, m->hid = hid, m->Lmax = Lmax;
    const float *p = params;
    memcpy(m->fm, p, dt * sizeof(float)), p += dt;
    memcpy(m->fs, p, dt * sizeof(float)), p += dt;
    memcpy(m->om, p, dop * sizeof(float)), p += dop;
    memcpy(m->os, p, dop * sizeof(float)), p += dop;
    int bad = gru_init(&m->top, &p, dt, D) | gru_init(&m->op, &p, dop, D);
    m->wq = take(&p, (size_t)D * D), m->bq = take(&p, D);
    m->wk = take(&p, (size_t)D * D), p += D; /* b_K cancels in the softmax */
    m->wv = take(&p, (size_t)D * D), m->bv = take(&p, D);
    m->wo = take(&p, (size_t)D * D), m->bo = take(&p, D);
    m->w1 = take(&p, (size_t)hid * 2 * D), m->b1 = take(&p, hid);
    m->w2 = take(&p, (size_t)dt * hid), m->b2 = take(&p, dt);
    const float *none = NULL;
    m->gi_top = take(&none, (size_t)Lmax * 3 * D);
    m->gi_op = take(&none, (size_t)Lmax * 3 * D);
    m->gh = take(&none, (size_t)m->top.nblk * BLK);
    m->xbuf = take(&none, (size_t)Lmax * (dt + dop));
    m->heads = take(&none, D), m->a = take(&none, D), m->z = take(&none, 2 * D);
    m->hidden = take(&none, hid), m->sb1 = take(&none, D);
    m->r_top = take(&none, D), m->q = take(&none, D), m->u = take(&none, (size_t)H * D);
    m->s_op = take(&none, (size_t)Lmax * D), m->sbar = take(&none, (size_t)H * D);
    float *need[] = {m->wq, m->bq, m->wk, m->wv, m->bv, m->wo, m->bo, m->w1, m->b1, m->w2,
                     m->b2, m->gi_top, m->gi_op, m->gh, m->xbuf, m->heads, m->a, m->z,
                     m->hidden, m->sb1, m->r_top, m->q, m->u, m->s_op, m->sbar};
    for (size_t i = 0; i < sizeof need / sizeof *need; i++) bad |= !need[i];
    if (bad) {
        xhapk_destroy(m);
        return NULL;
    }
    return m;
}

/* ---- split forward: prepare (all but the newest operator state) + finish -------------------
 *
 * At the operator side the window of tick t is the forces t-L .. t-1 and the operator states
 * t-L+1 .. t. Everything but the newest operator state is known one tick ahead, so a 1 kHz loop
 * can run xhapk_prepare in the slack after rendering tick t-1, and at tick t's deadline only
 * xhapk_finish is on the critical path: one GRU step, the newest key of the attention and the
 * head. The softmax is kept as per-head running (max, sum, weighted sum of states) so the
 * newest key folds in exactly. xhapk_forward is prepare + finish. */

/* force [L][d_top], op [L-1][d_op] (the L-1 older operator states), physical units. Returns 0,
 * or -1 if L is out of range. */
int xhapk_prepare(Model *m, const float *force, const float *op, int L) {
    m->prepared = 0;
    if (L < 1 || L > m->Lmax) return -1;
    const int D = m->D, H = m->H, dh = D / H, dt = m->dt, dop = m->dop;
    float *xf = m->xbuf, *xo = m->xbuf + L * dt;
    for (int t = 0; t < L; t++)
        for (int c = 0; c < dt; c++) xf[t * dt + c] = (force[t * dt + c] - m->fm[c]) / m->fs[c];
    for (int t = 0; t < L - 1; t++)
        for (int c = 0; c < dop; c++) xo[t * dop + c] = (op[t * dop + c] - m->om[c]) / m->os[c];

    gru_inputs(&m->top, xf, L, m->gi_top);
    for (int t = 0; t < L; t++)
        gru_step(&m->top, m->gi_top + t * 3 * D, t ? m->r_top : NULL, m->r_top, m->gh, t);
    gru_inputs(&m->op, xo, L - 1, m->gi_op);
    for (int t = 0; t < L - 1; t++)
        gru_step(&m->op, m->gi_op + t * 3 * D, t ? m->s_op + (t - 1) * D : NULL,
                 m->s_op + t * D, m->gh, t);

    linear(m->wq, m->bq, m->r_top, D, D, m->q);
    /* u_i[c] = sum_{d in head i} W_K[d][c] q[d] / sqrt(d_h) */
    const float scale = 1.0f / sqrtf((float)dh);
    memset(m->u, 0, (size_t)H * D * sizeof(float));
    for (int i = 0; i < H; i++)
        for (int d = i * dh; d < (i + 1) * dh; d++) {
            const float qd = m->q[d] * scale, *w = m->wk + (size_t)d * D;
            for (int c = 0; c < D; c++) m->u[i * D + c] += w[c] * qd;
        }
    float score[256];
    for (int i = 0; i < H; i++) {
        const float *u = m->u + i * D;
        float mx = -INFINITY, sum = 0.0f, *sb = m->sbar + i * D;
        for (int l = 0; l < L - 1; l++) {
            float acc = 0.0f;
            const float *s = m->s_op + l * D;
            for (int c = 0; c < D; c++) acc += s[c] * u[c];
            score[l] = acc;
            if (acc > mx) mx = acc;
        }
        memset(sb, 0, D * sizeof(float));
        for (int l = 0; l < L - 1; l++) {
            const float e = expf(score[l] - mx), *s = m->s_op + l * D;
            sum += e;
            for (int c = 0; c < D; c++) sb[c] += e * s[c];
        }
        m->smax[i] = mx;
        m->ssum[i] = sum;
    }
    m->L = L;
    m->prepared = 1;
    return 0;
}

/* op_last [d_op]: the newest operator state -> out [d_top]. Leaves the prepared state as it
 * is (calling it twice gives the same answer). Returns -1 if nothing is prepared. */
int xhapk_finish(Model *m, const float *op_last, float *out) {
    if (!m->prepared) return -1;
    const int D = m->D, H = m->H, dh = D / H, dt = m->dt, dop = m->dop, L = m->L;
    float *xo = m->xbuf + L * dt + (L - 1) * dop, *s_new = m->s_op + (L - 1) * D;
    for (int c = 0; c < dop; c++) xo[c] = (op_last[c] - m->om[c]) / m->os[c];
    float *gi = m->gi_op + (L - 1) * 3 * D;
    gru_inputs(&m->op, xo, 1, gi);
    gru_step(&m->op, gi, L > 1 ? m->s_op + (L - 2) * D : NULL, s_new, m->gh, L - 1);

    float *heads = m->heads, *a = m->a, *z = m->z, *hidden = m->hidden, *sb = m->sb1;
    for (int i = 0; i < H; i++) {
        const float *u = m->u + i * D;
        float acc = 0.0f;
        for (int c = 0; c < D; c++) acc += s_new[c] * u[c];
        const float mx = acc > m->smax[i] ? acc : m->smax[i];
        const float w_old = expf(m->smax[i] - mx), w_new = expf(acc - mx);
        const float inv = 1.0f / (m->ssum[i] * w_old + w_new), *sbar = m->sbar + i * D;
        for (int c = 0; c < D; c++) sb[c] = (sbar[c] * w_old + s_new[c] * w_new) * inv;
        /* heads[i*dh : (i+1)*dh] = W_V,i sbar_i + b_V,i (the weights sum to one) */
        linear(m->wv + (size_t)i * dh * D, m->bv + i * dh, sb, dh, D, heads + i * dh);
    }
    linear(m->wo, m->bo, heads, D, D, a);
    memcpy(z, m->r_top, D * sizeof(float));
    memcpy(z + D, a, D * sizeof(float));
    linear(m->w1, m->b1, z, m->hid, 2 * D, hidden);
    for (int k = 0; k < m->hid; k++) hidden[k] = hidden[k] > 0.0f ? hidden[k] : 0.0f;
    float y[8];
    linear(m->w2, m->b2, hidden, dt, m->hid, y);
    for (int c = 0; c < dt; c++) out[c] = y[c] * m->fs[c] + m->fm[c];
    return 0;
}

/* force [L][d_top], op [L][d_op] in physical units -> out [d_top]. Returns 0, or -1 if L is
 * out of range. */
int xhapk_forward(Model *m, const float *force, const float *op, int L, float *out) {
    if (xhapk_prepare(m, force, op, L)) return -1;
    return xhapk_finish(m, op + (size_t)(L - 1) * m->dop, out);
}

/* B windows: force [B][L][d_top], op [B][L][d_op] -> out [B][d_top]. */
int xhapk_forward_batch(Model *m, const float *force, const float *op, int B, int L, float *out) {
    for (int b = 0; b < B; b++)
        if (xhapk_forward(m, force + (size_t)b * L * m->dt, op + (size_t)b * L * m->dop, L,
                         out + (size_t)b * m->dt))
            return -1;
    return 0;
}

/* Times `calls` forward passes in C (CLOCK_MONOTONIC), ns per call into ns_out: the kernel's
 * own latency distribution, free of the Python call overhead. */
int xhapk_time(Model *m, const float *force, const float *op, int L, int calls, double *ns_out) {
    float out[8];
    for (int i = 0; i < calls; i++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        if (xhapk_forward(m, force, op, L, out)) return -1;
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns_out[i] = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
    }
    return 0;
}

int xhapk_has_avx512(void) {
#ifdef __AVX512F__
    return 1;
#else
    return 0;
#endif
}
