/* STAND-IN for PX4's generated uORB/topics/unregister_ext_component.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/UnregisterExtComponent.msg @ 1e944a5a8cc08b2bd95dc978ce006eb5a1980128. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct unregister_ext_component_s {
	uint64_t timestamp;
	char name[25];
	int8_t arming_check_id;
	int8_t mode_id;
	int8_t mode_executor_id;
};
ORB_DECLARE(unregister_ext_component);
