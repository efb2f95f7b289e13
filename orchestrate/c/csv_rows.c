/* results.csv rows in C: the text the CSV sink writes, from the compiled loop's row buffer.
 *
 * Each row is repr(t), then every column: repr(float) (fast_repr.c, Python's shortest round-trip
 * digits, tested against Python itself) for a Real output, the integer for an Integer or Boolean one,
 * separated by ',' and ended by '\n': byte for byte what the Python formatting writes. */
#include <stdio.h>
#include <string.h>

#include "fast_repr.h"

/* Format n_rows rows (times[i], rows[i * n_cols + j]) into out (capacity bytes). is_int[j] != 0:
 * column j holds an integer value. Returns the bytes written, or -1 if out is too small (give it
 * n_rows * (n_cols + 1) * (SMSI_REPR_SIZE + 1) bytes). */
long long smsi_csv_rows(const double *times, const double *rows, long long n_rows, int n_cols,
                        const unsigned char *is_int, char *out, long long capacity)
{
    char buf[SMSI_REPR_SIZE + 8];
    long long used = 0;
    for (long long i = 0; i < n_rows; i++) {
        for (int j = -1; j < n_cols; j++) {
            const char *text;
            if (j < 0) {
                smsi_repr_double(buf, times[i]);
                text = buf;
            } else if (is_int[j]) {
                snprintf(buf, sizeof buf, "%d", (int)rows[i * n_cols + j]);
                text = buf;
            } else {
                smsi_repr_double(buf, rows[i * n_cols + j]);
                text = buf;
            }
            size_t len = strlen(text);
            if (used + (long long)len + 1 > capacity)
                return -1;
            memcpy(out + used, text, len);
            used += (long long)len;
            out[used++] = j == n_cols - 1 ? '\n' : ',';
        }
    }
    return used;
}
