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
 * All three come from one scaling (fast_shortest): y = x * 10^k in long double (64-bit mantissa,
 * exact powers of ten up to 10^27, two roundings at most) holds R_17's digits in its integer part, and
 * R_16, R_15 are y rounded at its tens and hundreds, in integers; the read-back test compares each
 * candidate, at y's scale, with the midpoints to x's neighbours scaled once. A decision within the
 * error bound of a tie, a decade's edge or a midpoint is made exactly instead, by snprintf and strtod
 * (correctly rounded in glibc), as are exponents out of the table's reach and platforms whose long
 * double is no wider than a double. fmus/c/pyrepr.c does the same with snprintf and strtod alone (50x
 * slower); both are tested against Python's repr. */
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
static inline __attribute__((always_inline)) int scale(long double v, int k, long double *out)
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
/* repr's digits of x (> 0, normal, not a power of two) from one scaling: y = x * 10^k holds x's first 17
 * digits in its integer part, and R_15 and R_16 are y rounded at its hundreds and tens, in integers (so
 * the three candidates cost one scaling, not three). The read-back test compares R_d's value, scaled
 * the same way, with the midpoints to x's neighbours scaled once. Every decision is checked against the
 * error bound of its long double; 0 = undecided (near a tie, a decade's edge or a midpoint, or k out of
 * the table's reach): the caller decides exactly. */
static int fast_shortest(double x, unsigned long long *digits, int *nd, int *exp10)
{
    const long long LOW = 10000000000000000LL, HIGH = 100000000000000000LL;   /* 10^16, 10^17 */
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    const int e2 = (int)(bits >> 52) - 1023;          /* x in [2^e2, 2^(e2+1)) (normal, positive) */
    int e10 = (e2 * 78913) >> 18;                      /* floor(e2 log10 2) for |e2| < 1700: floor(log10 x) or one below */
    long double y = 0.0L;
    int k = 16 - e10;
    int roundings = scale((long double)x, k, &y);
    if (roundings && y >= (long double)HIGH) {        /* the estimate was one below */
        e10 += 1;
        k -= 1;
        roundings = scale((long double)x, k, &y);
    }
    if (!roundings)
        return 0;
    /* |y - x 10^k| <= y 2^-64 per rounding (a hair more: the bound is relative to the exact value) */
    const long double rel = roundings == 1 ? 0x1.0001p-64L : 0x1.0001p-63L, err = y * rel;
    if (y < (long double)LOW + err || y > (long double)(HIGH - 1) - err)
        return 0;
    double up, down;
    bits += 1;
    memcpy(&up, &bits, sizeof up);                     /* the neighbours of a positive normal x */
    bits -= 2;
    memcpy(&down, &bits, sizeof down);
    const long double hi = isinf(up) ? (long double)x + ((long double)x - (long double)down) / 2
                                     : ((long double)x + (long double)up) / 2;   /* exact: 54 bits */
    const long double lo = ((long double)x + (long double)down) / 2;
    long double his, los;
    if (!scale(hi, k, &his) || !scale(lo, k, &los))
        return 0;
    const long double merr = his * rel;
    const long long whole = (long long)y;             /* floor(y): y > 0, so truncation */
    const long double fraction = y - (long double)whole;              /* exact (same binade) */
    /* d = 15, 16, 17: round y at its hundreds, tens, units; constant divisors (multiplications) */
    const long long q[3] = {whole / 100, whole / 10, whole};
    const long long m[3] = {100, 10, 1};
    for (int i = 0; i < 3; i++) {
        const long double rest = (long double)(whole - q[i] * m[i]) + fraction;   /* exact: < 100 with y's ulp */
        const long double half = 0.5L * (long double)m[i];
        if (fabsl(rest - half) <= err)
            return 0;                                  /* too near a tie to round */
        long long r = q[i] + (rest > half);
        const long double value = (long double)(r * m[i]);             /* R_d at y's scale: exact, <= 10^17 */
        if (fabsl(value - his) <= merr || fabsl(value - los) <= merr)
            return 0;                                  /* too near a midpoint to tell */
        if (value > los && value < his) {
            int e = e10;
            if (r * m[i] == HIGH) {                    /* rounded up to 10^d: the next decade's 10^(d-1) */
                r /= 10;
                e += 1;
            }
            *digits = (unsigned long long)r;
            *nd = 15 + i;
            *exp10 = e;
            return 1;
        }
    }
    return 0;                                          /* R_17 always reads back: unreachable in exact terms */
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
    if (fast_shortest(x, &r, &d, &e))
        goto strip;
#endif
    for (int i = 0; i < 3; i++) {
        d = candidates[i];
        if (exact_candidate(x, d, &r, &e))
            break;
    }
#if FAST_PATH
strip:
#endif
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
    static const char PAIRS[] = "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
                                "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
                                "8081828384858687888990919293949596979899";
    char digits[24];
    int i = nd;
    for (; i >= 2; i -= 2) {                   /* two digits per division: half the dependent divisions */
        memcpy(digits + i - 2, PAIRS + 2 * (r % 100), 2);
        r /= 100;
    }
    if (i == 1)
        digits[0] = (char)('0' + r);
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
