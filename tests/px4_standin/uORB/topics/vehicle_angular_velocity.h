/* STAND-IN for PX4's generated uORB/topics/vehicle_angular_velocity.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/VehicleAngularVelocity.msg @ 0b8496ec0950ba769599fd2f4e2ff29a060223cf. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_angular_velocity_s {
	uint64_t timestamp;
	uint64_t timestamp_sample;
	float xyz[3];
	float xyz_derivative[3];
};
ORB_DECLARE(vehicle_angular_velocity);
