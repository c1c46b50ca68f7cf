/* STAND-IN for PX4's px4_platform_common/atomic.h (arva-es tests; not PX4).  px4::atomic<T>
 * and px4::atomic_bool as used by ModuleBase::Descriptor (load/store only). */
#pragma once
#include <atomic>

namespace px4
{
template<class T>
using atomic = std::atomic<T>;
using atomic_bool = std::atomic<bool>;
}
