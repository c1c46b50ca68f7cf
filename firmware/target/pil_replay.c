/* Replay harness of the generated controller: reads recorded inputs from the host file
   pil_inputs.bin, calls arva_es_tick once per record and writes every output record to
   pil_outputs.bin and the final state to pil_state.bin (semihosting file I/O).

   The buffers are global so that the unicorn PIL (host_sim/pil.py) can use the same image
   and call arva_es_tick on pil_state / pil_input[0] / pil_output[0] directly. */
#include <stdint.h>

#include "arva_es.h"
#include "semihosting.h"

#define PIL_CHUNK 32

arva_es_state_t pil_state;
arva_es_input_t pil_input[PIL_CHUNK];
arva_es_output_t pil_output[PIL_CHUNK];

int main(void)
{
    const int32_t fd_in = sh_open("pil_inputs.bin", SH_MODE_RB);
    const int32_t fd_out = sh_open("pil_outputs.bin", SH_MODE_WB);
    const int32_t fd_state = sh_open("pil_state.bin", SH_MODE_WB);
    if (fd_in < 0 || fd_out < 0 || fd_state < 0) {
        return 1;
    }
    arva_es_init(&pil_state);
    for (;;) {
        const uint32_t got = sh_read(fd_in, pil_input, sizeof pil_input);
        const uint32_t n = got / (uint32_t)sizeof pil_input[0];
        if (got % (uint32_t)sizeof pil_input[0] != 0u) {
            return 1; /* a truncated record: the input file is corrupt */
        }
        for (uint32_t i = 0u; i < n; i++) {
            arva_es_tick(&pil_state, &pil_input[i], &pil_output[i]);
        }
        if (n > 0u && sh_write(fd_out, pil_output, n * (uint32_t)sizeof pil_output[0]) != 0u) {
            return 1;
        }
        if (n < PIL_CHUNK) {
            break;
        }
    }
    if (sh_write(fd_state, &pil_state, sizeof pil_state) != 0u) {
        return 1;
    }
    sh_close(fd_in);
    sh_close(fd_out);
    sh_close(fd_state);
    return 0;
}
