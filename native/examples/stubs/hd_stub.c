/* The stand-in HDAPI of HD/hd.h: a scripted stylus motion and a scheduler that runs the
 * asynchronous callbacks for a fixed number of ticks (HD_STUB_TICKS, default 2000). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "HD/hd.h"

#define MAXCB 8
static struct { HDSchedulerCallback cb; void *data; int live; } cbs[MAXCB];
static unsigned long tick;
static double force[3];

HHD hdInitDevice(const char *name) { (void)name; return 1; }
void hdDisableDevice(HHD h) { (void)h; }
void hdEnable(HDenum cap) { (void)cap; }
void hdBeginFrame(HHD h) { (void)h; }
void hdEndFrame(HHD h) { (void)h; }
HHD hdGetCurrentDevice(void) { return 1; }
HDErrorInfo hdGetError(void) { HDErrorInfo e = {HD_SUCCESS, 0, 1}; return e; }

void hdGetDoublev(HDenum p, HDdouble *v) {
    const double t = tick * 1e-3, w = 2 * 3.14159265358979 * 0.5; /* 0.5 Hz strokes */
    if (p == HD_CURRENT_POSITION) { /* mm */
        v[0] = 40 * sin(w * t), v[1] = 10 * cos(w * t), v[2] = -20 + 5 * sin(2 * w * t);
    } else if (p == HD_CURRENT_VELOCITY) { /* mm/s */
        v[0] = 40 * w * cos(w * t), v[1] = -10 * w * sin(w * t), v[2] = 10 * w * cos(2 * w * t);
    } else if (p == HD_CURRENT_FORCE) {
        memcpy(v, force, sizeof force);
    }
}

void hdSetDoublev(HDenum p, const HDdouble *v) {
    if (p == HD_CURRENT_FORCE) memcpy(force, v, sizeof force);
}

HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void *data, HDushort prio) {
    (void)prio;
    for (int i = 0; i < MAXCB; i++)
        if (!cbs[i].live) {
            cbs[i].cb = cb, cbs[i].data = data, cbs[i].live = 1;
            return (HDSchedulerHandle)i;
        }
    return HD_INVALID_HANDLE;
}

void hdUnschedule(HDSchedulerHandle h) {
    if (h < MAXCB) cbs[h].live = 0;
}

void hdStartScheduler(void) { /* the real one runs a 1 kHz thread; here: N ticks, at once */
    const char *env = getenv("HD_STUB_TICKS");
    const unsigned long n = env ? strtoul(env, NULL, 10) : 2000;
    for (tick = 0; tick < n; tick++)
        for (int i = 0; i < MAXCB; i++)
            if (cbs[i].live && cbs[i].cb(cbs[i].data) == HD_CALLBACK_DONE) cbs[i].live = 0;
}

void hdStopScheduler(void) {}
unsigned long hd_stub_ticks(void) { return tick; }
void hd_stub_force(double out[3]) { memcpy(out, force, sizeof force); }
