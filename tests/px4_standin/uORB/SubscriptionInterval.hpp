/* STAND-IN for PX4's uORB/SubscriptionInterval.hpp (arva-es tests; not PX4). */
#pragma once
#include <stdint.h>
#include <uORB/Subscription.hpp>
namespace uORB
{
class SubscriptionInterval : public Subscription
{
public:
	SubscriptionInterval(const orb_metadata *meta, uint32_t interval_us = 0, uint8_t instance = 0)
		: Subscription(meta, instance) { (void)interval_us; }
};
}
