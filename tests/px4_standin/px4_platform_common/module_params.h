/* STAND-IN for PX4's px4_platform_common/module_params.h and px4_platform_common/param.h
 * (arva-es tests; not PX4).  px4::params comes from px4_parameters_standin.hpp, which the
 * tests generate from the module's module.yaml as PX4's build does. */
#pragma once
#include <stdint.h>
#include <px4_parameters_standin.hpp>

class ModuleParams
{
public:
	explicit ModuleParams(ModuleParams *parent) { (void)parent; }
	virtual ~ModuleParams() = default;
protected:
	void updateParams() {}
};

template<px4::params p> class ParamFloat { public: float get() const { return _v; } private: float _v{0.f}; };
template<px4::params p> class ParamInt { public: int32_t get() const { return _v; } private: int32_t _v{0}; };
template<px4::params p> class ParamBool { public: bool get() const { return _v; } private: bool _v{false}; };

/* DEFINE_PARAMETERS((Type) name, ...) declares one member per argument, as PX4's does. */
#define ARVA_STANDIN_DEPAREN(X) ARVA_STANDIN_ESC(ARVA_STANDIN_ISH X)
#define ARVA_STANDIN_ISH(...) ARVA_STANDIN_ISH __VA_ARGS__
#define ARVA_STANDIN_ESC(...) ARVA_STANDIN_ESC_(__VA_ARGS__)
#define ARVA_STANDIN_ESC_(...) ARVA_STANDIN_VAN ## __VA_ARGS__
#define ARVA_STANDIN_VANARVA_STANDIN_ISH
#define ARVA_STANDIN_M(X) ARVA_STANDIN_DEPAREN(X);
#define ARVA_STANDIN_E1(a) ARVA_STANDIN_M(a)
#define ARVA_STANDIN_E2(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E1(__VA_ARGS__)
#define ARVA_STANDIN_E3(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E2(__VA_ARGS__)
#define ARVA_STANDIN_E4(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E3(__VA_ARGS__)
#define ARVA_STANDIN_E5(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E4(__VA_ARGS__)
#define ARVA_STANDIN_E6(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E5(__VA_ARGS__)
#define ARVA_STANDIN_E7(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E6(__VA_ARGS__)
#define ARVA_STANDIN_E8(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E7(__VA_ARGS__)
#define ARVA_STANDIN_E9(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E8(__VA_ARGS__)
#define ARVA_STANDIN_E10(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E9(__VA_ARGS__)
#define ARVA_STANDIN_E11(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E10(__VA_ARGS__)
#define ARVA_STANDIN_E12(a, ...) ARVA_STANDIN_M(a) ARVA_STANDIN_E11(__VA_ARGS__)
#define ARVA_STANDIN_PICK(_1, _2, _3, _4, _5, _6, _7, _8, _9, _10, _11, _12, NAME, ...) NAME
#define DEFINE_PARAMETERS(...) ARVA_STANDIN_PICK(__VA_ARGS__, ARVA_STANDIN_E12, ARVA_STANDIN_E11, \
	ARVA_STANDIN_E10, ARVA_STANDIN_E9, ARVA_STANDIN_E8, ARVA_STANDIN_E7, ARVA_STANDIN_E6, \
	ARVA_STANDIN_E5, ARVA_STANDIN_E4, ARVA_STANDIN_E3, ARVA_STANDIN_E2, ARVA_STANDIN_E1)(__VA_ARGS__)
