/*
 * shaper_online.h -- shaping a command as it arrives, one communication point at a time: the C twin of
 * fmus/shaper/online.py (what the shaper FMU runs).
 *
 * r(t) = sum_i A_i c(t - t_i), with c the command held constant between the points at which it was
 * recorded (zero-order hold), equal to `initial` before the start time, and the current command at t
 * itself (direct feedthrough).  The same time-tolerance rules as online.py: two times within
 * ONLINE_TIME_TOLERANCE are one instant.
 *
 * Memory is bounded: the history keeps the points of the last `duration` seconds (plus the one before),
 * in a ring buffer that grows, when full, to what the shaper duration and the closest spacing of the
 * points seen so far need (a host with a variable step may shorten it at any time), never beyond
 * ONLINE_MAX_HISTORY entries: past that, online_record fails with a message saying why.
 */
#ifndef SHAPER_ONLINE_H
#define SHAPER_ONLINE_H

#include <stddef.h>

#include "shaper_math.h"

#define ONLINE_TIME_TOLERANCE 1e-9          /* online.TIME_TOLERANCE */
#define ONLINE_MAX_HISTORY ((size_t)1 << 20) /* entries (16 bytes each): 16 MiB at most */
#define ONLINE_MIN_CAPACITY 16

typedef struct {
    /* the shaper: n impulses (amplitudes A_i at times t_i, ascending), owned */
    size_t n;
    double *times, *amplitudes;
    double duration;     /* the last impulse time */
    double start_time;   /* before it the command is `initial` */
    double initial;
    /* the command history: value hist_c[i] holds from hist_t[i] on; a ring of `capacity` entries,
       the oldest at `head` */
    double *hist_t, *hist_c;
    size_t capacity, head, count;
    double min_spacing;  /* closest spacing of two recorded points so far (s) */
    ShaperMemory memory;
} OnlineShaper;

/* Start shaping with a copy of `design`'s impulses; 0, or -1 (out of memory) with the message in err. */
int online_init(OnlineShaper *o, const Shaper *design, double start_time, double initial,
                const ShaperMemory *memory, char *err, size_t err_size);

/* Remember the command value that holds from time t on (replaces the value recorded within the time
   tolerance of t).  -1 with the message in err if t lies before the last recorded point or the history
   would exceed ONLINE_MAX_HISTORY entries; the history is unchanged then. */
int online_record(OnlineShaper *o, double t, double command, char *err, size_t err_size);

/* The shaped reference at time t, given the command value at t. */
double online_value(const OnlineShaper *o, double t, double command_now);

/* Release the impulses and the history (the struct is zeroed). */
void online_free(OnlineShaper *o);

#endif /* SHAPER_ONLINE_H */
