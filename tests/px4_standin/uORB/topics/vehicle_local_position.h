/* STAND-IN for PX4's generated uORB/topics/vehicle_local_position.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/VehicleLocalPosition.msg @ 15c4f0887da95b50c9b17e2a64dabe42dbd7a683. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_local_position_s {
	uint64_t timestamp;
	uint64_t timestamp_sample;
	bool xy_valid;
	bool z_valid;
	bool v_xy_valid;
	bool v_z_valid;
	float x;
	float y;
	float z;
	float vx;
	float vy;
	float vz;
};
ORB_DECLARE(vehicle_local_position);
