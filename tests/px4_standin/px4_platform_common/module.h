/* STAND-IN for PX4's px4_platform_common/module.h (arva-es tests; not PX4).
 *
 * PX4 modules on main include <px4_platform_common/module.h> and use the descriptor-based
 * ModuleBase (e.g. src/modules/sensors/sensors.cpp: `ModuleBase::Descriptor Sensors::desc{...}`,
 * `exit_and_cleanup(desc)`, `ModuleBase::main(Sensors::desc, argc, argv)`).  That class is
 * declared in module_base.h (see the stand-in there for the PX4 file and commit it mirrors).
 * The module.h stored in the search index (PX4/PX4-Autopilot
 * 8ab295e86874bd16b8900cb971bda5b28a7b482a) is still the older CRTP ModuleBase<T>; a module.h
 * with the descriptor form was not available to read, so this stand-in assumes, from the
 * converted modules that include only module.h, that module.h provides module_base.h. */
#pragma once
#include <px4_platform_common/module_base.h>
