/* STAND-IN for PX4's px4_platform_common/px4_work_queue/ScheduledWorkItem.hpp (arva-es tests; not PX4). */
#pragma once
#include <stdint.h>

namespace px4
{
struct wq_config_t { const char *name; uint16_t stacksize; int8_t relative_priority; };
namespace wq_configurations
{
static constexpr wq_config_t rate_ctrl{"wq:rate_ctrl", 3150, 0};
static constexpr wq_config_t nav_and_controllers{"wq:nav_and_controllers", 2240, -13};
}

class ScheduledWorkItem
{
public:
	ScheduledWorkItem(const char *name, const wq_config_t &config) { (void)name; (void)config; }
	virtual ~ScheduledWorkItem() = default;
	void ScheduleOnInterval(uint32_t interval_us, uint32_t delay_us = 0) { (void)interval_us; (void)delay_us; }
	void ScheduleClear() {}
protected:
	virtual void Run() = 0;
};
} // namespace px4
