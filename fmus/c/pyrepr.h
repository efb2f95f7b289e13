/*
 * pyrepr.h -- numbers and strings read and written exactly as Python reads and writes them, so that a C
 * twin accepts the same parameter text and prints the same messages as its Python twin (the messages
 * quote values with repr: "got 0.25", "got 1e-05", "entry 'x:1'").  Locale-independent: the decimal
 * point is '.' whatever LC_NUMERIC the host set.
 */
#ifndef SMSI_PYREPR_H
#define SMSI_PYREPR_H

#include <stddef.h>

/* room for any py_repr_float result */
#define PY_REPR_SIZE 32

/* repr(x) of a Python float: the shortest digits that read back as x (the nearest to x of those, as
   Python's dtoa), fixed notation for 1e-4 <= |x| < 1e16 (with ".0" for integers), else d.ddde+XX;
   "inf", "-inf", "nan".  Returns buf. */
const char *py_repr_float(char *buf, double x);

/* repr(s) of the n bytes at s as a Python str: quoted with ' (or " when s holds ' but no "), backslash,
   the quote, \t \n \r and other control bytes escaped; bytes >= 0x80 copied (UTF-8 stays readable).
   Truncated with "..." to fit size bytes.  Returns buf. */
const char *py_repr_str(char *buf, size_t size, const char *s, size_t n);

/* Python's float(text) for the n bytes at s: surrounding white space (" \t\n\v\f\r") ignored, an optional sign,
   then a decimal literal with optional '_' between digits ("1_000.5e-3", ".5", "5.") or inf, infinity,
   nan in any case.  Correctly rounded (strtod).  `scratch` must hold n + 3 bytes (the literal without
   its underscores is copied there).  Returns 0 and sets *value, or -1 if it is not a number. */
int py_parse_float(const char *s, size_t n, char *scratch, double *value);

/* Python's str.isspace() for an ASCII byte (" \t\n\v\f\r" and the separators 0x1c-0x1f), what
   str.strip() strips; float() strips only the first six */
int py_isspace(char c);

#endif /* SMSI_PYREPR_H */
