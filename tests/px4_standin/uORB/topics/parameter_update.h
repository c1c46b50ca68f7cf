/* STAND-IN for PX4's generated uORB/topics/parameter_update.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/ParameterUpdate.msg (timestamp only). */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct parameter_update_s {
	uint64_t timestamp;
};
ORB_DECLARE(parameter_update);
