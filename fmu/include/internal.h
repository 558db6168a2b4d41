/*
 * What the internal headers (model.h, solver.h, ramps.h, uptime.h) declare
 * between INTERNAL_BEGIN and INTERNAL_END has hidden visibility: only the FMI
 * functions (fmi2Functions.h gives them default visibility) leave the binary,
 * however the sources are built (fmu/CMakeLists.txt, or a host's own build of
 * the FMU's sources/, such as fmpy.build.build_platform_binary). So two FMUs in
 * one process, or a host with functions of the same names, never call each
 * other's model_* or solver_*. A Windows DLL exports only what is marked for
 * export, which is the FMI functions alone.
 */
#ifndef FMU_INTERNAL_H
#define FMU_INTERNAL_H

#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define INTERNAL_BEGIN _Pragma("GCC visibility push(hidden)")
#define INTERNAL_END _Pragma("GCC visibility pop")
#else
#define INTERNAL_BEGIN
#define INTERNAL_END
#endif

#endif
