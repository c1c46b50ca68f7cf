/* STAND-IN for PX4's generated uORB/topics/vehicle_thrust_setpoint.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/VehicleThrustSetpoint.msg @ 014866564299bf6818138f8591403a208571f100. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_thrust_setpoint_s {
	uint64_t timestamp;
	uint64_t timestamp_sample;
	float xyz[3];
};
ORB_DECLARE(vehicle_thrust_setpoint);
