/* Harness of the localisation unit for the unicorn PIL (firmware/locate_pil.py): the state,
   the estimate and the push arguments live in globals the host writes, and two argument-less
   wrappers call the unit on them (a few instructions of call overhead each). */
#include <stdint.h>

#include "arva_es_locate.h"

arva_es_locate_state_t pil_locate_state;
arva_es_locate_estimate_t pil_locate_estimate;
float pil_locate_pos[3];
float pil_locate_field;

void pil_locate_init(void)
{
    arva_es_locate_init(&pil_locate_state);
}

uint32_t pil_locate_push(void)
{
    return arva_es_locate_push(&pil_locate_state, pil_locate_pos, pil_locate_field);
}

uint32_t pil_locate_step(void)
{
    return arva_es_locate_step(&pil_locate_state, &pil_locate_estimate);
}

int main(void)
{
    pil_locate_init();
    return 0;
}
