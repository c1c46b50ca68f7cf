/* STAND-IN for PX4's px4_platform_common/module_base.h (arva-es tests; not PX4).
 *
 * Mirrors the declarations of the non-template, descriptor-based ModuleBase in
 * platforms/common/include/px4_platform_common/module_base.h at PX4/PX4-Autopilot
 * 6e035898dd3572f13b7e47c97c01be3b8e162857 (the same API, minus get_instance<T>, is in
 * 780e4b99bca952c1e55e60661a93b6ed2f77d402); the definitions live in PX4's
 * platforms/common/module_base.cpp (read at 864f6438bc8e345684b40fddb3b1ec7984dd0546) and are
 * not needed for a -fsyntax-only check.  Written from that reading, not copied. */
#pragma once
#include <stdbool.h>
#include <stdint.h>
#include <px4_platform_common/atomic.h>
#include <px4_platform_common/log.h>

class ModuleBase
{
public:
	/** One per module type: its static entry points and the running object / task id. */
	struct Descriptor {
		Descriptor(int (*ts)(int, char **), int (*cc)(int, char **), int (*pu)(const char *))
			: task_spawn(ts), custom_command(cc), print_usage(pu) {}

		int (*task_spawn)(int argc, char *argv[]);
		int (*custom_command)(int argc, char *argv[]);
		int (*print_usage)(const char *reason);
		px4::atomic<ModuleBase *> object{nullptr};
		int task_id{-1};
	};

	ModuleBase() = default;
	virtual ~ModuleBase() = default;

	static int main(Descriptor &desc, int argc, char *argv[]);
	static int start_command(Descriptor &desc, int argc, char *argv[]);
	static int stop_command(Descriptor &desc);
	static int status_command(Descriptor &desc);
	static void exit_and_cleanup(Descriptor &desc);
	static bool is_running(const Descriptor &desc) { return desc.task_id != -1; }
	static int wait_until_running(Descriptor &desc, int timeout_ms = 1000);

	using instantiate_fn = ModuleBase * (*)(int argc, char *argv[]);
	static int run_trampoline_impl(Descriptor &desc, instantiate_fn instantiate, int argc, char *argv[]);

	virtual void run() {}
	virtual int print_status();
	virtual void request_stop() { _task_should_exit.store(true); }
	bool should_exit() const { return _task_should_exit.load(); }

	template<typename T>
	static T *get_instance(Descriptor &desc) { return static_cast<T *>(desc.object.load()); }

	static constexpr int task_id_is_work_queue = -2;

protected:
	px4::atomic_bool _task_should_exit{false};
};

extern "C" {
void PRINT_MODULE_DESCRIPTION(const char *description);
void PRINT_MODULE_USAGE_NAME(const char *executable_name, const char *category);
void PRINT_MODULE_USAGE_COMMAND_DESCR(const char *name, const char *description);
}
#define PRINT_MODULE_USAGE_COMMAND(name) PRINT_MODULE_USAGE_COMMAND_DESCR(name, NULL);
#define PRINT_MODULE_USAGE_DEFAULT_COMMANDS() \
	PRINT_MODULE_USAGE_COMMAND("stop"); \
	PRINT_MODULE_USAGE_COMMAND_DESCR("status", "print status info");
