/* Replay of a sample set through the localisation unit, for its sanitizer build
   (tests/firmware/test_locate_sanitize.py).  stdin: records of five little-endian 4-byte
   words, pos_ned[3] and field (float) and a step count (uint32): each record is pushed, then
   the unit is stepped that many times.  stdout: the result of every call (uint32), each
   published estimate right after its step's result, and the final state. */
#include <stdint.h>
#include <stdio.h>

#include "arva_es_locate.h"

static arva_es_locate_state_t state;
static arva_es_locate_estimate_t estimate;

/* Nonzero unless all n words are finite. */
static int any_nonfinite(const float *x, int32_t n)
{
    int32_t i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] >= -3.40282347e+38f && x[i] <= 3.40282347e+38f)) {
            return 1;
        }
    }
    return 0;
}

/* After every call: the candidate, the accepted point and its factor, the cycle's best and the
   warm start are finite (a NaN there would reach the sine and cosine or a published fit). */
static int check_state(void)
{
    const arva_es_locate_state_t *s = &state;
    if (any_nonfinite(s->cand, 6) || any_nonfinite(s->theta, 6) || any_nonfinite(s->rmat, 36)
        || any_nonfinite(s->rz, 6) || any_nonfinite(s->best, 6) || any_nonfinite(s->best_rmat, 36)
        || any_nonfinite(s->warm, 6)) {
        (void)fputs("locate_replay: a parameter or an accepted factor is not finite\n", stderr);
        return 1;
    }
    return 0;
}

static int put(const void *p, size_t n)
{
    return (fwrite(p, 1u, n, stdout) == n) ? 0 : 1;
}

int main(void)
{
    union {
        float f[5];
        uint32_t u[5];
    } rec;
    arva_es_locate_init(&state);
    while (fread(&rec, sizeof rec.u[0], 5u, stdin) == 5u) {
        uint32_t bits = arva_es_locate_push(&state, rec.f, rec.f[3]);
        uint32_t i;
        if (put(&bits, sizeof bits) != 0) {
            return 2;
        }
        for (i = 0u; i < rec.u[4]; ++i) {
            bits = arva_es_locate_step(&state, &estimate);
            if (put(&bits, sizeof bits) != 0) {
                return 2;
            }
            if (check_state() != 0) {
                return 3;
            }
            if ((bits & ARVA_ES_LOCATE_STEP_PUBLISHED) != 0u && put(&estimate, sizeof estimate) != 0) {
                return 2;
            }
        }
    }
    return put(&state, sizeof state);
}
