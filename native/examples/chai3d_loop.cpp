// libxhap in a CHAI3D haptics thread (the operator side of a teleoperation link).
//
//   xhap-example-chai3d BUNDLE
//
// CHAI3D applications run `updateHaptics` in a thread started with CTHREAD_PRIORITY_HAPTICS;
// each pass reads the device, computes a force and sends it. Here the force is the remote
// robot's, carried by packets that may be lost: libxhap renders the packet's force when it
// arrived and its estimate otherwise, and prepares the next estimate in the slack. Built here
// against stubs/chai3d.h; with CHAI3D, include the SDK's chai3d.h and link chai3d instead.
// `packet_for_tick` stands for the queue that the network thread fills (see the OpenHaptics
// example).
#include <cstdio>

#include <chai3d.h>
#include <xhap.h>

using namespace chai3d;

static cGenericHapticDevicePtr hapticDevice;
static xhap_receiver *receiver = nullptr;
static unsigned long ticks = 0, lost = 0;
static const unsigned long TICKS = 2000;

static bool packet_for_tick(unsigned long tick, const double pos[3], double force[3]) {
    if (tick % 100 >= 92) return false;             // a burst of 8 losses every 100 ticks
    const double depth = pos[2] + 0.018;            // a wall at z = -18 mm, 400 N/m
    force[0] = force[1] = 0.0;
    force[2] = depth < 0 ? -400.0 * depth : 0.0;
    return true;
}

static void updateHaptics(void) {
    while (ticks < TICKS) {                         // CHAI3D: while (simulationRunning)
        cVector3d p, v;
        hapticDevice->getPosition(p);
        hapticDevice->getLinearVelocity(v);
        const double op[6] = {p.x(), p.y(), p.z(), v.x(), v.y(), v.z()};
        double f[3], out[3] = {0, 0, 0};
        const bool arrived = packet_for_tick(ticks, op, f);
        if (xhap_step(receiver, arrived ? f : nullptr, op, out) != 0) out[0] = out[1] = out[2] = 0;
        hapticDevice->setForce(cVector3d(out[0], out[1], out[2]));
        xhap_prepare_next(receiver);                // in the slack before the next pass
        lost += !arrived;
        ticks++;
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s BUNDLE\n", argv[0]);
        return 2;
    }
    xhap_error err;
    receiver = xhap_open(argv[1], &err);
    if (!receiver) {
        std::fprintf(stderr, "xhap: %s\n", err.message);
        return 1;
    }
    hapticDevice = std::make_shared<cGenericHapticDevice>();
    hapticDevice->open();
    hapticDevice->calibrate();
    cThread hapticsThread;
    hapticsThread.start(updateHaptics, CTHREAD_PRIORITY_HAPTICS);
    xhap_info_t info;
    xhap_info(receiver, &info);
    std::printf("{\"model\":\"%s\",\"ticks\":%lu,\"lost\":%lu,\"estimated\":%llu,"
                "\"last_force_n\":[%.6f,%.6f,%.6f]}\n", info.model, ticks, lost,
                (unsigned long long)info.estimated, hapticDevice->force.x(),
                hapticDevice->force.y(), hapticDevice->force.z());
    hapticDevice->close();
    xhap_close(receiver);
    return 0;
}
