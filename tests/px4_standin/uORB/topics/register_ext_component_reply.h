/* STAND-IN for PX4's generated uORB/topics/register_ext_component_reply.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/RegisterExtComponentReply.msg @ 50c90af6ff841e0e7c65e9ba527d1ebde7439643. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct register_ext_component_reply_s {
	uint64_t timestamp;
	uint64_t request_id;
	char name[25];
	uint16_t px4_ros2_api_version;
	bool success;
	int8_t arming_check_id;
	int8_t mode_id;
	int8_t mode_executor_id;
	bool not_user_selectable;
};
ORB_DECLARE(register_ext_component_reply);
