/* STAND-IN for PX4's generated uORB/topics/vehicle_control_mode.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/VehicleControlMode.msg @ 10f431b7f55657050f96a5dccedd059dcb71fbea (TOPICS vehicle_control_mode config_control_setpoints). */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct vehicle_control_mode_s {
	uint64_t timestamp;
	bool flag_armed;
	bool flag_multicopter_position_control_enabled;
	bool flag_control_manual_enabled;
	bool flag_control_auto_enabled;
	bool flag_control_offboard_enabled;
	bool flag_control_position_enabled;
	bool flag_control_velocity_enabled;
	bool flag_control_altitude_enabled;
	bool flag_control_climb_rate_enabled;
	bool flag_control_acceleration_enabled;
	bool flag_control_attitude_enabled;
	bool flag_control_rates_enabled;
	bool flag_control_allocation_enabled;
	bool flag_control_termination_enabled;
	uint8_t source_id;
};
ORB_DECLARE(vehicle_control_mode);
ORB_DECLARE(config_control_setpoints);
