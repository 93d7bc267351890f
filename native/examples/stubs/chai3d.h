// A stand-in for the part of CHAI3D (chai3d.h) that the example uses, so that it compiles and
// runs without the SDK: cVector3d, a haptic device handle with a scripted motion and its
// specifications, cThread (a real thread, as CHAI3D's), cPrecisionClock, cSleepMs. Names and
// signatures follow CHAI3D 3.x. Not a simulation of a device.
#ifndef CHAI3D_STUB_H
#define CHAI3D_STUB_H
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <thread>

namespace chai3d {

struct cVector3d {
    double v[3];
    cVector3d(double x = 0, double y = 0, double z = 0) : v{x, y, z} {}
    double x() const { return v[0]; }
    double y() const { return v[1]; }
    double z() const { return v[2]; }
    double length() const { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }
};

struct cHapticDeviceInfo {
    double m_maxLinearForce = 3.3; // N (a Phantom Omni's)
};

enum cThreadPriority { CTHREAD_PRIORITY_GRAPHICS, CTHREAD_PRIORITY_HAPTICS };

class cPrecisionClock {
    std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  public:
    void start(bool reset = false) { if (reset) t0 = std::chrono::steady_clock::now(); }
    double getCurrentTimeSeconds() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
};

inline void cSleepMs(unsigned int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

class cGenericHapticDevice {
    cPrecisionClock clock; // the scripted motion follows wall time
    mutable std::mutex m;
    cVector3d force;
  public:
    bool open() { clock.start(true); return true; }
    bool close() { return true; }
    bool calibrate() { return true; }
    cHapticDeviceInfo getSpecifications() const { return cHapticDeviceInfo(); }
    bool getPosition(cVector3d &p) { // m
        const double t = clock.getCurrentTimeSeconds(), w = 2 * 3.14159265358979 * 0.5;
        p = cVector3d(0.04 * std::sin(w * t), 0.01 * std::cos(w * t), -0.02 + 0.005 * std::sin(2 * w * t));
        return true;
    }
    bool getLinearVelocity(cVector3d &v) { // m/s
        const double t = clock.getCurrentTimeSeconds(), w = 2 * 3.14159265358979 * 0.5;
        v = cVector3d(0.04 * w * std::cos(w * t), -0.01 * w * std::sin(w * t), 0.01 * w * std::cos(2 * w * t));
        return true;
    }
    bool setForce(const cVector3d &f) { std::lock_guard<std::mutex> g(m); force = f; return true; }
    cVector3d lastForce() const { std::lock_guard<std::mutex> g(m); return force; } // stub only
};
typedef std::shared_ptr<cGenericHapticDevice> cGenericHapticDevicePtr;

class cThread {
    std::thread t;
  public:
    bool start(void (*fn)(void), cThreadPriority) { t = std::thread(fn); return true; }
    ~cThread() { if (t.joinable()) t.join(); }
};

} // namespace chai3d
#endif
