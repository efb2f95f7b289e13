/* fast_repr.h -- Python's repr(float) in C, fast (see fast_repr.c). */
#ifndef SMSI_FAST_REPR_H
#define SMSI_FAST_REPR_H

/* room for any smsi_repr_double result */
#define SMSI_REPR_SIZE 32

/* Write repr(x) of a Python float into buf (SMSI_REPR_SIZE bytes) with its '\0'; returns its length. */
int smsi_repr_double(char *buf, double x);

#endif
