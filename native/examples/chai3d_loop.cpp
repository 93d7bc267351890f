// libxhap in a CHAI3D haptics thread (the operator side of a teleoperation link).
//
//   xhap-example-chai3d BUNDLE [TICKS]
//
// CHAI3D applications run `updateHaptics` in a thread started with CTHREAD_PRIORITY_HAPTICS;
// each pass reads the device, computes a force and sends it. Here the force is the remote
// robot's, carried by 1 kHz packets that may be lost: the loop is paced to the packet period
// (a CHAI3D loop is free-running, often several kHz; libxhap takes one step per packet tick),
// renders the packet's force when it arrived and libxhap's estimate otherwise (checked: finite,
// within the device's maximum force), and prepares the next estimate in the slack. The main
// thread waits for the haptics thread to finish before it closes the device and the receiver.
// Built here against stubs/chai3d.h; with CHAI3D, include the SDK's chai3d.h and link chai3d.
// `packet_for_tick` stands for the queue that the network thread fills (see the OpenHaptics
// example).
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <chai3d.h>
#include <xhap.h>

using namespace chai3d;

static cGenericHapticDevicePtr hapticDevice;
static xhap_receiver *receiver = nullptr;
static unsigned long TICKS = 2000;
static std::atomic<bool> simulationRunning(true), simulationFinished(false);
static std::atomic<unsigned long> ticks(0), lost(0);

static bool packet_for_tick(unsigned long tick, const double pos[3], double force[3]) {
    if (tick % 100 >= 92) return false;             // a burst of 8 losses every 100 ticks
    const double depth = pos[2] + 0.018;            // a wall at z = -18 mm, 400 N/m
    force[0] = force[1] = 0.0;
    force[2] = depth < 0 ? -400.0 * depth : 0.0;
    return true;
}

static void updateHaptics(void) {
    const double maxForce = hapticDevice->getSpecifications().m_maxLinearForce;
    cPrecisionClock clock;
    clock.start(true);
    unsigned long tick = 0;
    while (simulationRunning && tick < TICKS) {
        while (clock.getCurrentTimeSeconds() < tick * 1e-3) {
        } // the next 1 ms packet tick (a haptics thread spins; it owns its core)
        cVector3d p, v;
        hapticDevice->getPosition(p);
        hapticDevice->getLinearVelocity(v);
        const double op[6] = {p.x(), p.y(), p.z(), v.x(), v.y(), v.z()};
        double f[3], out[3] = {0, 0, 0};
        const bool arrived = packet_for_tick(tick, op, f);
        if (xhap_step(receiver, arrived ? f : nullptr, op, out) != 0) out[0] = out[1] = out[2] = 0;
        cVector3d force(out[0], out[1], out[2]);
        const double norm = force.length();
        if (!std::isfinite(norm)) force = cVector3d(0, 0, 0);  // never send a non-finite force
        else if (norm > maxForce) force = cVector3d(out[0] * maxForce / norm, out[1] * maxForce / norm, out[2] * maxForce / norm);
        hapticDevice->setForce(force);
        xhap_prepare_next(receiver);                // in the slack before the next tick
        lost += !arrived;
        ticks = ++tick;
    }
    simulationFinished = true;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        std::fprintf(stderr, "usage: %s BUNDLE [TICKS]\n", argv[0]);
        return 2;
    }
    if (argc > 2) TICKS = std::strtoul(argv[2], nullptr, 10);
    xhap_error err;
    receiver = xhap_open(argv[1], &err);
    if (!receiver) {
        std::fprintf(stderr, "xhap: %s\n", err.message);
        return 1;
    }
    hapticDevice = std::make_shared<cGenericHapticDevice>();
    hapticDevice->open();
    hapticDevice->calibrate();
    {
        cThread hapticsThread;
        hapticsThread.start(updateHaptics, CTHREAD_PRIORITY_HAPTICS);
        while (!simulationFinished) cSleepMs(10);   // CHAI3D: the graphics loop runs here
    }                                               // the haptics thread has returned
    xhap_info_t info;
    xhap_info(receiver, &info);
    const cVector3d last = hapticDevice->lastForce();
    std::printf("{\"model\":\"%s\",\"ticks\":%lu,\"lost\":%lu,\"estimated\":%llu,"
                "\"last_force_n\":[%.6f,%.6f,%.6f]}\n", info.model, ticks.load(), lost.load(),
                (unsigned long long)info.estimated, last.x(), last.y(), last.z());
    hapticDevice->close();
    xhap_close(receiver);                           // only after the haptics thread is done
    return 0;
}
