/* STAND-IN for PX4's uORB/Publication.hpp (arva-es tests; not PX4). */
#pragma once
#include <uORB/uORB.h>
namespace uORB
{
template<typename T>
class Publication
{
public:
	explicit Publication(const orb_metadata *meta) : _meta(meta) {}
	bool advertise() { return true; }
	bool publish(const T &data) { (void)data; return true; }
private:
	const orb_metadata *_meta;
};
}
