/* STAND-IN for PX4's uORB/Subscription.hpp (arva-es tests; not PX4). */
#pragma once
#include <uORB/uORB.h>
namespace uORB
{
class Subscription
{
public:
	explicit Subscription(const orb_metadata *meta, uint8_t instance = 0) : _meta(meta) { (void)instance; }
	bool updated() { return false; }
	bool update(void *dst) { (void)dst; return false; }
	bool copy(void *dst) { (void)dst; return false; }
protected:
	const orb_metadata *_meta;
};
}
