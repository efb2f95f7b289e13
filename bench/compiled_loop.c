/* A compiled inner loop over a precomputed smsi plan: a benchmark prototype, not part of the package.
 *
 * bench/compiled_loop.py flattens a Plan (orchestrate/plan.py) into a table of operations whose
 * operands are the plan's own raw fmi2 function pointers, fmi2Component handles, value-reference
 * arrays and value buffers, and one range of operations per distinct phase. run_ticks() then does
 * what Simulation.run (orchestrate/loop.py) does at every tick, in C: the phase's reads, transfers and
 * sets, a callback into Python to log (optional), the doSteps. Same order of calls, same arithmetic
 * (t_k = start + k * base, transfers y * factor + offset; built with -ffp-contract=off so neither is
 * fused), so the results are bit-identical to the Python loop's; the bench asserts it.
 *
 * Errors are not formatted here: the first failing operation's tick, index and status are returned
 * and the Python side raises the error the Python loop would (same node method, same message).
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
typedef int (*log_t)(double t);   /* nonzero: the callback failed, stop */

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

/* Where and why the loop stopped early: status > 1 from a call, or a non-finite Real output. */
typedef struct { long long tick; int op; int status; int bad_index; } Failure;

enum { RUN_OK = 0, RUN_FMU_FAILED = 1, RUN_NON_FINITE = 2, RUN_LOG_FAILED = 3 };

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

/* Ticks k = 0..n_steps: evaluate the phase of k, log, and (before the last point) step.
 * points/steps: how far it got, as Simulation.points/steps. */
int run_ticks(const Op *ops, const PhaseOps *phases, const int *phase_of_tick, int macro_ticks,
              long long n_steps, double start, double base, log_t log,
              long long *points, long long *steps, Failure *fail)
{
    *points = *steps = 0;
    for (long long k = 0; k <= n_steps; k++) {
        const double t = start + (double)k * base;
        const PhaseOps *p = &phases[phase_of_tick[k % macro_ticks]];
        fail->tick = k;
        int rc = do_ops(ops, p->eval_begin, p->eval_end, t, fail);
        if (rc != RUN_OK)
            return rc;
        if (log != NULL && log(t) != 0)
            return RUN_LOG_FAILED;
        *points = k + 1;
        if (k == n_steps)
            break;
        rc = do_ops(ops, p->step_begin, p->step_end, t, fail);
        if (rc != RUN_OK)
            return rc;
        *steps = k + 1;
    }
    return RUN_OK;
}
