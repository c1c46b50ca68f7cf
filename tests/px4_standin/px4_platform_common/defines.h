/* STAND-IN for PX4's px4_platform_common/defines.h (arva-es tests; not PX4). */
#pragma once
#include <math.h>
#include <stdint.h>
#define PX4_OK 0
#define PX4_ERROR (-1)
#define __EXPORT __attribute__((visibility("default")))
#define PX4_ISFINITE(x) std::isfinite(x)
