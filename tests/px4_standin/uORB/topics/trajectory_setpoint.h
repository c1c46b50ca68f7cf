/* STAND-IN for PX4's generated uORB/topics/trajectory_setpoint.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/TrajectorySetpoint.msg @ 1009c6e1969d809abecbe71b306d892678038c83. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct trajectory_setpoint_s {
	uint64_t timestamp;
	float position[3];
	float velocity[3];
	float acceleration[3];
	float jerk[3];
	float yaw;
	float yawspeed;
};
ORB_DECLARE(trajectory_setpoint);
