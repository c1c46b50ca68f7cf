"""A tiny target program used to test the ARM build, unicorn and QEMU machinery on their
own, independent of the generated controller."""

import numpy as np

IN_DTYPE = np.dtype([("a", "<f4"), ("b", "<f4"), ("c", "<f4")])
OUT_DTYPE = np.dtype([("y", "<f4"), ("n", "<i4")])
STATE_DTYPE = np.dtype([("acc", "<f4")])

SOURCE = r'''
#include <stdint.h>
#include "semihosting.h"
typedef struct { float a, b, c; } rec_in_t;
typedef struct { float y; int32_t n; } rec_out_t;
typedef struct { float acc; } st_t;
rec_in_t pil_in[8];
rec_out_t pil_out[8];
st_t st;

/* a*b + c: fused into one vfma (one rounding) unless contraction is off. */
void tiny_step(st_t *s, const rec_in_t *in, rec_out_t *out)
{
    int32_t n = 0;
    float x = in->a;
    while (x > 1.0f && n < 50) {   /* data-dependent loop: many blocks per call */
        x = x * 0.5f;
        n++;
    }
    s->acc = s->acc + in->a * in->b;
    out->y = in->a * in->b + in->c;
    out->n = n;
}

int main(void)
{
#ifdef TINY_DISABLE_FPU
    *(volatile uint32_t *)0xE000ED88u &= ~(0xFu << 20);
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    const int32_t fi = sh_open("pil_inputs.bin", SH_MODE_RB);
    const int32_t fo = sh_open("pil_outputs.bin", SH_MODE_WB);
    const int32_t fs = sh_open("pil_state.bin", SH_MODE_WB);
    if (fi < 0 || fo < 0 || fs < 0) {
        return 1;
    }
    for (;;) {
        const uint32_t n = sh_read(fi, pil_in, sizeof pil_in) / (uint32_t)sizeof pil_in[0];
        for (uint32_t i = 0u; i < n; i++) {
            tiny_step(&st, &pil_in[i], &pil_out[i]);
        }
        if (n > 0u && sh_write(fo, pil_out, n * (uint32_t)sizeof pil_out[0]) != 0u) {
            return 1;
        }
        if (n < 8u) {
            break;
        }
    }
    return sh_write(fs, &st, sizeof st) == 0u ? 0 : 1;
}
'''


def sources(disable_fpu: bool = False) -> dict[str, str]:
    text = ("#define TINY_DISABLE_FPU\n" if disable_fpu else "") + SOURCE
    return {"tiny.c": text}


def vectors(n: int = 600, seed: int = 0) -> np.ndarray:
    """Random inputs; a*b+c with |c| ~ |a*b| makes fused and unfused results differ often."""
    rng = np.random.default_rng(seed)
    x = np.zeros(n, IN_DTYPE)
    x["a"] = rng.uniform(-4.0, 1e3, n).astype(np.float32)
    x["b"] = rng.standard_normal(n).astype(np.float32)
    x["c"] = (-x["a"] * x["b"] * rng.uniform(0.9, 1.1, n)).astype(np.float32)
    return x


def reference(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """numpy float32 results: one rounding per operation (outputs, final state)."""
    out = np.zeros(len(x), OUT_DTYPE)
    out["y"] = x["a"] * x["b"] + x["c"]
    for k, a in enumerate(x["a"]):
        n = 0
        while a > np.float32(1.0) and n < 50:
            a = a * np.float32(0.5)
            n += 1
        out["n"][k] = n
    acc = np.float32(0.0)
    for a, b in zip(x["a"], x["b"]):
        acc = np.float32(acc + a * b)
    state = np.zeros((), STATE_DTYPE)
    state["acc"] = acc
    return out, state
