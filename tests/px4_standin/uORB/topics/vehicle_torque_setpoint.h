/* STAND-IN for PX4's generated uORB/topics/vehicle_torque_setpoint.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/VehicleTorqueSetpoint.msg @ 2d527337b8a3b3ee5d477b52753785d07b0793df. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_torque_setpoint_s {
	uint64_t timestamp;
	uint64_t timestamp_sample;
	float xyz[3];
};
ORB_DECLARE(vehicle_torque_setpoint);
