/* STAND-IN for PX4's px4_platform_common/module.h (arva-es tests; not PX4).  The CRTP
 * ModuleBase<T> of platforms/common/include/px4_platform_common/module.h at
 * PX4/PX4-Autopilot 126c8905b290f190a26ddc0330ae7eb0b8864b42: only the members modules use. */
#pragma once
#include <atomic>
#include <px4_platform_common/log.h>

template<class T>
class ModuleBase
{
public:
	ModuleBase() = default;
	virtual ~ModuleBase() = default;
	static int main(int argc, char *argv[]) { (void)argc; (void)argv; return T::print_usage(); }
	virtual int print_status() { return 0; }
	static bool is_running() { return _task_id != -1; }
protected:
	virtual void request_stop() { _task_should_exit.store(true); }
	bool should_exit() const { return _task_should_exit.load(); }
	static void exit_and_cleanup() { delete _object.load(); _object.store(nullptr); _task_id = -1; }
	static T *get_instance() { return _object.load(); }
	static std::atomic<T *> _object;
	static int _task_id;
	static constexpr const int task_id_is_work_queue = -2;
private:
	std::atomic<bool> _task_should_exit{false};
};

template<class T> std::atomic<T *> ModuleBase<T>::_object{nullptr};
template<class T> int ModuleBase<T>::_task_id = -1;

void PRINT_MODULE_DESCRIPTION(const char *description);
void PRINT_MODULE_USAGE_NAME(const char *executable_name, const char *category);
void PRINT_MODULE_USAGE_COMMAND_DESCR(const char *name, const char *description);
#define PRINT_MODULE_USAGE_COMMAND(name) PRINT_MODULE_USAGE_COMMAND_DESCR(name, NULL);
#define PRINT_MODULE_USAGE_DEFAULT_COMMANDS() \
	PRINT_MODULE_USAGE_COMMAND("stop"); \
	PRINT_MODULE_USAGE_COMMAND_DESCR("status", "print status info");
