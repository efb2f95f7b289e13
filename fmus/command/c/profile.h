/*
 * profile.h -- the command profiles in C, no FMI: fmus/command/profiles.py operation by operation (the
 * same roundings, so the C twin's command is bit-identical), with its table parser and its checks.
 *
 *   step    0 before start_time, amplitude from start_time on (t >= start_time - 1e-9)
 *   ramp    0 -> amplitude linearly over [start_time, start_time + duration], then held
 *   smooth  minimum-jerk quintic 10 s^3 - 15 s^4 + 6 s^5, s = (t - start_time) / duration
 *   table   the points 't:v; t:v; ...' (',' also separates points; times strictly increasing), held
 *           ('hold') or interpolated ('linear') between them, the first value before and the last after
 * command = offset + profile(t).
 */
#ifndef SMSI_PROFILE_H
#define SMSI_PROFILE_H

#include <stddef.h>

#define PROFILE_TIME_TOLERANCE 1e-9

typedef struct {
    int kind;            /* a CommandProfile item code (vr.h) */
    int interpolation;   /* a TableInterpolation item code */
    double amplitude, start_time, duration, offset;
    size_t n;            /* table points */
    const double *times, *values;
} Profile;

typedef void (*ProfileReport)(void *context, const char *message);

/* An upper bound on the number of points in a table text (for the arrays given to profile_parse_table). */
size_t profile_table_capacity(const char *text);

/* Parse a table text into times[] and values[] (each of profile_table_capacity(text) entries; scratch
   of strlen(text) + 3 bytes).  Returns 0 and sets *n, or -1 after report(context, message) with the
   Python twin's message ("parameter 'table': ..."). */
int profile_parse_table(const char *text, double *times, double *values, size_t *n, char *scratch,
                        ProfileReport report, void *context);

/* The checks of the command FMU's parameters, in the Python twin's order: the choices (profile,
   interpolation), then the table (profile_parse_table, for a table profile), then the values
   (profiles.Profile.validated: amplitude, start_time, offset finite, duration > 0 for ramp and smooth).
   Each returns the number of problems, each reported. */
int profile_check_choices(const Profile *p, ProfileReport report, void *context);
int profile_check_values(const Profile *p, ProfileReport report, void *context);

/* offset + profile(t) */
double profile_value(const Profile *p, double t);

#endif /* SMSI_PROFILE_H */
