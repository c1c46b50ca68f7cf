/* STAND-IN for PX4's generated uORB/topics/arming_check_request.h (arva-es tests; not PX4).
 * Fields used by the module, names and types from PX4/PX4-Autopilot msg/versioned/ArmingCheckRequest.msg @ 0e7ff686c60903dcbbe7ae544ff2431441fcf216. */
#pragma once
#include <stdint.h>
#include <uORB/uORB.h>
struct arming_check_request_s {
	uint64_t timestamp;
	uint8_t request_id;
};
ORB_DECLARE(arming_check_request);
