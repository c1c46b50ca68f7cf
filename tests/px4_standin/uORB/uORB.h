/* STAND-IN for PX4's uORB/uORB.h (arva-es tests; not PX4). */
#pragma once
struct orb_metadata { const char *o_name; };
typedef const struct orb_metadata *orb_id_t;
#define ORB_ID(name) (&__orb_##name)
#define ORB_DECLARE(name) extern const struct orb_metadata __orb_##name
