/* STAND-IN for PX4's generated uORB/topics/register_ext_component_request.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/RegisterExtComponentRequest.msg @ 3873b5f943fcbae39e5a318146084b2208671011. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct register_ext_component_request_s {
	uint64_t timestamp;
	uint64_t request_id;
	char name[25];
	uint16_t px4_ros2_api_version;
	bool register_arming_check;
	bool register_mode;
	bool register_mode_executor;
	bool enable_replace_internal_mode;
	uint8_t replace_internal_mode;
	bool activate_mode_immediately;
	bool not_user_selectable;
	static constexpr uint16_t LATEST_PX4_ROS2_API_VERSION = 1;
};
ORB_DECLARE(register_ext_component_request);
