/* STAND-IN for PX4's drivers/drv_hrt.h (arva-es tests; not PX4). */
#pragma once
#include <stdint.h>
typedef uint64_t hrt_abstime;
hrt_abstime hrt_absolute_time(void);
namespace time_literals
{
constexpr hrt_abstime operator "" _s(unsigned long long seconds) { return hrt_abstime(seconds * 1000000ULL); }
constexpr hrt_abstime operator "" _ms(unsigned long long ms) { return hrt_abstime(ms * 1000ULL); }
constexpr hrt_abstime operator "" _us(unsigned long long us) { return hrt_abstime(us); }
}
