/* STAND-IN for PX4's generated uORB/topics/vehicle_attitude.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/VehicleAttitude.msg @ 15c4f0887da95b50c9b17e2a64dabe42dbd7a683. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_attitude_s {
	uint64_t timestamp;
	uint64_t timestamp_sample;
	float q[4];
	float delta_q_reset[4];
	uint8_t quat_reset_counter;
};
ORB_DECLARE(vehicle_attitude);
