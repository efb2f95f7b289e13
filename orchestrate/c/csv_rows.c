/* results.csv rows in C: the text the CSV sink writes, from the compiled loop's row buffer.
 *
 * Each row is repr(t), then every column: repr(float) (fast_repr.c, Python's shortest round-trip
 * digits, tested against Python itself) for a Real output, the integer for an Integer or Boolean one,
 * separated by ',' and ended by '\n': byte for byte what the Python formatting writes. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fast_repr.h"

/* Format n_rows rows (times[i], rows[i * n_cols + j]) into out (capacity bytes). is_int[j] != 0:
 * column j holds an integer value. A value with the same bits as the one above it (a held output, a
 * constant) copies that text instead of formatting it again. Returns the bytes written, or -1 if out
 * is too small (give it n_rows * (n_cols + 1) * (SMSI_REPR_SIZE + 1) bytes) or memory ran out. */
long long smsi_csv_rows(const double *times, const double *rows, long long n_rows, int n_cols,
                        const unsigned char *is_int, char *out, long long capacity)
{
    char buf[SMSI_REPR_SIZE + 8];
    long long used = 0;
    long long *last_at = malloc(sizeof(long long) * (size_t)(n_cols > 0 ? n_cols : 1));
    int *last_len = malloc(sizeof(int) * (size_t)(n_cols > 0 ? n_cols : 1));
    if (last_at == NULL || last_len == NULL) {
        free(last_at);
        free(last_len);
        return -1;
    }
    for (long long i = 0; i < n_rows; i++) {
        for (int j = -1; j < n_cols; j++) {
            const char *text;
            size_t len;
            const double *v = j < 0 ? &times[i] : &rows[i * n_cols + j];
            if (j >= 0 && i > 0 && memcmp(v, v - n_cols, sizeof *v) == 0) {
                text = out + last_at[j];               /* the same bits as the row above */
                len = (size_t)last_len[j];
            } else {
                if (j >= 0 && is_int[j])
                    snprintf(buf, sizeof buf, "%d", (int)*v);
                else
                    smsi_repr_double(buf, *v);
                text = buf;
                len = strlen(buf);
            }
            if (used + (long long)len + 1 > capacity) {
                free(last_at);
                free(last_len);
                return -1;
            }
            memmove(out + used, text, len);
            if (j >= 0) {
                last_at[j] = used;
                last_len[j] = (int)len;
            }
            used += (long long)len;
            out[used++] = j == n_cols - 1 ? '\n' : ',';
        }
    }
    free(last_at);
    free(last_len);
    return used;
}
