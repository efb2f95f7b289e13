/* Callgrind client requests for the benchmarks (loaded with ctypes): count only the region measured.
 *
 * Run under `valgrind --tool=callgrind --instr-atstart=no`, a bench calls cg_start() once, then
 * cg_zero() before and cg_dump(name) after each region, so every dump holds that region alone.
 * Outside valgrind every call does nothing. Without valgrind's header, cg_available() is 0.
 */
#if defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define HAVE_CALLGRIND 1
#endif
#endif

int cg_available(void)
{
#ifdef HAVE_CALLGRIND
    return 1;
#else
    return 0;
#endif
}

void cg_start(void)
{
#ifdef HAVE_CALLGRIND
    CALLGRIND_START_INSTRUMENTATION;
#endif
}

void cg_zero(void)
{
#ifdef HAVE_CALLGRIND
    CALLGRIND_ZERO_STATS;
#endif
}

void cg_dump(const char *name)
{
#ifdef HAVE_CALLGRIND
    CALLGRIND_DUMP_STATS_AT(name);
#else
    (void)name;
#endif
}
