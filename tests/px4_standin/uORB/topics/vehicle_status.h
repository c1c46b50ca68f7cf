/* STAND-IN for PX4's generated uORB/topics/vehicle_status.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/VehicleStatus.msg @ 01a65bfcf63df1aa30bf7354d1b01c6048ee17c6. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_status_s {
	uint64_t timestamp;
	uint8_t arming_state;
	uint8_t nav_state;
	static constexpr uint8_t ARMING_STATE_DISARMED = 1;
	static constexpr uint8_t ARMING_STATE_ARMED = 2;
};
ORB_DECLARE(vehicle_status);
