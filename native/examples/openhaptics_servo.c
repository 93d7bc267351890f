/* libxhap in an OpenHaptics HDAPI servo loop (the operator side of a teleoperation link).
 *
 *   xhap-example-openhaptics BUNDLE [TICKS]
 *
 * The servo callback runs at 1 kHz in the HD scheduler thread. Each tick it reads the stylus
 * state, takes this tick's force packet if the network thread delivered it in time, asks the
 * receiver for the force to render (the packet's, or the estimate when it is missing), checks
 * it (finite, within the device's nominal maximum) and commands it. In the slack after
 * rendering it prepares the next tick's estimate, so that a loss costs only the finish. The
 * main thread reads the loop's state with hdScheduleSynchronous (between two ticks) until the
 * callback has run TICKS ticks (default 2000), then stops the scheduler. Built here against
 * stubs/HD/hd.h; with OpenHaptics, include the SDK's HD/hd.h and link HD instead.
 *
 * The network side is out of scope: `packet_for_tick` stands for a lock-free single-producer
 * queue filled by the thread that receives the teleoperator's packets; here it synthesises a
 * contact force and drops a burst of 8 packets every 100 ticks. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <HD/hd.h>
#include <xhap.h>

typedef struct {
    xhap_receiver *rx;
    double max_force;
    unsigned long tick, ticks, lost, failures;
    int done;
} servo_state;

/* this tick's force packet (N) if it arrived before the deadline */
static int packet_for_tick(unsigned long tick, const double pos_m[3], double force[3]) {
    if (tick % 100 >= 92) return 0;                      /* a burst of losses */
    const double depth = pos_m[2] + 0.018;               /* a wall at z = -18 mm */
    force[0] = force[1] = 0.0;
    force[2] = depth < 0 ? -400.0 * depth : 0.0;         /* 400 N/m */
    return 1;
}

static HDCallbackCode HDCALLBACK servo(void *data) {
    servo_state *s = (servo_state *)data;
    HDdouble pos[3], vel[3], f[3], out[3], op[6];
    hdBeginFrame(hdGetCurrentDevice());
    hdGetDoublev(HD_CURRENT_POSITION, pos);
    hdGetDoublev(HD_CURRENT_VELOCITY, vel);
    for (int c = 0; c < 3; c++) op[c] = pos[c] * 1e-3, op[3 + c] = vel[c] * 1e-3; /* mm -> m */
    const int arrived = packet_for_tick(s->tick, op, f);
    if (xhap_step(s->rx, arrived ? f : NULL, op, out) != 0) { /* non-finite input */
        out[0] = out[1] = out[2] = 0.0;
        s->failures++;
    }
    double norm = 0;
    for (int c = 0; c < 3; c++) norm += out[c] * out[c];
    norm = sqrt(norm);
    if (!isfinite(norm)) {
        out[0] = out[1] = out[2] = 0.0;                   /* never command a non-finite force */
        s->failures++;
    } else if (norm > s->max_force) {
        for (int c = 0; c < 3; c++) out[c] *= s->max_force / norm;
    }
    hdSetDoublev(HD_CURRENT_FORCE, out);
    hdEndFrame(hdGetCurrentDevice());
    xhap_prepare_next(s->rx);                            /* the slack before the next tick */
    s->lost += !arrived;
    if (++s->tick < s->ticks) return HD_CALLBACK_CONTINUE;
    s->done = 1;
    return HD_CALLBACK_DONE;
}

static HDCallbackCode HDCALLBACK copy_state(void *data) { /* runs between two ticks */
    servo_state *const *pair = (servo_state *const *)data;
    *pair[1] = *pair[0];
    return HD_CALLBACK_DONE;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s BUNDLE [TICKS]\n", argv[0]);
        return 2;
    }
    xhap_error err;
    servo_state s = {xhap_open(argv[1], &err), 0, 0, argc > 2 ? strtoul(argv[2], NULL, 10) : 2000,
                     0, 0, 0};
    if (!s.rx) {
        fprintf(stderr, "xhap: %s\n", err.message);
        return 1;
    }
    HHD hd = hdInitDevice(HD_DEFAULT_DEVICE);
    HDErrorInfo e = hdGetError();
    if (HD_DEVICE_ERROR(e)) {
        fprintf(stderr, "no haptic device\n");
        xhap_close(s.rx);
        return 1;
    }
    hdGetDoublev(HD_NOMINAL_MAX_FORCE, &s.max_force);
    hdEnable(HD_FORCE_OUTPUT);
    HDSchedulerHandle h = hdScheduleAsynchronous(servo, &s, HD_MAX_SCHEDULER_PRIORITY);
    hdStartScheduler();
    servo_state snap;
    servo_state *pair[2] = {&s, &snap};
    do { /* the servo loop's state, read between two of its ticks */
        const struct timespec ten_ms = {0, 10000000};
        nanosleep(&ten_ms, NULL);
        hdScheduleSynchronous(copy_state, pair, HD_MIN_SCHEDULER_PRIORITY);
    } while (!snap.done);
    hdStopScheduler();
    hdUnschedule(h);
    hdDisableDevice(hd);
    xhap_info_t info;
    xhap_info(s.rx, &info);
    double last[3];
    hd_stub_force(last);
    printf("{\"model\":\"%s\",\"ticks\":%lu,\"lost\":%lu,\"received\":%llu,\"estimated\":%llu,"
           "\"zeros\":%llu,\"failures\":%lu,\"last_force_n\":[%.6f,%.6f,%.6f]}\n",
           info.model, s.tick, s.lost, (unsigned long long)info.received,
           (unsigned long long)info.estimated, (unsigned long long)info.zeros, s.failures,
           last[0], last[1], last[2]);
    xhap_close(s.rx);                                    /* after the scheduler has stopped */
    return 0;
}
