/* A stand-in for the part of OpenHaptics' HDAPI (HD/hd.h) that the example uses, so that it
 * compiles and runs without the SDK. The names, types and calling conventions follow the real
 * header; the "device" replays a scripted motion and the scheduler calls the servo callback a
 * fixed number of times instead of at 1 kHz forever. Not a simulation of a Phantom. */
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
#define HD_FORCE_OUTPUT 0x4000
#define HD_MAX_SCHEDULER_PRIORITY 0xFFFF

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
void hdStartScheduler(void);
void hdStopScheduler(void);
HDErrorInfo hdGetError(void);
#define HD_DEVICE_ERROR(error) ((error).errorCode != HD_SUCCESS)

/* the stub only: ticks the scheduler ran, the last force commanded */
unsigned long hd_stub_ticks(void);
void hd_stub_force(double out[3]);

#ifdef __cplusplus
}
#endif
#endif
