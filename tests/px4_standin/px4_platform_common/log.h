/* STAND-IN for PX4's px4_platform_common/log.h (arva-es tests; not PX4). */
#pragma once
#include <stdio.h>
#define PX4_INFO(...) ((void)printf(__VA_ARGS__))
#define PX4_WARN(...) ((void)printf(__VA_ARGS__))
#define PX4_ERR(...) ((void)printf(__VA_ARGS__))
