/* libxhap's public API (include/xhap.h): the receiver of a raw 1 kHz stream (the semantics of
 * xhap.realtime.Restorer.step) and the decoder of a perceptually coded one (those of
 * xhap.codec.stream.CodedReceiver as the UDP demo's operator runs it). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "xhap_internal.h"

/* the largest bundle we read: far above any model here (xhap is 0.7 MB) */
#define XB_MAX_BYTES ((size_t)1 << 30)

const char *xhap_version(void) { return XHAP_VERSION; }

const char *xhap_strerror(int code) {
    switch (code) {
    case XHAP_OK: return "no error";
    case XHAP_E_ARG: return "invalid argument";
    case XHAP_E_IO: return "cannot read the bundle";
    case XHAP_E_FORMAT: return "malformed bundle";
    case XHAP_E_CHECKSUM: return "bundle checksum mismatch";
    case XHAP_E_UNSUPPORTED: return "unsupported model or bundle version";
    case XHAP_E_NOMEM: return "out of memory";
    case XHAP_E_STATE: return "call out of order";
    default: return "unknown error";
    }
}

/* the message of errno `e`, thread-safe (XSI strerror_r) */
static const char *errtext(int e, char *buf, size_t n) {
    if (strerror_r(e, buf, n)) snprintf(buf, n, "error %d", e);
    return buf;
}

static int read_file(const char *path, unsigned char **out, size_t *size, xhap_error *err) {
    if (!path) return xb_fail(err, XHAP_E_ARG, "bundle path is NULL");
    char why[128];
    /* O_NONBLOCK: opening a FIFO (or a device) for reading must not wait for a writer; the
     * descriptor is checked to be a regular file before a byte is read */
    const int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return xb_fail(err, XHAP_E_IO, "%s: %s", path, errtext(errno, why, sizeof why));
    struct stat st;
    if (fstat(fd, &st) || !S_ISREG(st.st_mode)) { /* no FIFO, device or folder */
        close(fd);
        return xb_fail(err, XHAP_E_IO, "%s: not a regular file", path);
    }
    const int fl = fcntl(fd, F_GETFL);
    FILE *fh = fl < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) ? NULL : fdopen(fd, "rb");
    if (!fh) {
        const int e = errno;
        close(fd);
        return xb_fail(err, XHAP_E_IO, "%s: %s", path, errtext(e, why, sizeof why));
    }
    if ((uintmax_t)st.st_size > XB_MAX_BYTES) { /* refused before anything is read */
        fclose(fh);
        return xb_fail(err, XHAP_E_FORMAT, "%s: larger than %zu bytes, not a bundle", path,
                       XB_MAX_BYTES);
    }
    const size_t n = (size_t)st.st_size;
    unsigned char *buf = malloc(n ? n : 1);
    if (!buf) {
        fclose(fh);
        return xb_fail(err, XHAP_E_NOMEM, "%s: out of memory", path);
    }
    const size_t got = fread(buf, 1, n, fh);
    const int bad = ferror(fh) || got != n;
    fclose(fh);
    if (bad) {
        free(buf);
        return xb_fail(err, XHAP_E_IO, "%s: read error (the file changed while read?)", path);
    }
    *out = buf, *size = n;
    return 0;
}

/* parse the bytes (taken over) and open the model in it */
static int open_model(unsigned char *bytes, size_t size, xm_model *m, const char *what,
                      xhap_error *err) {
    xb_bundle b;
    int rc = xb_parse(&b, bytes, size, err);
    if (!rc) rc = xm_open(m, &b, err);
    xb_free(&b);
    if (rc && err && what) { /* name the file in the message */
        char msg[sizeof err->message];
        memcpy(msg, err->message, sizeof msg);
        snprintf(err->message, sizeof err->message, "%.120s: %.130s", what, msg);
    }
    return rc;
}

static int load_model(const char *path, xm_model *m, xhap_error *err) {
    unsigned char *bytes = NULL;
    size_t size = 0;
    int rc = read_file(path, &bytes, &size, err);
    return rc ? rc : open_model(bytes, size, m, path, err);
}

static int finite(const double *x, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* doubled ring buffers of rows of `w` floats: the last L rows are always the contiguous slice
 * [count % L, count % L + L) */
static void push(float *buf, uint64_t count, int L, int w, const float *row) {
    const size_t i = (size_t)(count % (uint64_t)L);
    memcpy(buf + i * w, row, w * sizeof(float));
    memcpy(buf + (i + L) * w, row, w * sizeof(float));
}
static float *window(float *buf, uint64_t count, int L, int w) {
    return buf + (size_t)(count % (uint64_t)L) * w;
}

/* ---- the receiver ---------------------------------------------------------------------------- */

struct xhap_receiver {
    xm_model m;
    int L;
    float *f, *o;               /* [2L][3], [2L][6] */
    uint64_t nf, no;            /* forces / operator states pushed so far */
    int filled;
    uint64_t received, estimated, zeros;
    uint64_t rejected, held;    /* forces not physical (taken as lost); estimates not finite */
    double max_force;           /* |force| above this on an axis is not physical (N) */
    int prepared;               /* prepare_next ran for the tick after `prepared_for` pushes */
    uint64_t prepared_for, prepared_ticket;
    uint64_t run;               /* consecutive losses so far */
    float hold[3];              /* the last force received */
};

/* every axis finite and within `limit` (NaN compares false) */
static int physical(const double *x, double limit) {
    for (int c = 0; c < 3; c++)
        if (!(fabs(x[c]) <= limit)) return 0;
    return 1;
}

static xhap_receiver *receiver_new(xm_model *m, xhap_error *err) {
    xhap_receiver *r = calloc(1, sizeof *r);
    if (r) {
        r->m = *m;
        r->L = m->window;
        r->max_force = XHAP_MAX_FORCE_N;
        r->f = calloc((size_t)6 * r->L, sizeof(float));
        r->o = calloc((size_t)12 * r->L, sizeof(float));
    }
    if (!r || !r->f || !r->o) {
        if (r) free(r->f), free(r->o), free(r);
        xm_close(m);
        xb_fail(err, XHAP_E_NOMEM, "out of memory opening the receiver");
        return NULL;
    }
    if (err) err->code = 0, err->message[0] = 0;
    return r;
}

xhap_receiver *xhap_open(const char *bundle_path, xhap_error *err) {
    xm_model m;
    return load_model(bundle_path, &m, err) ? NULL : receiver_new(&m, err);
}

xhap_receiver *xhap_open_memory(const void *data, size_t size, xhap_error *err) {
    if (!data) {
        xb_fail(err, XHAP_E_ARG, "bundle data is NULL");
        return NULL;
    }
    unsigned char *copy = malloc(size ? size : 1);
    if (!copy) {
        xb_fail(err, XHAP_E_NOMEM, "out of memory");
        return NULL;
    }
    memcpy(copy, data, size);
    xm_model m;
    return open_model(copy, size, &m, NULL, err) ? NULL : receiver_new(&m, err);
}

void xhap_close(xhap_receiver *r) {
    if (!r) return;
    xm_close(&r->m);
    free(r->f), free(r->o), free(r);
}

int xhap_reset(xhap_receiver *r) {
    if (!r) return XHAP_E_ARG;
    memset(r->f, 0, (size_t)6 * r->L * sizeof(float));
    memset(r->o, 0, (size_t)12 * r->L * sizeof(float));
    r->nf = r->no = r->run = 0;
    memset(r->hold, 0, sizeof r->hold);
    r->filled = r->prepared = 0;
    r->received = r->estimated = r->zeros = r->rejected = r->held = 0;
    return 0;
}

int xhap_set_max_force(xhap_receiver *r, double newtons) {
    if (!r || !(newtons > 0) || !isfinite(newtons)) return XHAP_E_ARG;
    r->max_force = newtons;
    return 0;
}

int xhap_step(xhap_receiver *r, const double force[3], const double op[6], double out[3]) {
    if (!r || !op || !out || !finite(op, 6)) return XHAP_E_ARG;
    if (force && !physical(force, r->max_force)) { /* from the network: never rendered */
        force = NULL;
        r->rejected++;
    }
    const int L = r->L;
    float o[6], y[3];
    for (int c = 0; c < 6; c++) o[c] = (float)op[c];
    push(r->o, r->no++, L, 6, o);
    if (force) {
        for (int c = 0; c < 3; c++) y[c] = (float)force[c];
        push(r->f, r->nf++, L, 3, y);
        if (r->nf >= (uint64_t)L) r->filled = 1;
        r->received++;
        r->run = 0;
        memcpy(r->hold, y, sizeof y);
    } else {
        r->run++;
        if (!r->filled) {
            y[0] = y[1] = y[2] = 0.0f;
            r->zeros++;
        } else if (r->prepared && r->prepared_for == r->no - 1 &&
                   r->prepared_ticket == r->m.ticket) {
            xm_finish(&r->m, o, y);
            r->estimated++;
        } else {
            xm_predict(&r->m, window(r->f, r->nf, L, 3), window(r->o, r->no, L, 6), y);
            r->estimated++;
        }
        if (r->filled && !(isfinite(y[0]) && isfinite(y[1]) && isfinite(y[2]))) {
            memcpy(y, r->f + 3 * ((r->nf - 1) % (uint64_t)L), sizeof y); /* hold the last */
            r->held++;
        }
        push(r->f, r->nf++, L, 3, y); /* autoregressive: the estimate joins the window */
        if (r->filled) xm_handover(&r->m, r->run, y, r->hold, y); /* what is shown */
    }
    for (int c = 0; c < 3; c++) out[c] = y[c];
    return 0;
}

int xhap_set_handover(xhap_receiver *r, int n, int m) {
    if (!r || n < -1 || m < 0) return XHAP_E_ARG;
    r->m.ho_n = n, r->m.ho_m = m;
    return 0;
}

int xhap_prepare_next(xhap_receiver *r) {
    if (!r) return XHAP_E_ARG;
    if (r->m.kind != XM_XHAP || !r->filled || r->nf != r->no) return 0;
    /* forces t-L .. t-1 and the operator states t-L+1 .. t-1 of the next tick t */
    if (xm_prepare(&r->m, window(r->f, r->nf, r->L, 3), window(r->o, r->no, r->L, 6) + 6))
        return XHAP_E_STATE;
    r->prepared = 1;
    r->prepared_for = r->no;
    r->prepared_ticket = ++r->m.ticket;
    return 1;
}

int xhap_predict(xhap_receiver *r, const float *force, const float *op, float out[3]) {
    if (!r || !force || !op || !out) return XHAP_E_ARG;
    xm_predict(&r->m, force, op, out);
    return 0;
}

int xhap_info(const xhap_receiver *r, xhap_info_t *info) {
    if (!r || !info) return XHAP_E_ARG;
    memset(info, 0, sizeof *info);
    strcpy(info->model, r->m.name);
    strcpy(info->output, r->m.output);
    strcpy(info->base, r->m.base);
    strcpy(info->dataset, r->m.dataset);
    info->window = r->L;
    info->n_params = r->m.n_params;
    info->can_prepare = r->m.kind == XM_XHAP;
    info->bundle_version = XHAP_BUNDLE_VERSION;
    info->version = XHAP_VERSION;
    info->received = r->received, info->estimated = r->estimated, info->zeros = r->zeros;
    info->rejected = r->rejected, info->held = r->held;
    info->handover_n = r->m.ho_n, info->handover_m = r->m.ho_m;
    return 0;
}

/* ---- the coded stream's decoder ------------------------------------------------------------ */

struct xhap_decoder {
    xm_model pred, rest;
    int has_rest, L, heartbeat;
    uint64_t t;                 /* ticks so far */
    float *hist, *o;            /* the last L displayed values [2L][3], operator states [2L][6] */
    int64_t got, seen;          /* the tick of the last arrival, its packet number */
    int knows;                  /* a loss detected, no packet since */
    uint64_t run;               /* ticks restored since the loss was known */
    float held[3];              /* the last force received (the fill's last value at first) */
};

xhap_decoder *xhap_decoder_open(const char *predictor, const char *restorer, int heartbeat,
                                xhap_error *err) {
    if (heartbeat < 1) {
        xb_fail(err, XHAP_E_ARG, "heartbeat must be >= 1 tick, got %d", heartbeat);
        return NULL;
    }
    xhap_decoder *d = calloc(1, sizeof *d);
    if (!d) {
        xb_fail(err, XHAP_E_NOMEM, "out of memory");
        return NULL;
    }
    if (load_model(predictor, &d->pred, err)) {
        free(d);
        return NULL;
    }
    if (restorer) {
        if (load_model(restorer, &d->rest, err)) {
            xm_close(&d->pred), free(d);
            return NULL;
        }
        d->has_rest = 1;
        if (d->rest.window != d->pred.window) {
            xb_fail(err, XHAP_E_ARG, "the predictor's window is %d and the restorer's %d: use "
                    "one window", d->pred.window, d->rest.window);
            xhap_decoder_close(d);
            return NULL;
        }
    }
    d->L = d->pred.window, d->heartbeat = heartbeat;
    d->hist = calloc((size_t)6 * d->L, sizeof(float));
    d->o = calloc((size_t)12 * d->L, sizeof(float));
    if (!d->hist || !d->o) {
        xhap_decoder_close(d);
        xb_fail(err, XHAP_E_NOMEM, "out of memory");
        return NULL;
    }
    xhap_decoder_reset(d);
    if (err) err->code = 0, err->message[0] = 0;
    return d;
}

void xhap_decoder_close(xhap_decoder *d) {
    if (!d) return;
    xm_close(&d->pred);
    if (d->has_rest) xm_close(&d->rest);
    free(d->hist), free(d->o), free(d);
}

int xhap_decoder_reset(xhap_decoder *d) {
    if (!d) return XHAP_E_ARG;
    memset(d->hist, 0, (size_t)6 * d->L * sizeof(float));
    memset(d->o, 0, (size_t)12 * d->L * sizeof(float));
    d->t = 0;
    d->got = d->seen = d->L - 1; /* the fill: packets 0 .. L-1, taken as delivered */
    d->knows = 0;
    d->run = 0;
    memset(d->held, 0, sizeof d->held);
    return 0;
}

/* the model's estimate, the last displayed value where it is not finite */
static void estimate(xm_model *m, float *hist, float *ops, float *out) {
    const int L = m->window;
    xm_predict(m, hist, ops, out);
    if (!isfinite(out[0]) || !isfinite(out[1]) || !isfinite(out[2]))
        memcpy(out, hist + 3 * (L - 1), 3 * sizeof(float));
}

int xhap_decoder_step(xhap_decoder *d, const xhap_packet *p, const double op[6], double out[3],
                      int *flags) {
    if (!d || !op || !out || !finite(op, 6)) return XHAP_E_ARG;
    const int rejected = p && !physical(p->force, XHAP_MAX_FORCE_N);
    if (rejected) p = NULL; /* a force that is not physical never reaches the display */
    const int L = d->L;
    const int64_t t = (int64_t)d->t;
    float o[6], value[3] = {0, 0, 0}, shown[3], kept[3];
    for (int c = 0; c < 6; c++) o[c] = (float)op[c];
    if (p)
        for (int c = 0; c < 3; c++) value[c] = (float)p->force[c];
    push(d->o, d->t, L, 6, o);
    int detected = 0;
    if (t < L) { /* the window's fill: what arrived of it */
        memcpy(shown, value, sizeof shown);
        memcpy(kept, value, sizeof kept);
        memcpy(d->held, value, sizeof value);
    } else {
        float *hist = window(d->hist, d->t, L, 3), *ops = window(d->o, d->t + 1, L, 6);
        const int gap = p && (int64_t)p->packet > d->seen + 1;
        const int overdue = !p && t - d->got > d->heartbeat;
        detected = (gap || overdue) && !d->knows;
        d->knows = (d->knows || overdue) && !p;
        float est[3];
        if (p)
            memcpy(est, value, sizeof est);
        else if (d->knows && d->has_rest) /* the restorer's (the predictor's is not shown) */
            estimate(&d->rest, hist, ops, est);
        else
            estimate(&d->pred, hist, ops, est);
        memcpy(kept, p ? value : est, sizeof kept);
        memcpy(shown, kept, sizeof shown);
        d->run = d->knows ? d->run + 1 : 0;
        if (d->knows) /* deep into a restoration, hand over to the last force received */
            xm_handover(d->has_rest ? &d->rest : &d->pred, d->run, est, d->held, shown);
        if (p) memcpy(d->held, value, sizeof value);
        if (gap || (p && p->keepalive)) { /* resynced: the window restarts flat at the value */
            for (int i = 0; i < 2 * L; i++) memcpy(d->hist + 3 * i, value, sizeof value);
        }
        if (p) d->got = t, d->seen = (int64_t)p->packet;
    }
    push(d->hist, d->t, L, 3, kept); /* the window keeps the estimate */
    d->t++;
    for (int c = 0; c < 3; c++) out[c] = shown[c];
    if (flags) *flags = detected | (d->knows && t >= L) << 1 | rejected << 2;
    return 0;
}
