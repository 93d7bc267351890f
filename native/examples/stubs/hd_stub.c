/* The stand-in HDAPI of HD/hd.h: a scripted stylus motion and a scheduler thread that runs the
 * asynchronous callbacks at 1 kHz (clock_nanosleep to absolute deadlines) and the synchronous
 * ones between two ticks, under one mutex (the guarantee OpenHaptics gives). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "HD/hd.h"

#define MAXCB 8
static struct { HDSchedulerCallback cb; void *data; int live; } cbs[MAXCB];
static unsigned long tick; /* ticks run; read by the callbacks (their thread) only */
static double force[3];
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_t thread;
static int running, stop;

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
    } else if (p == HD_NOMINAL_MAX_FORCE) {
        v[0] = 3.3; /* a Phantom Omni's */
    }
}

void hdSetDoublev(HDenum p, const HDdouble *v) {
    if (p == HD_CURRENT_FORCE) memcpy(force, v, sizeof force);
}

HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void *data, HDushort prio) {
    (void)prio;
    pthread_mutex_lock(&lock);
    HDSchedulerHandle h = HD_INVALID_HANDLE;
    for (int i = 0; i < MAXCB && h == HD_INVALID_HANDLE; i++)
        if (!cbs[i].live) cbs[i].cb = cb, cbs[i].data = data, cbs[i].live = 1, h = i;
    pthread_mutex_unlock(&lock);
    return h;
}

void hdUnschedule(HDSchedulerHandle h) {
    pthread_mutex_lock(&lock);
    if (h < MAXCB) cbs[h].live = 0;
    pthread_mutex_unlock(&lock);
}

void hdScheduleSynchronous(HDSchedulerCallback cb, void *data, HDushort prio) {
    (void)prio;
    pthread_mutex_lock(&lock); /* between two ticks */
    cb(data);
    pthread_mutex_unlock(&lock);
}

static void *scheduler(void *arg) {
    (void)arg;
    const char *env = getenv("HD_STUB_TICKS");
    const unsigned long n = env ? strtoul(env, NULL, 10) : 100000;
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (;;) {
        pthread_mutex_lock(&lock);
        if (stop || tick >= n) {
            pthread_mutex_unlock(&lock);
            break;
        }
        for (int i = 0; i < MAXCB; i++)
            if (cbs[i].live && cbs[i].cb(cbs[i].data) == HD_CALLBACK_DONE) cbs[i].live = 0;
        tick++;
        pthread_mutex_unlock(&lock);
        next.tv_nsec += 1000000; /* the next 1 ms tick */
        if (next.tv_nsec >= 1000000000) next.tv_sec++, next.tv_nsec -= 1000000000;
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    }
    return NULL;
}

void hdStartScheduler(void) {
    if (!running) running = !pthread_create(&thread, NULL, scheduler, NULL);
}

void hdStopScheduler(void) {
    if (!running) return;
    pthread_mutex_lock(&lock);
    stop = 1;
    pthread_mutex_unlock(&lock);
    pthread_join(thread, NULL);
    running = 0;
}

void hd_stub_force(double out[3]) {
    pthread_mutex_lock(&lock);
    memcpy(out, force, sizeof force);
    pthread_mutex_unlock(&lock);
}
