/*
 * pyrepr.c -- Python's float repr, str repr and float() parsing in C (see pyrepr.h).
 */
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pyrepr.h"

int py_isspace(char c)
{
    return c == ' ' || (c >= '\t' && c <= '\r') || (c >= '\x1c' && c <= '\x1f');
}

/* the white space float() strips (Py_ISSPACE): not the separators 0x1c-0x1f that str.strip() strips */
static int float_space(char c)
{
    return c == ' ' || (c >= '\t' && c <= '\r');
}

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

/* the locale's decimal point (printf and strtod use it); '.' in the "C" locale */
static char decimal_point(void)
{
    const struct lconv *lc = localeconv();

    return (lc != NULL && lc->decimal_point != NULL && lc->decimal_point[0] != '\0') ? lc->decimal_point[0] : '.';
}

/* D * 10^e reads back as x (strtod, correctly rounded; no decimal point, so any locale) */
static int reads_back(unsigned long long D, int e, double x)
{
    char text[48];

    snprintf(text, sizeof text, "%llue%d", D, e);
    return strtod(text, NULL) == x;
}

/* The shortest decimal that reads back as x > 0 (finite), nearest to x among those: its digits D
   (nd of them, no trailing zero) and the exponent of its first digit.  As Python's repr (David Gay's
   dtoa, mode 0): for each length p = 1..17, the correctly rounded p-digit decimal c, and if c does not
   read back, its neighbour on the other side of x (D +- 1 in the last digit).  Only that neighbour can:
   the decimals that read back as x form an interval around x, and c is the p-digit decimal nearest to
   x; the interval is asymmetric at a power of two (the gap below is half the gap above), where c can
   fall outside on the narrow side while c + 1 is inside on the wide one (2^-24 = 5.9604644775390625e-08:
   ...062 does not read back, ...063 does). */
static void shortest_digits(double x, char digits[24], int *nd, int *exp10)
{
    char e_form[48];
    unsigned long long D = 0, low = 1;
    int p, e = 0, n;
    const char *c;

    for (p = 1; p <= 17; p++, low *= 10) {
        snprintf(e_form, sizeof e_form, "%.*e", p - 1, x);
        D = 0;
        for (c = e_form; *c != 'e' && *c != '\0'; c++) {
            if (is_digit(*c)) {
                D = 10 * D + (unsigned long long)(*c - '0');
            }
        }
        e = *c == 'e' ? atoi(c + 1) : 0;                 /* x ~ D * 10^(e - p + 1), low <= D < 10 low */
        if (reads_back(D, e - p + 1, x)) {
            break;
        }
        if (strtod(e_form, NULL) < x) {                  /* c below x: the neighbour above */
            if (D + 1 == 10 * low) {
                if (reads_back(low, e + 1 - p + 1, x)) {
                    D = low;
                    e = e + 1;
                    break;
                }
            } else if (reads_back(D + 1, e - p + 1, x)) {
                D = D + 1;
                break;
            }
        } else if (D == low) {                           /* c above x: the neighbour below */
            if (reads_back(10 * low - 1, e - 1 - p + 1, x)) {
                D = 10 * low - 1;
                e = e - 1;
                break;
            }
        } else if (reads_back(D - 1, e - p + 1, x)) {
            D = D - 1;
            break;
        }
    }
    n = snprintf(digits, 24, "%llu", D);
    while (n > 1 && digits[n - 1] == '0') {   /* never, in fact: the shorter decimal is found first */
        digits[--n] = '\0';
    }
    *nd = n;
    *exp10 = e;
}

const char *py_repr_float(char *buf, double x)
{
    char digits[24];
    int exp10, nd, i, k = 0;

    if (isnan(x)) {
        strcpy(buf, "nan");
        return buf;
    }
    if (isinf(x)) {
        strcpy(buf, x < 0 ? "-inf" : "inf");
        return buf;
    }
    if (x == 0.0) {
        strcpy(buf, signbit(x) ? "-0.0" : "0.0");
        return buf;
    }
    shortest_digits(fabs(x), digits, &nd, &exp10);
    if (x < 0) {
        buf[k++] = '-';
    }
    if (exp10 >= -4 && exp10 < 16) {           /* fixed notation */
        if (exp10 < 0) {
            buf[k++] = '0';
            buf[k++] = '.';
            for (i = 0; i < -exp10 - 1; i++) {
                buf[k++] = '0';
            }
            for (i = 0; i < nd; i++) {
                buf[k++] = digits[i];
            }
        } else {
            for (i = 0; i <= exp10; i++) {
                buf[k++] = i < nd ? digits[i] : '0';
            }
            buf[k++] = '.';
            if (nd > exp10 + 1) {
                for (i = exp10 + 1; i < nd; i++) {
                    buf[k++] = digits[i];
                }
            } else {
                buf[k++] = '0';
            }
        }
        buf[k] = '\0';
    } else {                                    /* d[.ddd]e+XX, at least two exponent digits */
        buf[k++] = digits[0];
        if (nd > 1) {
            buf[k++] = '.';
            for (i = 1; i < nd; i++) {
                buf[k++] = digits[i];
            }
        }
        snprintf(buf + k, (size_t)(PY_REPR_SIZE - k), "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    }
    return buf;
}

const char *py_repr_str(char *buf, size_t size, const char *s, size_t n)
{
    const char quote = (memchr(s, '\'', n) != NULL && memchr(s, '"', n) == NULL) ? '"' : '\'';
    size_t i, k = 0;

    if (size < 8) {
        if (size > 0) {
            buf[0] = '\0';
        }
        return buf;
    }
    buf[k++] = quote;
    for (i = 0; i < n; i++) {
        char piece[5];
        size_t len;
        const unsigned char c = (unsigned char)s[i];

        if (c == (unsigned char)quote || c == '\\') {
            piece[0] = '\\';
            piece[1] = (char)c;
            piece[2] = '\0';
        } else if (c == '\t' || c == '\n' || c == '\r') {
            piece[0] = '\\';
            piece[1] = c == '\t' ? 't' : (c == '\n' ? 'n' : 'r');
            piece[2] = '\0';
        } else if (c < 0x20 || c == 0x7f) {
            snprintf(piece, sizeof piece, "\\x%02x", c);
        } else {
            piece[0] = (char)c;
            piece[1] = '\0';
        }
        len = strlen(piece);
        if (k + len + 5 > size) {               /* room for "...", the quote and the NUL */
            memcpy(buf + k, "...", 3);
            k += 3;
            break;
        }
        memcpy(buf + k, piece, len);
        k += len;
    }
    buf[k++] = quote;
    buf[k] = '\0';
    return buf;
}

static int equals_nocase(const char *s, size_t n, const char *word)
{
    size_t i;

    if (strlen(word) != n) {
        return 0;
    }
    for (i = 0; i < n; i++) {
        char c = s[i];
        if (c >= 'A' && c <= 'Z') {
            c = (char)(c - 'A' + 'a');
        }
        if (c != word[i]) {
            return 0;
        }
    }
    return 1;
}

/* a digitpart (digit (["_"] digit)*) at s[*i]; copies the digits to out[*k]; returns the digit count
   (0 if none), or -1 if an underscore is misplaced */
static int digit_part(const char *s, size_t n, size_t *i, char *out, size_t *k)
{
    int count = 0;

    while (*i < n) {
        if (is_digit(s[*i])) {
            out[(*k)++] = s[(*i)++];
            count++;
        } else if (s[*i] == '_' && count > 0 && *i + 1 < n && is_digit(s[*i + 1])) {
            (*i)++;
        } else {
            break;
        }
    }
    if (*i < n && s[*i] == '_') {
        return -1;
    }
    return count;
}

int py_parse_float(const char *s, size_t n, char *clean, double *value)
{
    size_t i = 0, k = 0, end = n;
    int negative = 0, int_digits, frac_digits = 0;
    char *stop;
    double v;

    while (i < end && float_space(s[i])) {
        i++;
    }
    while (end > i && float_space(s[end - 1])) {
        end--;
    }
    if (i < end && (s[i] == '+' || s[i] == '-')) {
        negative = s[i] == '-';
        i++;
    }
    if (equals_nocase(s + i, end - i, "inf") || equals_nocase(s + i, end - i, "infinity")) {
        *value = negative ? -INFINITY : INFINITY;
        return 0;
    }
    if (equals_nocase(s + i, end - i, "nan")) {
        *value = negative ? -NAN : NAN;
        return 0;
    }
    if (negative) {
        clean[k++] = '-';
    }
    int_digits = digit_part(s, end, &i, clean, &k);
    if (int_digits < 0) {
        return -1;
    }
    if (i < end && s[i] == '.') {
        clean[k++] = decimal_point();
        i++;
        frac_digits = digit_part(s, end, &i, clean, &k);
        if (frac_digits < 0) {
            return -1;
        }
    }
    if (int_digits + frac_digits == 0) {
        return -1;
    }
    if (i < end && (s[i] == 'e' || s[i] == 'E')) {
        clean[k++] = 'e';
        i++;
        if (i < end && (s[i] == '+' || s[i] == '-')) {
            clean[k++] = s[i++];
        }
        if (digit_part(s, end, &i, clean, &k) <= 0) {
            return -1;
        }
    }
    clean[k] = '\0';
    if (i != end) {
        return -1;
    }
    v = strtod(clean, &stop);
    if (stop != clean + k) {
        return -1;
    }
    *value = v;
    return 0;
}
