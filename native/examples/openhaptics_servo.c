/* libxhap in an OpenHaptics HDAPI servo loop (the operator side of a teleoperation link).
 *
 *   xhap-example-openhaptics BUNDLE
 *
 * The servo callback runs at 1 kHz in the HD scheduler thread. Each tick it reads the stylus
 * state, takes this tick's force packet if the network thread delivered it in time, asks the
 * receiver for the force to render (the packet's, or the estimate when it is missing), and
 * commands it. In the slack after rendering it prepares the next tick's estimate, so that a
 * loss costs only the finish. Built here against stubs/HD/hd.h; with OpenHaptics, include the
 * SDK's HD/hd.h and link HD instead.
 *
 * The network side is out of scope: `packet_for_tick` stands for a lock-free single-producer
 * queue filled by the thread that receives the teleoperator's packets; here it synthesises a
 * contact force and drops a burst of 8 packets every 100 ticks. */
#include <stdio.h>
#include <string.h>

#include <HD/hd.h>
#include <xhap.h>

typedef struct {
    xhap_receiver *rx;
    unsigned long tick, lost, failures;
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
    hdSetDoublev(HD_CURRENT_FORCE, out);
    hdEndFrame(hdGetCurrentDevice());
    xhap_prepare_next(s->rx);                            /* the slack before the next tick */
    s->lost += !arrived;
    s->tick++;
    return HD_CALLBACK_CONTINUE;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s BUNDLE\n", argv[0]);
        return 2;
    }
    xhap_error err;
    servo_state s = {xhap_open(argv[1], &err), 0, 0, 0};
    if (!s.rx) {
        fprintf(stderr, "xhap: %s\n", err.message);
        return 1;
    }
    HHD hd = hdInitDevice(HD_DEFAULT_DEVICE);
    HDErrorInfo e = hdGetError();
    if (HD_DEVICE_ERROR(e)) {
        fprintf(stderr, "no haptic device\n");
        return 1;
    }
    hdEnable(HD_FORCE_OUTPUT);
    HDSchedulerHandle h = hdScheduleAsynchronous(servo, &s, HD_MAX_SCHEDULER_PRIORITY);
    hdStartScheduler();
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
    xhap_close(s.rx);
    return 0;
}
