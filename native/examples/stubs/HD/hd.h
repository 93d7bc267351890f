/* A stand-in for the part of OpenHaptics' HDAPI (HD/hd.h) that the example uses, so that it
 * compiles and runs without the SDK. The names, types and calling conventions follow the real
 * header; the "device" replays a scripted motion; the scheduler is a thread that runs the
 * asynchronous callbacks at 1 kHz (paced by the clock, at most HD_STUB_TICKS ticks, default
 * 100000) and runs a synchronous callback between two ticks, as OpenHaptics' does. Not a
 * simulation of a Phantom. */
#ifndef HD_STUB_H
#define HD_STUB_H

#ifdef __cplusplus
extern "C" {
#endif

typedef unsigned int HHD;
typedef unsigned int HDenum;
typedef unsigned int HDCallbackCode;
typedef unsigned long HDSchedulerHandle;
typedef double HDdouble;
typedef unsigned short HDushort;
typedef struct { HDenum errorCode; int internalErrorCode; HHD hHD; } HDErrorInfo;
#define HDCALLBACK
typedef HDCallbackCode(HDCALLBACK *HDSchedulerCallback)(void *pUserData);

#define HD_DEFAULT_DEVICE NULL
#define HD_INVALID_HANDLE 0xFFFFFFFFu
#define HD_SUCCESS 0x0000
#define HD_CALLBACK_DONE 0
#define HD_CALLBACK_CONTINUE 1
#define HD_CURRENT_POSITION 0x2050    /* mm */
#define HD_CURRENT_VELOCITY 0x2051    /* mm/s */
#define HD_CURRENT_FORCE 0x2700       /* N */
#define HD_NOMINAL_MAX_FORCE 0x2603   /* N */
#define HD_FORCE_OUTPUT 0x4000
#define HD_MAX_SCHEDULER_PRIORITY 0xFFFF
#define HD_MIN_SCHEDULER_PRIORITY 0

HHD hdInitDevice(const char *pConfigName);
void hdDisableDevice(HHD hHD);
void hdEnable(HDenum cap);
void hdBeginFrame(HHD hHD);
void hdEndFrame(HHD hHD);
void hdGetDoublev(HDenum pname, HDdouble *params);
void hdSetDoublev(HDenum pname, const HDdouble *params);
HHD hdGetCurrentDevice(void);
HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback pCallback, void *pUserData,
                                         HDushort nPriority);
void hdUnschedule(HDSchedulerHandle hHandle);
/* runs pCallback once in the scheduler thread, between two ticks; returns when it is done */
void hdScheduleSynchronous(HDSchedulerCallback pCallback, void *pUserData, HDushort nPriority);
void hdStartScheduler(void);
void hdStopScheduler(void);
HDErrorInfo hdGetError(void);
#define HD_DEVICE_ERROR(error) ((error).errorCode != HD_SUCCESS)

/* the stub only: the last force commanded */
void hd_stub_force(double out[3]);

#ifdef __cplusplus
}
#endif
#endif
