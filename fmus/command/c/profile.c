/*
 * profile.c -- command profiles, table parsing and checks (see profile.h).  Pure C99, no FMI.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "profile.h"
#include "pyrepr.h"
#include "vr.h"

#define MESSAGE_SIZE 512
#define TABLE_FORMAT "expected 't:v; t:v; ...'"

static void say(ProfileReport report, void *context, const char *message)
{
    if (report != NULL) {
        report(context, message);
    }
}

size_t profile_table_capacity(const char *text)
{
    size_t n = 1;

    for (; *text != '\0'; text++) {
        n += (*text == ';' || *text == ',');
    }
    return n;
}

/* an entry [a, b) of the text, without surrounding white space */
static void strip(const char *text, size_t *a, size_t *b)
{
    while (*a < *b && py_isspace(text[*a])) {
        (*a)++;
    }
    while (*b > *a && py_isspace(text[*b - 1])) {
        (*b)--;
    }
}

static void entry_error(ProfileReport report, void *context, const char *fmt, const char *entry, size_t n)
{
    char msg[MESSAGE_SIZE], quoted[MESSAGE_SIZE / 2];

    snprintf(msg, sizeof msg, fmt, py_repr_str(quoted, sizeof quoted, entry, n));
    say(report, context, msg);
}

int profile_parse_table(const char *text, double *times, double *values, size_t *n, char *scratch,
                        ProfileReport report, void *context)
{
    /* profiles.parse_table: text.replace(",", ";").split(";"), blank items skipped, each item
       exactly one ':' between two Python floats */
    size_t start = 0, end, count = 0;
    const size_t len = strlen(text);

    while (start <= len) {
        size_t a, b, colon, k;
        int colons = 0;
        double t, v;

        for (end = start; end < len && text[end] != ';' && text[end] != ','; end++) {
        }
        a = start;
        b = end;
        strip(text, &a, &b);                 /* blank check and messages: item.strip() */
        if (a == b) {
            start = end + 1;
            continue;
        }
        colon = end;                         /* the item itself is split and parsed, unstripped */
        for (k = start; k < end; k++) {
            if (text[k] == ':') {
                colons++;
                colon = k;
            }
        }
        if (colons != 1 || py_parse_float(text + start, colon - start, scratch, &t) != 0 ||
            py_parse_float(text + colon + 1, end - colon - 1, scratch, &v) != 0) {
            entry_error(report, context, "parameter 'table' must be entries 't:v; t:v; ...', got entry %s", text + a,
                        b - a);
            return -1;
        }
        if (!(isfinite(t) && isfinite(v))) {
            entry_error(report, context, "parameter 'table' must have finite entries, got entry %s", text + a, b - a);
            return -1;
        }
        if (count > 0 && t <= times[count - 1]) {
            char msg[MESSAGE_SIZE], r1[PY_REPR_SIZE], r0[PY_REPR_SIZE];
            snprintf(msg, sizeof msg, "parameter 'table' must have strictly increasing times, got %s after %s",
                     py_repr_float(r1, t), py_repr_float(r0, times[count - 1]));
            say(report, context, msg);
            return -1;
        }
        times[count] = t;
        values[count] = v;
        count++;
        start = end + 1;
    }
    if (count == 0) {
        say(report, context, "parameter 'table' must not be empty: " TABLE_FORMAT);
        return -1;
    }
    *n = count;
    return 0;
}

static int require_finite(ProfileReport report, void *context, const char *name, double v)
{
    char msg[MESSAGE_SIZE], r[PY_REPR_SIZE];

    if (isfinite(v)) {
        return 0;
    }
    snprintf(msg, sizeof msg, "parameter '%s' must be finite, got %s", name, py_repr_float(r, v));
    say(report, context, msg);
    return 1;
}

int profile_check_choices(const Profile *p, ProfileReport report, void *context)
{
    char msg[MESSAGE_SIZE];
    int bad = 0;

    if (CommandProfile_name(p->kind) == NULL) {
        snprintf(msg, sizeof msg, "parameter 'profile' must be one of %s, got %d", CommandProfile_ITEMS, p->kind);
        say(report, context, msg);
        bad++;
    }
    if (TableInterpolation_name(p->interpolation) == NULL) {
        snprintf(msg, sizeof msg, "parameter 'interpolation' must be one of %s, got %d", TableInterpolation_ITEMS,
                 p->interpolation);
        say(report, context, msg);
        bad++;
    }
    return bad;
}

int profile_check_values(const Profile *p, ProfileReport report, void *context)
{
    char msg[MESSAGE_SIZE], r[PY_REPR_SIZE];
    int bad = 0;

    bad += require_finite(report, context, "amplitude", p->amplitude);
    bad += require_finite(report, context, "start_time", p->start_time);
    bad += require_finite(report, context, "offset", p->offset);
    if ((p->kind == CommandProfile_ramp || p->kind == CommandProfile_smooth) &&
        !(isfinite(p->duration) && p->duration > 0.0)) {
        snprintf(msg, sizeof msg, "parameter 'duration' must be positive for a %s profile, got %s",
                 CommandProfile_name(p->kind), py_repr_float(r, p->duration));
        say(report, context, msg);
        bad++;
    }
    return bad;
}

static double table_value(const Profile *p, double t)
{
    const double reached = t + PROFILE_TIME_TOLERANCE;
    size_t lo = 0, hi = p->n - 1;
    double t0, t1;

    if (reached < p->times[0]) {
        return p->values[0];
    }
    while (lo < hi) { /* the last index with times[i] <= t + tolerance */
        size_t mid = (lo + hi + 1) / 2;
        if (p->times[mid] <= reached) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    if (p->interpolation == TableInterpolation_hold || lo == p->n - 1) {
        return p->values[lo];
    }
    t0 = p->times[lo];
    t1 = p->times[lo + 1];
    return p->values[lo] + (p->values[lo + 1] - p->values[lo]) * (t - t0) / (t1 - t0);
}

static double shape(const Profile *p, double t)
{
    double s;

    if (p->kind == CommandProfile_step) {
        return t >= p->start_time - PROFILE_TIME_TOLERANCE ? p->amplitude : 0.0;
    }
    if (p->kind == CommandProfile_table) {
        return table_value(p, t);
    }
    s = (t - p->start_time) / p->duration;
    if (s <= 0.0) {
        return 0.0;
    }
    if (s >= 1.0) {
        return p->amplitude;
    }
    if (p->kind == CommandProfile_ramp) {
        return p->amplitude * s;
    }
    return p->amplitude * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
}

double profile_value(const Profile *p, double t)
{
    return p->offset + shape(p, t);
}
