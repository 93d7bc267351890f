/* xhap-replay: run a recorded session through a libxhap receiver, tick by tick.
 *
 *   xhap-replay BUNDLE TRACE.csv [--mask FILE | --every N --burst B] [--prepare] [--repeat R]
 *               [--summary]
 *   xhap-replay PREDICTOR.bundle TRACE.csv --decoder HEARTBEAT [--restorer BUNDLE] [--summary]
 *
 * TRACE.csv: a project trace (`# xhap-trace 1 ...`, columns t_s, pos_x_m .. vel_z_mps,
 * force_x_n .. force_z_n); lines starting with '#' are skipped. The loss mask: a column `lost`
 * (0/1) of the trace, or --mask FILE (one 0/1 per line), or --every N --burst B (B losses
 * every N ticks, from tick N), else nothing lost. --prepare calls xhap_prepare_next after each
 * tick (a loss then costs only the finish). --decoder: a coded stream; the trace then needs
 * the columns `arrived`, `packet` and `keepalive` (what xhap.codec.code sends and delivers).
 *
 * Prints `tick,lost,fx,fy,fz,step_ns` per tick (forces %.9g: float32 exactly) and, on stderr, a
 * one-line JSON summary of the latency (clock_gettime, CLOCK_MONOTONIC): every tick's step,
 * the lost ticks' step, and prepare_next; --summary prints only the summary, on stdout. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "include/xhap.h"
#include "tool_csv.h"

const char *tool_name = "xhap-replay";

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* "name":{"n":..,"p50_us":..,"p99_us":..,"p999_us":..,"max_us":..} of v [n] (sorted here) */
static void stats(FILE *out, const char *name, double *v, size_t n, int comma) {
    fprintf(out, "%s\"%s\":{\"n\":%zu", comma ? "," : "", name, n);
    if (n) {
        qsort(v, n, sizeof *v, cmp);
        const double q[3] = {0.50, 0.99, 0.999};
        const char *k[3] = {"p50_us", "p99_us", "p999_us"};
        for (int i = 0; i < 3; i++) {
            size_t j = (size_t)(q[i] * (double)(n - 1) + 0.5);
            fprintf(out, ",\"%s\":%.3f", k[i], v[j] / 1e3);
        }
        fprintf(out, ",\"max_us\":%.3f", v[n - 1] / 1e3);
    }
    fprintf(out, "}");
}

int main(int argc, char **argv) {
    const char *bundle = NULL, *trace = NULL, *mask = NULL, *restorer = NULL;
    long every = 0, burst = 0, repeat = 1, heartbeat = 0;
    int prepare = 0, summary = 0, decoder = 0, pattern = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const int more = i + 1 < argc;
        if (!strcmp(a, "--mask") && more) mask = argv[++i];
        else if (!strcmp(a, "--every") && more) every = tool_count(argv[++i], a), pattern = 1;
        else if (!strcmp(a, "--burst") && more) burst = tool_count(argv[++i], a), pattern = 1;
        else if (!strcmp(a, "--repeat") && more) repeat = tool_count(argv[++i], a);
        else if (!strcmp(a, "--decoder") && more)
            heartbeat = tool_count(argv[++i], a), decoder = 1;
        else if (!strcmp(a, "--restorer") && more) restorer = argv[++i];
        else if (!strcmp(a, "--prepare")) prepare = 1;
        else if (!strcmp(a, "--summary")) summary = 1;
        else if (a[0] == '-' && a[1]) tool_die("unknown option or missing value (see the header of "
                                          "replay.c / docs/libxhap.md)", a);
        else if (!bundle) bundle = a;
        else if (!trace) trace = a;
        else tool_die("one bundle and one trace", a);
    }
    if (!bundle || !trace)
        tool_die("usage: xhap-replay BUNDLE TRACE.csv [--mask FILE | --every N --burst B] "
            "[--prepare] [--repeat R] [--decoder HEARTBEAT [--restorer BUNDLE]] [--summary]",
            NULL);
    if (repeat < 1 || (pattern && (every < 1 || burst >= every)))
        tool_die("--repeat >= 1, and 0 <= --burst < --every", NULL);
    if (decoder && (heartbeat < 1 || mask || pattern || prepare))
        tool_die("--decoder takes a heartbeat >= 1 and its losses from the trace's arrived column "
            "(no --mask, --every, --burst or --prepare)", NULL);
    if (!decoder && restorer) tool_die("--restorer goes with --decoder", NULL);
    if (mask && pattern) tool_die("--mask or --every/--burst, not both", NULL);
    const char *names[] = {"pos_x_m", "pos_y_m", "pos_z_m", "vel_x_mps", "vel_y_mps",
                           "vel_z_mps", "force_x_n", "force_y_n", "force_z_n", "lost",
                           "arrived", "packet", "keepalive"};
    tool_table t;
    tool_read_csv(trace, names, 13, 9, &t);
    const size_t n = t.n;
    unsigned char *lost = calloc(n, 1);
    if (!lost) tool_die("out of memory", NULL);
    if (decoder) {
        if (!t.col[10] || !t.col[11] || !t.col[12])
            tool_die("--decoder needs the columns arrived, packet and keepalive", trace);
        for (size_t i = 0; i < n; i++) lost[i] = t.col[10][i] == 0;
    } else if (mask) {
        FILE *fh = fopen(mask, "r");
        if (!fh) tool_die(strerror(errno), mask);
        for (size_t i = 0; i < n; i++) {
            int v;
            if (fscanf(fh, "%d", &v) != 1 || (v != 0 && v != 1))
                tool_die("expected one 0/1 per tick of the trace", mask);
            lost[i] = (unsigned char)v;
        }
        fclose(fh);
    } else if (t.col[9]) {
        for (size_t i = 0; i < n; i++) lost[i] = t.col[9][i] != 0;
    } else if (every) {
        for (size_t i = (size_t)every; i < n; i++) lost[i] = (i % (size_t)every) < (size_t)burst;
    }
    xhap_error err;
    xhap_receiver *r = NULL;
    xhap_decoder *d = NULL;
    if (decoder) d = xhap_decoder_open(bundle, restorer, (int)heartbeat, &err);
    else r = xhap_open(bundle, &err);
    if (!r && !d) tool_die(err.message, NULL);
    if ((size_t)repeat > SIZE_MAX / sizeof(double) / n) tool_die("--repeat too large", NULL);
    const size_t total = n * (size_t)repeat;
    double *step = malloc(total * sizeof(double)), *lstep = malloc(total * sizeof(double)),
           *prep = malloc(total * sizeof(double));
    if (!step || !lstep || !prep) tool_die("out of memory", NULL);
    size_t nl = 0, np = 0;
    for (long rep = 0; rep < repeat; rep++) {
        if (r) xhap_reset(r);
        if (d) xhap_decoder_reset(d);
        for (size_t i = 0; i < n; i++) {
            double op[6], f[3], out[3];
            for (int c = 0; c < 6; c++) op[c] = t.col[c][i];
            for (int c = 0; c < 3; c++) f[c] = t.col[6 + c][i];
            int rc;
            const double t0 = now_ns();
            if (d) {
                xhap_packet p = {0, t.col[12][i] != 0, {f[0], f[1], f[2]}};
                if (!lost[i]) { /* the packet number of an arrival: 0 .. 2^32 - 1 */
                    const double k = t.col[11][i];
                    if (!(k >= 0 && k <= 4294967295.0) || k != (double)(uint32_t)k)
                        tool_die("packet: not a number in 0 .. 2^32 - 1 on an arrival", trace);
                    p.packet = (uint32_t)k;
                }
                rc = xhap_decoder_step(d, lost[i] ? NULL : &p, op, out, NULL);
            } else {
                rc = xhap_step(r, lost[i] ? NULL : f, op, out);
            }
            const double dt = now_ns() - t0;
            if (rc) tool_die(xhap_strerror(rc), "xhap_step");
            step[rep * n + i] = dt;
            if (lost[i]) lstep[nl++] = dt;
            if (prepare && r) {
                const double p0 = now_ns();
                if (xhap_prepare_next(r) == 1) prep[np++] = now_ns() - p0;
            }
            if (!summary && rep == repeat - 1)
                printf("%zu,%d,%.9g,%.9g,%.9g,%.0f\n", i, lost[i], out[0], out[1], out[2], dt);
        }
    }
    FILE *so = summary ? stdout : stderr;
    xhap_info_t info = {0};
    if (r) xhap_info(r, &info);
    fprintf(so, "{\"bundle\":\"");
    for (const char *c = bundle; *c; c++) /* a JSON string */
        if (*c == '"' || *c == '\\') fprintf(so, "\\%c", *c);
        else if ((unsigned char)*c < 32) fprintf(so, "\\u%04x", *c);
        else fputc(*c, so);
    fprintf(so, "\",\"model\":\"%s\",\"ticks\":%zu,\"lost\":%zu,\"prepare\":%d,",
            r ? info.model : "decoder", total, nl, prepare);
    stats(so, "step", step, total, 0);
    stats(so, "lost_step", lstep, nl, 1);
    stats(so, "prepare_next", prep, np, 1);
    fprintf(so, "}\n");
    xhap_close(r);
    xhap_decoder_close(d);
    free(step), free(lstep), free(prep), free(lost);
    for (int w = 0; w < 13; w++) free(t.col[w]);
    return 0;
}
