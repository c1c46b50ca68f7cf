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
            if ((bits & ARVA_ES_LOCATE_STEP_PUBLISHED) != 0u && put(&estimate, sizeof estimate) != 0) {
                return 2;
            }
        }
    }
    return put(&state, sizeof state);
}
