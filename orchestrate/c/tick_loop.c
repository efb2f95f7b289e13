/* The compiled tick loop: Simulation.run's ticks (orchestrate/loop.py) in C, over a flattened Plan.
 *
 * orchestrate/compiled_loop.py flattens a Plan (orchestrate/plan.py) into a table of operations whose
 * operands are the plan's own fmi2 function pointers, fmi2Component handles, value-reference arrays and
 * value buffers, one range of operations per distinct phase, and the phase of every tick of the macro
 * cycle. smsi_run_chunk() then does what the Python loop does at each tick: the phase's reads (with the
 * finite check of every Real output), transfers and sets, one row of every logged output copied into a
 * preallocated row buffer, the doSteps. Same calls in the same order, same arithmetic (t_k = start +
 * k * base, transfers y * factor + offset, built with -ffp-contract=off so neither is fused), so the
 * results are bit-identical to the Python loop's.
 *
 * It returns to Python after at most `k_end - k` ticks, when the row buffer is full, or at the first
 * failure; Python gives the rows to the sinks, calls the progress bar and the pacer (a signal), and
 * calls again. Errors are not formatted here: the failing operation's index and status come back and
 * the Python side raises the error the Python loop raises (the same node method, the same message).
 * Keep the structs in step with compiled_loop.py.
 */
#include <math.h>
#include <stddef.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef fmi2Status (*get_real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef fmi2Status (*get_int_t)(fmi2Component, const fmi2ValueReference *, size_t, int *);
typedef fmi2Status (*set_real_t)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
typedef fmi2Status (*set_int_t)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
typedef fmi2Status (*do_step_t)(fmi2Component, double, double, int);

/* Keep in step with OP_KINDS in compiled_loop.py. */
enum { OP_GET_REAL, OP_GET_INT, OP_SET_REAL, OP_SET_INT, OP_COPY_REAL, OP_COPY_INT, OP_LINEAR, OP_STEP };

typedef struct {
    int kind;
    void *fn;                       /* get / set / doStep */
    fmi2Component c;
    const fmi2ValueReference *vrs;
    size_t n;
    void *buf;                      /* get/set: the value buffer; copies: the source value */
    void *dst;                      /* copies: the destination value */
    double factor, offset;          /* OP_LINEAR */
    double h;                       /* OP_STEP: communication step size */
} Op;

typedef struct { int eval_begin, eval_end, step_begin, step_end; } PhaseOps;

/* One logged column: the address of the output's value in its port group's buffer, and its C type. */
typedef struct { const void *src; int is_int; } LogColumn;

typedef struct {
    const Op *ops;
    const PhaseOps *phases;
    const int *phase_of_tick;       /* macro_ticks entries: index into phases */
    long long macro_ticks;
    long long n_steps;
    double start, base;
    const LogColumn *columns;       /* n_columns; 0 = nothing logged */
    int n_columns;
    double *times;                  /* capacity rows */
    double *rows;                   /* capacity * n_columns, row-major */
    long long capacity;
} TickPlan;

/* Where and why the loop stopped early: status > 1 from a call, or a non-finite Real output. */
typedef struct { long long tick; int op; int status; int bad_index; } Failure;

enum { RUN_OK = 0, RUN_FMU_FAILED = 1, RUN_NON_FINITE = 2 };

static int do_ops(const Op *ops, int begin, int end, double t, Failure *fail)
{
    for (int i = begin; i < end; i++) {
        const Op *op = &ops[i];
        fmi2Status status = 0;
        switch (op->kind) {
        case OP_GET_REAL: {
            double *v = (double *)op->buf;
            status = ((get_real_t)op->fn)(op->c, op->vrs, op->n, v);
            if (status <= 1) {
                for (size_t j = 0; j < op->n; j++) {
                    if (!isfinite(v[j])) {
                        fail->op = i;
                        fail->bad_index = (int)j;
                        return RUN_NON_FINITE;
                    }
                }
            }
            break;
        }
        case OP_GET_INT:
            status = ((get_int_t)op->fn)(op->c, op->vrs, op->n, (int *)op->buf);
            break;
        case OP_SET_REAL:
            status = ((set_real_t)op->fn)(op->c, op->vrs, op->n, (const double *)op->buf);
            break;
        case OP_SET_INT:
            status = ((set_int_t)op->fn)(op->c, op->vrs, op->n, (const int *)op->buf);
            break;
        case OP_COPY_REAL:
            *(double *)op->dst = *(const double *)op->buf;
            break;
        case OP_COPY_INT:
            *(int *)op->dst = *(const int *)op->buf;
            break;
        case OP_LINEAR:
            *(double *)op->dst = *(const double *)op->buf * op->factor + op->offset;
            break;
        case OP_STEP:
            status = ((do_step_t)op->fn)(op->c, t, op->h, 1);
            break;
        }
        if (status > 1) {
            fail->op = i;
            fail->status = status;
            return RUN_FMU_FAILED;
        }
    }
    return RUN_OK;
}

/* Ticks k = *next .. k_end - 1 (k_end <= n_steps + 1): evaluate the phase of k, log a row (while the
 * buffer has room: it stops before a tick whose row would not fit), and step unless k is the last
 * point or (step_last == 0 and k == k_end - 1). *next becomes the first tick not evaluated, *rows_used
 * the rows in the buffer (the caller empties it), *steps the doStep rounds completed. */
int smsi_run_chunk(const TickPlan *p, long long *next, long long k_end, int step_last,
                   long long *rows_used, long long *steps, Failure *fail)
{
    const int nc = p->n_columns;
    long long row = *rows_used;
    for (long long k = *next; k < k_end; k++) {
        if (nc > 0 && row >= p->capacity)
            break;
        const double t = p->start + (double)k * p->base;
        const PhaseOps *ph = &p->phases[p->phase_of_tick[k % p->macro_ticks]];
        fail->tick = k;
        int rc = do_ops(p->ops, ph->eval_begin, ph->eval_end, t, fail);
        if (rc != RUN_OK) {
            *rows_used = row;
            *next = k;
            return rc;
        }
        if (nc > 0) {
            double *out = p->rows + row * nc;
            p->times[row] = t;
            for (int j = 0; j < nc; j++) {
                const LogColumn *col = &p->columns[j];
                out[j] = col->is_int ? (double)*(const int *)col->src : *(const double *)col->src;
            }
            row++;
        }
        *next = k + 1;
        if (k == p->n_steps || (!step_last && k == k_end - 1))
            break;
        rc = do_ops(p->ops, ph->step_begin, ph->step_end, t, fail);
        if (rc != RUN_OK) {
            *rows_used = row;
            return rc;
        }
        *steps = k + 1;
    }
    *rows_used = row;
    return RUN_OK;
}
