/* STAND-IN for PX4's generated uORB/topics/arming_check_reply.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/ArmingCheckReply.msg @ 07a94e8e6e0c14e65e6cc81ccabb663553eb8063. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct arming_check_reply_s {
	uint64_t timestamp;
	uint8_t request_id;
	uint8_t registration_id;
	uint8_t health_component_index;
	bool health_component_is_present;
	bool health_component_warning;
	bool health_component_error;
	bool can_arm_and_run;
	uint8_t num_events;
	bool mode_req_angular_velocity;
	bool mode_req_attitude;
	bool mode_req_local_alt;
	bool mode_req_local_position;
	bool mode_req_local_position_relaxed;
	bool mode_req_global_position;
	bool mode_req_global_position_relaxed;
	bool mode_req_mission;
	bool mode_req_home_position;
	bool mode_req_prevent_arming;
	bool mode_req_manual_control;
	static constexpr uint8_t HEALTH_COMPONENT_INDEX_NONE = 0;
};
ORB_DECLARE(arming_check_reply);
