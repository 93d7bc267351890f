/* libxhap: haptic packet-loss restoration for a 1 kHz loop, in C99.
 *
 * A receiver is opened from a bundle (written by `xhap export --format c --model NAME --out DIR`)
 * and stepped once per tick of the haptic loop:
 *
 *     xhap_error err;
 *     xhap_receiver *r = xhap_open("xhap.bundle", &err);
 *     if (!r) { fprintf(stderr, "%s\n", err.message); ... }
 *     each 1 ms tick:
 *         double f_out[3];
 *         xhap_step(r, packet_arrived ? force : NULL, operator_state, f_out);   // render f_out
 *         xhap_prepare_next(r);          // optional, in the slack: a loss then costs only the finish
 *     xhap_close(r);
 *
 * Semantics (bit for bit those of the Python `xhap.realtime.Restorer.step`): the receiver keeps
 * the last L forces it rendered and the last L operator states (position m, velocity m/s). A
 * force that arrived is rendered as is (rounded to float32) and pushed. A missing one renders
 * zero until the window is "filled": an arrival that finds at least L forces pushed (the zeros
 * and estimates of earlier losses count, as in Python, so right after a start-up outage the
 * first estimates read zero padding). Afterwards the model estimates it from the window, and
 * the estimate is rendered and pushed (autoregressive over a burst of losses); deep into a burst
 * what is rendered hands over to the last force received (xhap_set_handover).
 *
 * Models: zoh, linear, ridge, kalman and xhap (the paper's estimator, native). A bundle of any
 * other model is refused by xhap_open with a clear message.
 *
 * No allocation, no I/O and no locks on the per-tick path (xhap_step, xhap_prepare_next,
 * xhap_decoder_step). Thread safety: a receiver (or decoder) is used by one thread at a time;
 * separate receivers are independent (one per thread). xhap_open and xhap_close may run on
 * several threads at once (no shared state); call them outside the servo loop (they read a
 * file and allocate). POSIX systems (Linux, macOS); Windows is not supported.
 *
 * Every call returns 0 (or a documented non-negative value) on success and a negative
 * XHAP_E_* code otherwise; the functions that take an xhap_error fill it on failure.
 */
#ifndef XHAP_H
#define XHAP_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define XHAP_VERSION_MAJOR 0
#define XHAP_VERSION_MINOR 3
#define XHAP_VERSION_PATCH 0
#define XHAP_VERSION "0.3.0"
#define XHAP_BUNDLE_VERSION 1 /* the bundle format this library reads */

#if defined(__GNUC__)
#define XHAP_API __attribute__((visibility("default")))
#else
#define XHAP_API
#endif

enum {
    XHAP_OK = 0,
    XHAP_E_ARG = -1,         /* a NULL pointer, a non-finite input or an argument out of range */
    XHAP_E_IO = -2,          /* the bundle file cannot be read */
    XHAP_E_FORMAT = -3,      /* not a bundle, truncated, or a table entry out of bounds */
    XHAP_E_CHECKSUM = -4,    /* the bundle's checksum does not match its bytes */
    XHAP_E_UNSUPPORTED = -5, /* a model, a bundle version or dimensions this library lacks */
    XHAP_E_NOMEM = -6,
    XHAP_E_STATE = -7        /* a call out of order (e.g. nothing prepared) */
};

typedef struct {
    int code;            /* an XHAP_E_* code, 0 when there was no error */
    char message[256];   /* one line, NUL-terminated */
} xhap_error;

typedef struct xhap_receiver xhap_receiver;

typedef struct {
    char model[32];          /* "zoh", "linear", "ridge", "kalman", "xhap" */
    char output[16];         /* a learned model's output: "absolute" or "delta"; else "" */
    char base[16];           /* what a delta is added to: "zoh", "ridge"; else "none" */
    char dataset[64];        /* the fingerprint of the data it was fitted on ("" if none) */
    int window;              /* L, the forces and operator states it reads */
    int64_t n_params;        /* fitted parameters */
    int can_prepare;         /* 1 if xhap_prepare_next splits the forward (xhap) */
    int bundle_version;
    const char *version;     /* the library's, XHAP_VERSION */
    uint64_t received, estimated, zeros; /* ticks so far of each kind */
    uint64_t rejected;       /* forces handed in that were not finite or beyond the limit
                                (xhap_set_max_force): taken as lost, never rendered */
    uint64_t held;           /* estimates that were not finite: the last force held instead */
    int handover_n, handover_m; /* the hand-over in a burst (-1: never; xhap_set_handover) */
} xhap_info_t;

/* The default physical bound on a force handed to xhap_step / xhap_decoder_step (N per axis;
 * xhap's data.max_force_n, docs/data.md "Physical bounds"). */
#define XHAP_MAX_FORCE_N 100.0

/* Open a receiver from a bundle file / from bundle bytes in memory (copied; the caller may
 * free them after the call). NULL on failure, with *err filled (err may be NULL). */
XHAP_API xhap_receiver *xhap_open(const char *bundle_path, xhap_error *err);
XHAP_API xhap_receiver *xhap_open_memory(const void *data, size_t size, xhap_error *err);
XHAP_API void xhap_close(xhap_receiver *r); /* NULL is fine */

/* One tick: force [3] in N, or NULL when this tick's packet is missing or late;
 * operator_state [6] (position m, velocity m/s), never NULL. Writes the force to render into
 * force_out [3], always finite. A force that is not finite or beyond the receiver's bound
 * (XHAP_MAX_FORCE_N, xhap_set_max_force) is taken as lost and counted (info.rejected): what
 * came over a network is never rendered unchecked. Returns 0, or XHAP_E_ARG (NULL pointer,
 * non-finite operator state): then nothing changes and the tick is not consumed, so the caller
 * should call again with a valid operator state (e.g. the previous one) to keep the receiver
 * in step with the packet clock. */
XHAP_API int xhap_step(xhap_receiver *r, const double force[3], const double operator_state[6],
                       double force_out[3]);

/* In the slack after a tick: prepare the next tick's estimate from everything but its operator
 * state, so that a loss at the next tick costs only the finish. Returns 1 if something was
 * prepared, 0 if there is nothing to prepare (a model without a split forward, or the window is
 * not full), negative on error. The result of xhap_step is the same with or without it, bit for
 * bit, except for an xhap on a ridge base: its split sums the ridge's float64 terms in another
 * order (as the Python NativeXHap's split does), equal to the rounding (<= 1e-5 N tested). */
XHAP_API int xhap_prepare_next(xhap_receiver *r);

/* The hand-over in a burst: from the n+1-th consecutive loss on, what is rendered moves from
 * the model's estimate to the last force received, linearly over m losses (m = 0: at once);
 * n = -1: never. The window keeps the estimates either way, so the estimates do not change.
 * A bundle carries the choice made on its selection split (`restoration.handover = "auto"`,
 * docs/estimators.md); this overrides it. Returns 0 or XHAP_E_ARG (n < -1 or m < 0). */
XHAP_API int xhap_set_handover(xhap_receiver *r, int n, int m);

/* Forget the window and the counters (a new session); the model stays. */
XHAP_API int xhap_reset(xhap_receiver *r);

XHAP_API int xhap_info(const xhap_receiver *r, xhap_info_t *info);

/* The bound on |force| per axis above which xhap_step takes a force as lost (N, > 0, finite;
 * default XHAP_MAX_FORCE_N). Returns 0 or XHAP_E_ARG. */
XHAP_API int xhap_set_max_force(xhap_receiver *r, double newtons);

/* The model's estimate for one window, without the receiver's state: force [L][3] (t-L .. t-1),
 * operator [L][6] (t-L+1 .. t), row-major, L = the bundle's window. Invalidates a prepared
 * estimate. */
XHAP_API int xhap_predict(xhap_receiver *r, const float *force, const float *op, float out[3]);

/* ---- the perceptually coded stream's decoder (`[codec]`, docs/codec.md) --------------------
 *
 * The receiver of a deadband / predictive coded stream, one tick at a time, the semantics of
 * xhap.codec.stream.CodedReceiver as the UDP demo's operator runs it: the first L ticks fill
 * the window with what arrived (zero where nothing did); afterwards a packet that arrives is
 * displayed; otherwise the predictor's estimate from the last L displayed values (the hold for
 * plain deadband). A loss is detected by a packet-number gap at the next arrival or an overdue
 * keep-alive (nothing for more than `heartbeat` ticks); from then until a packet arrives the
 * restorer's estimate is displayed. A keep-alive, and an arrival after a gap, restart the
 * window flat at its value (as the sender's replica does). A non-finite estimate is replaced
 * by the last displayed value. */
typedef struct xhap_decoder xhap_decoder;

typedef struct {
    uint32_t packet;  /* the sender's packet number (consecutive over the packets it sent) */
    int keepalive;    /* 1 if the sender flagged it as a keep-alive */
    double force[3];  /* N */
} xhap_packet;

/* predictor: the codec's predictor bundle (zoh for plain deadband); restorer: the bundle of the
 * receiver that restores after a detected loss, or NULL for the predictor itself; heartbeat:
 * the keep-alive period in ticks (>= 1). The two windows must be equal. */
XHAP_API xhap_decoder *xhap_decoder_open(const char *predictor_bundle,
                                         const char *restorer_bundle, int heartbeat,
                                         xhap_error *err);
XHAP_API void xhap_decoder_close(xhap_decoder *d);
/* packet: this tick's arrival, or NULL. Returns 0 and the displayed force; with a non-NULL
 * `flags`, bit 0: a loss was detected at this tick, bit 1: the restorer's estimate is shown,
 * bit 2: the packet's force was not finite or beyond XHAP_MAX_FORCE_N and was taken as lost. */
XHAP_API int xhap_decoder_step(xhap_decoder *d, const xhap_packet *packet,
                               const double operator_state[6], double force_out[3], int *flags);
XHAP_API int xhap_decoder_reset(xhap_decoder *d);

XHAP_API const char *xhap_version(void);
XHAP_API const char *xhap_strerror(int code);

#ifdef __cplusplus
}
#endif
#endif /* XHAP_H */
