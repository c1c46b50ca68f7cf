/* Harness of the localisation unit for the unicorn PIL (firmware/locate_pil.py): the state,
   the estimate and the push arguments live in globals the host writes, and argument-less
   wrappers call the unit, or its tracks, on them (a few instructions of call overhead each). */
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

arva_es_locate_tracks_t pil_tracks_state;
int32_t pil_tracks_track;
uint32_t pil_tracks_flags;

void pil_tracks_init(void)
{
    arva_es_locate_tracks_init(&pil_tracks_state);
}

uint32_t pil_tracks_push(void)
{
    return arva_es_locate_tracks_push(&pil_tracks_state, pil_locate_pos, pil_locate_field,
                                      pil_tracks_track, pil_tracks_flags);
}

uint32_t pil_tracks_step(void)
{
    return arva_es_locate_tracks_step(&pil_tracks_state);
}

int main(void)
{
    pil_locate_init();
    return 0;
}
