/* repr(float) at the speed of a few multiplications: the text Python writes, for results.csv.
 *
 * Python's repr(x) is the shortest decimal that reads back as x, the nearest to x of those. For the
 * d-digit decimals the nearest to x is R_d, x correctly rounded to d significant digits, and if any
 * d-digit decimal reads back as x then R_d does; so repr(x) is R_d for the least d with which R_d
 * reads back. A double's read-back interval is narrower than the spacing of 15-digit decimals, so if
 * R_15 reads back, repr(x) is R_15 with its trailing zeros dropped; else R_16 if it reads back; else
 * R_17 (which always does). Three candidates at most. Two exceptions, decided exactly: a power of two,
 * whose read-back interval is narrower below x (R_16 may fail where the 16-digit decimal above it
 * reads back), and a subnormal, whose interval is wider (every d from 1 is tried).
 *
 * Each candidate is computed in long double (64-bit mantissa: x * 10^k with exact powers of ten up to
 * 10^27, two roundings at most) with a bound on its error; a candidate whose rounding (to an integer,
 * or back to a double: against the exact midpoints between x and its neighbours) falls within that
 * bound of a tie is decided exactly instead, by snprintf and strtod (correctly rounded in glibc), as
 * are exponents out of the table's reach, and platforms whose long double is no wider
 * than a double. fmus/c/pyrepr.c does the same with snprintf and strtod alone (50x slower); both are
 * tested against Python's repr. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fast_repr.h"

#if LDBL_MANT_DIG >= 64
#define FAST_PATH 1
static long double POW10[28];   /* 10^0 .. 10^27, exact in a 64-bit mantissa (5^27 < 2^64) */
static int pow10_ready = 0;

static void init_pow10(void)
{
    long double p = 1.0L;
    for (int i = 0; i < 28; i++) {
        POW10[i] = p;
        p *= 10.0L;
    }
    pow10_ready = 1;
}

/* v * 10^k (|k| <= 54) in long double; the number of roundings (1 or 2; 0: k out of reach). The
 * relative error is at most 2^-64 per rounding. */
static int scale(long double v, int k, long double *out)
{
    int roundings = 1;
    if (k > 54 || k < -54)
        return 0;
    if (k >= 0) {
        if (k > 27)
            v *= POW10[27], k -= 27, roundings = 2;
        *out = v * POW10[k];
    } else {
        k = -k;
        if (k > 27)
            v /= POW10[27], k -= 27, roundings = 2;
        *out = v / POW10[k];
    }
    return roundings;
}
#else
#define FAST_PATH 0
#endif

/* Whether the decimal digits * 10^(exp10 - d + 1) reads back as x (strtod: correctly rounded). */
static int reads_back(unsigned long long digits, int d, int exp10, double x)
{
    char s[48];
    snprintf(s, sizeof s, "%llue%d", digits, exp10 - d + 1);
    return strtod(s, NULL) == x;
}

/* Exact fallback: the d-digit correctly rounded digits of x (> 0) by snprintf; 1 if they read back. */
static int exact_candidate(double x, int d, unsigned long long *digits, int *exp10)
{
    char s[40];
    snprintf(s, sizeof s, "%.*e", d - 1, x);
    unsigned long long v = 0;
    const char *c = s;
    for (; *c && *c != 'e'; c++)
        if (*c >= '0' && *c <= '9')
            v = v * 10 + (unsigned long long)(*c - '0');
    *digits = v;
    *exp10 = atoi(c + 1);
    return strtod(s, NULL) == x;
}

#if FAST_PATH
/* R_d of x (> 0, normal) at decimal exponent e10 (x in [10^e10, 10^(e10+1))): 1 = reads back, 0 =
 * does not (*digits, *exp10 set); -1 = undecided (too close to a tie); -2 / -3: e10 is one too high /
 * too low (log10 rounded across a power of ten). */
static int fast_candidate(double x, int d, int e10, unsigned long long *digits, int *exp10)
{
    long double y;
    int k = d - 1 - e10;
    const int roundings = scale((long double)x, k, &y);
    if (!roundings)
        return -1;
    const unsigned long long low = d == 15 ? 100000000000000ULL : d == 16 ? 1000000000000000ULL
                                                                          : 10000000000000000ULL;
    const unsigned long long high = low * 10;
    long double err = y * (roundings == 1 ? 0x1p-63L : 0x1p-62L);    /* twice the error bound */
    if (y < (long double)low - err - 0.5L)
        return -2;
    if (y >= (long double)high + err)
        return -3;
    const long long nearest = llrintl(y);             /* no tie (checked next), so the rounding mode is moot */
    if (fabsl(fabsl(y - (long double)nearest) - 0.5L) <= err || y < (long double)low + err
            || y > (long double)high - 1 - err)
        return -1;                                     /* near a tie or a decade's edge: exactly */
    unsigned long long r = (unsigned long long)nearest;
    if (r >= high) {                                   /* rounded up to 10^d: the next decade's 10^(d-1) */
        r = low;
        e10 += 1;
        k -= 1;
    }
    /* reads back iff r * 10^-k lies between the midpoints to x's neighbours: compare r with the
     * midpoints scaled by 10^k (multiplications only; a midpoint is exact in a 64-bit mantissa) */
    uint64_t bits;
    double up, down;
    memcpy(&bits, &x, sizeof bits);
    bits += 1;
    memcpy(&up, &bits, sizeof up);                     /* the neighbours of a positive normal x */
    bits -= 2;
    memcpy(&down, &bits, sizeof down);
    long double hi = isinf(up) ? (long double)x + ((long double)x - (long double)down) / 2
                               : ((long double)x + (long double)up) / 2;
    long double lo = ((long double)x + (long double)down) / 2;
    long double his, los;
    if (!scale(hi, k, &his) || !scale(lo, k, &los))
        return -1;
    const long double rr = (long double)r, merr = his * (roundings == 1 ? 0x1p-63L : 0x1p-62L);
    if (fabsl(rr - his) <= merr || fabsl(rr - los) <= merr)
        return -1;
    *digits = r;
    *exp10 = e10;
    return rr > los && rr < his;
}
#endif

static void shortest(double x, unsigned long long *digits, int *nd, int *exp10)
{
    static const int candidates[3] = {15, 16, 17};
    unsigned long long r = 0;
    int e = 0, d = 17;
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    if ((bits & 0xFFFFFFFFFFFFFULL) == 0 && x >= DBL_MIN) {
        /* x = 2^n: the read-back interval is half as wide below x, so when R_16 (below x) does not
         * read back, the 16-digit decimal just above it may: the nearest that does (exactly) */
        for (d = 15; d <= 17; d++) {
            if (exact_candidate(x, d, &r, &e))
                break;
            if (d == 16 && r + 1 < 10000000000000000ULL && reads_back(r + 1, d, e, x)) {
                r += 1;
                break;
            }
        }
        while (r % 10 == 0 && d > 1) {
            r /= 10;
            d--;
        }
        *digits = r;
        *nd = d;
        *exp10 = e;
        return;
    }
    if (x < DBL_MIN) {         /* a subnormal reads back from fewer digits than 15: search them all */
        for (d = 1; d < 17 && !exact_candidate(x, d, &r, &e); d++)
            ;
        if (d == 17)
            exact_candidate(x, d, &r, &e);
        *digits = r;
        *nd = d;
        *exp10 = e;
        return;
    }
#if FAST_PATH
    if (!pow10_ready)
        init_pow10();
    int e2;
    frexp(x, &e2);                                     /* x in [2^(e2-1), 2^e2) */
    int e10 = (int)floor((e2 - 1) * 0.30102999566398120);   /* floor(log10 x), or one below */
    int fast = x >= DBL_MIN;
#endif
    for (int i = 0; i < 3; i++) {
        d = candidates[i];
        int ok = -1;
#if FAST_PATH
        if (fast) {
            ok = fast_candidate(x, d, e10, &r, &e);
            if (ok == -2 || ok == -3) {
                e10 += ok == -2 ? -1 : 1;
                ok = fast_candidate(x, d, e10, &r, &e);
            }
            if (ok < -1)
                ok = -1;
        }
#endif
        if (ok < 0)
            ok = exact_candidate(x, d, &r, &e);
        if (ok)
            break;
    }
    while (r % 10 == 0 && d > 1) {
        r /= 10;
        d--;
    }
    *digits = r;
    *nd = d;
    *exp10 = e;
}

int smsi_repr_double(char *buf, double x)
{
    int k = 0;
    if (isnan(x)) {
        memcpy(buf, "nan", 4);
        return 3;
    }
    if (isinf(x)) {
        strcpy(buf, x < 0 ? "-inf" : "inf");
        return x < 0 ? 4 : 3;
    }
    if (x == 0.0) {
        strcpy(buf, signbit(x) ? "-0.0" : "0.0");
        return signbit(x) ? 4 : 3;
    }
    unsigned long long r;
    int nd, e;
    shortest(fabs(x), &r, &nd, &e);
    char digits[24];
    for (int i = nd - 1; i >= 0; i--) {
        digits[i] = (char)('0' + r % 10);
        r /= 10;
    }
    if (x < 0)
        buf[k++] = '-';
    if (e >= -4 && e < 16) {                   /* fixed notation, as repr */
        if (e < 0) {
            buf[k++] = '0';
            buf[k++] = '.';
            for (int i = 0; i < -e - 1; i++)
                buf[k++] = '0';
            for (int i = 0; i < nd; i++)
                buf[k++] = digits[i];
        } else {
            for (int i = 0; i <= e; i++)
                buf[k++] = i < nd ? digits[i] : '0';
            buf[k++] = '.';
            if (nd > e + 1) {
                for (int i = e + 1; i < nd; i++)
                    buf[k++] = digits[i];
            } else {
                buf[k++] = '0';
            }
        }
    } else {                                    /* d[.ddd]e+XX, at least two exponent digits */
        buf[k++] = digits[0];
        if (nd > 1) {
            buf[k++] = '.';
            for (int i = 1; i < nd; i++)
                buf[k++] = digits[i];
        }
        int a = e < 0 ? -e : e;
        buf[k++] = 'e';
        buf[k++] = e < 0 ? '-' : '+';
        if (a >= 100)
            buf[k++] = (char)('0' + a / 100);
        buf[k++] = (char)('0' + a / 10 % 10);
        buf[k++] = (char)('0' + a % 10);
    }
    buf[k] = '\0';
    return k;
}
