// A stand-in for the part of CHAI3D (chai3d.h) that the example uses, so that it compiles and
// runs without the SDK: cVector3d, a haptic device handle with a scripted motion, cThread
// with the haptics priority, cPrecisionClock. Names and signatures follow CHAI3D 3.x; the
// "thread" runs the function on the caller's thread. Not a simulation of a device.
#ifndef CHAI3D_STUB_H
#define CHAI3D_STUB_H
#include <chrono>
#include <cmath>
#include <memory>

namespace chai3d {

struct cVector3d {
    double v[3];
    cVector3d(double x = 0, double y = 0, double z = 0) : v{x, y, z} {}
    double x() const { return v[0]; }
    double y() const { return v[1]; }
    double z() const { return v[2]; }
    double operator()(int i) const { return v[i]; }
};

enum cThreadPriority { CTHREAD_PRIORITY_GRAPHICS, CTHREAD_PRIORITY_HAPTICS };

class cGenericHapticDevice {
  public:
    unsigned long ticks = 0;
    cVector3d force;
    bool open() { return true; }
    bool close() { return true; }
    bool calibrate() { return true; }
    bool getPosition(cVector3d &p) { // m
        const double t = ticks * 1e-3, w = 2 * 3.14159265358979 * 0.5;
        p = cVector3d(0.04 * std::sin(w * t), 0.01 * std::cos(w * t), -0.02 + 0.005 * std::sin(2 * w * t));
        return true;
    }
    bool getLinearVelocity(cVector3d &v) { // m/s
        const double t = ticks * 1e-3, w = 2 * 3.14159265358979 * 0.5;
        v = cVector3d(0.04 * w * std::cos(w * t), -0.01 * w * std::sin(w * t), 0.01 * w * std::cos(2 * w * t));
        return true;
    }
    bool setForce(const cVector3d &f) {
        force = f;
        ticks++;
        return true;
    }
};
typedef std::shared_ptr<cGenericHapticDevice> cGenericHapticDevicePtr;

class cThread {
  public:
    bool start(void (*fn)(void), cThreadPriority) { // the real one starts a thread
        fn();
        return true;
    }
};

class cPrecisionClock {
    std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  public:
    void start(bool reset = false) { if (reset) t0 = std::chrono::steady_clock::now(); }
    double getCurrentTimeSeconds() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
};

} // namespace chai3d
#endif
