/* xhap-operator: the operator side of the UDP teleoperation demo in C, on libxhap.
 *
 *   xhap-operator BUNDLE TRACE.csv (--fd N | --port P) --t0 SECONDS [--ticks T]
 *                 [--slack-us 2000] [--lead-us 500] [--max-force N] [--tolerance-us 20000]
 *
 * Receives the teleoperator's force packets (wire version 1, docs/realtime.md: 32 bytes, magic
 * 0x4858, sequence number = tick, CRC-32; big-endian) on a UDP socket (an inherited descriptor
 * N, or one bound to 127.0.0.1:P) and runs the 1 kHz loop of xhap.realtime.teleop.operate:
 * tick i's deadline is t0 + i ms + slack (t0 in CLOCK_MONOTONIC seconds, the clock every
 * process on the machine shares); a packet for the tick that arrived by then is rendered,
 * otherwise xhap_step estimates; when the packet is still missing `lead` before the deadline it
 * calls xhap_prepare_next, so that a loss costs only the finish. The operator states come from
 * the trace (a real loop reads them from its device).
 *
 * The rules of xhap.realtime.teleop.Receiver with a given t0: a packet whose force is not
 * finite or beyond --max-force N (default 100) on an axis is malformed; the source of the first
 * packet that fits the clock is the peer and any other source is foreign; a packet that arrives
 * more than --tolerance-us before its tick's time is inconsistent (a forged far-future one).
 *
 * Prints `tick,lost,fx,fy,fz,step_ns` per tick and, on stderr, one JSON line: the datagram
 * counters (datagrams, malformed, foreign, stale, duplicate, inconsistent, late, accepted) and
 * the lost ticks' step latency. */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>

#include "include/xhap.h"
#include "tool_csv.h"
#include "xhap_internal.h" /* xb_crc32 */

const char *tool_name = "xhap-operator";

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint32_t be32(const unsigned char *p) {
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

/* a version-1 packet with a physical force: 0 and (seq, force), or -1 */
static int decode(const unsigned char *p, ssize_t n, double max_force, uint32_t *seq,
                  double f[3]) {
    if (n != 32 || be32(p + 28) != xb_crc32(p, 28) || p[0] != 0x48 || p[1] != 0x58 || p[2] != 1)
        return -1;
    *seq = be32(p + 4);
    for (int c = 0; c < 3; c++) {
        const uint32_t bits = be32(p + 16 + 4 * c);
        float x;
        memcpy(&x, &bits, 4);
        f[c] = x;
        if (!(fabs(f[c]) <= max_force)) return -1; /* NaN compares false */
    }
    return 0;
}

int main(int argc, char **argv) {
    const char *bundle = NULL, *trace = NULL;
    long fd = -1, port = -1, ticks = -1, slack_us = 2000, lead_us = 500, tol_us = 20000;
    double t0 = -1, max_force = 100.0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const int more = i + 1 < argc;
        if (!strcmp(a, "--fd") && more) fd = tool_count(argv[++i], a);
        else if (!strcmp(a, "--port") && more) port = tool_count(argv[++i], a);
        else if (!strcmp(a, "--ticks") && more) ticks = tool_count(argv[++i], a);
        else if (!strcmp(a, "--slack-us") && more) slack_us = tool_count(argv[++i], a);
        else if (!strcmp(a, "--lead-us") && more) lead_us = tool_count(argv[++i], a);
        else if (!strcmp(a, "--t0") && more) t0 = strtod(argv[++i], NULL);
        else if (!strcmp(a, "--tolerance-us") && more) tol_us = tool_count(argv[++i], a);
        else if (!strcmp(a, "--max-force") && more) {
            max_force = strtod(argv[++i], NULL);
            if (!(max_force > 0) || !isfinite(max_force)) tool_die("must be > 0", a);
        }
        else if (a[0] == '-') tool_die("unknown option or missing value", a);
        else if (!bundle) bundle = a;
        else if (!trace) trace = a;
        else tool_die("one bundle and one trace", a);
    }
    if (!bundle || !trace || (fd < 0) == (port < 0) || !(t0 > 0))
        tool_die("usage: xhap-operator BUNDLE TRACE.csv (--fd N | --port P) --t0 SECONDS "
            "[--ticks T] [--slack-us U] [--lead-us U] [--max-force N] [--tolerance-us U]", NULL);
    const char *names[6] = {"pos_x_m", "pos_y_m", "pos_z_m", "vel_x_mps", "vel_y_mps",
                            "vel_z_mps"};
    tool_table tab;
    tool_read_csv(trace, names, 6, 6, &tab);
    size_t n = tab.n;
    double *op = malloc(6 * n * sizeof *op);     /* [n][6], row-major for xhap_step */
    if (!op) tool_die("out of memory", NULL);
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 6; c++) op[6 * i + c] = tab.col[c][i];
    for (int c = 0; c < 6; c++) free(tab.col[c]);
    if (ticks >= 0 && (size_t)ticks < n) n = (size_t)ticks;
    xhap_error err;
    xhap_receiver *r = xhap_open(bundle, &err);
    if (!r) tool_die(err.message, NULL);
    xhap_info_t info;
    xhap_info(r, &info);
    int sock = (int)fd;
    if (port >= 0) {
        struct sockaddr_in sa;
        memset(&sa, 0, sizeof sa);
        sa.sin_family = AF_INET, sa.sin_port = htons((uint16_t)port);
        sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if ((sock = socket(AF_INET, SOCK_DGRAM, 0)) < 0 ||
            bind(sock, (struct sockaddr *)&sa, sizeof sa))
            tool_die(strerror(errno), "socket");
    }
    unsigned char *seen = calloc(n, 1), *pending = calloc(n, 1), *lost = calloc(n, 1);
    double *early = calloc(3 * n, sizeof(double)), *out = calloc(3 * n, sizeof(double));
    double *lat = calloc(n, sizeof(double));
    if (!seen || !pending || !lost || !early || !out || !lat) tool_die("out of memory", NULL);
    long datagrams = 0, malformed = 0, foreign = 0, stale = 0, duplicate = 0, inconsistent = 0,
         late = 0, accepted = 0;
    struct sockaddr_storage peer; /* the source of the first packet that fits the clock */
    socklen_t peer_len = 0;
    const double tol = tol_us * 1e-6;
    size_t nl = 0;
    const double slack = slack_us * 1e-6, lead = lead_us * 1e-6;
    for (size_t tick = 0; tick < n; tick++) {
        const double deadline = t0 + tick * 1e-3 + slack;
        int prepared = !info.can_prepare;
        while (!pending[tick]) { /* block in poll until the packet, the prepare time, the deadline */
            const double now = now_s();
            if (now >= deadline) break;
            if (!prepared && now >= deadline - lead) {
                xhap_prepare_next(r); /* wasted (harmlessly) if the packet still comes */
                prepared = 1;
                continue;
            }
            const double wake = prepared ? deadline : deadline - lead;
            struct pollfd p = {sock, POLLIN, 0};
            int ms = (int)((wake - now) * 1e3);
            if (poll(&p, 1, ms > 0 ? ms : 0) <= 0) continue;
            unsigned char buf[2048];
            struct sockaddr_storage src;
            socklen_t src_len = sizeof src;
            const ssize_t got = recvfrom(sock, buf, sizeof buf, 0, (struct sockaddr *)&src,
                                         &src_len);
            if (got < 0) continue;
            datagrams++;
            uint32_t seq;
            double f[3];
            if (decode(buf, got, max_force, &seq, f)) {
                malformed++;
            } else if (peer_len && (src_len != peer_len || memcmp(&src, &peer, src_len))) {
                foreign++;
            } else if (seq >= n) {
                stale++;
            } else if (seen[seq]) {
                duplicate++;
            } else if (now_s() < t0 + seq * 1e-3 - tol) {
                inconsistent++;
            } else {
                if (!peer_len) memcpy(&peer, &src, src_len), peer_len = src_len;
                seen[seq] = 1;
                if (seq < tick) {
                    late++;
                } else {
                    memcpy(early + 3 * seq, f, sizeof f);
                    pending[seq] = 1;
                }
            }
        }
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        const int arrived = pending[tick];
        if (xhap_step(r, arrived ? early + 3 * tick : NULL, op + 6 * tick, out + 3 * tick))
            tool_die("xhap_step refused this tick's operator state", NULL);
        clock_gettime(CLOCK_MONOTONIC, &b);
        accepted += arrived;
        lost[tick] = !arrived;
        if (!arrived) lat[nl++] = (b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec);
    }
    for (size_t i = 0; i < n; i++)
        printf("%zu,%d,%.9g,%.9g,%.9g\n", i, lost[i], out[3 * i], out[3 * i + 1], out[3 * i + 2]);
    xhap_info(r, &info);
    fprintf(stderr, "{\"ticks\":%zu,\"datagrams\":%ld,\"malformed\":%ld,\"foreign\":%ld,"
            "\"stale\":%ld,\"duplicate\":%ld,\"inconsistent\":%ld,\"late\":%ld,"
            "\"accepted\":%ld,\"estimated\":%llu,\"zeros\":%llu,\"lost_step_ns\":[", n,
            datagrams, malformed, foreign, stale, duplicate, inconsistent, late, accepted,
            (unsigned long long)info.estimated, (unsigned long long)info.zeros);
    for (size_t i = 0; i < nl; i++) fprintf(stderr, i ? ",%.0f" : "%.0f", lat[i]);
    fprintf(stderr, "]}\n");
    xhap_close(r);
    free(seen), free(pending), free(lost), free(early), free(out), free(lat), free(op);
    return 0;
}
