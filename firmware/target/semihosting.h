/* ARM semihosting (BKPT 0xAB) calls used by the target harnesses: host file I/O and exit.
   QEMU answers them with -semihosting-config enable=on,target=native; unicorn's harness
   does not need them (it calls the library directly). */
#ifndef ARVA_ES_SEMIHOSTING_H
#define ARVA_ES_SEMIHOSTING_H

#include <stdint.h>

#define SH_SYS_OPEN  0x01
#define SH_SYS_CLOSE 0x02
#define SH_SYS_WRITE 0x05
#define SH_SYS_READ  0x06
#define SH_SYS_EXIT  0x18

#define SH_MODE_RB 1 /* fopen "rb" */
#define SH_MODE_WB 5 /* fopen "wb" */

#define SH_EXIT_OK    0x20026u /* ADP_Stopped_ApplicationExit: QEMU exits with 0 */
#define SH_EXIT_ERROR 0x20023u /* ADP_Stopped_RunTimeErrorUnknown: QEMU exits with 1 */

static inline int32_t sh_call(int32_t op, const void *arg)
{
    register int32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static inline uint32_t sh_strlen(const char *s)
{
    uint32_t n = 0;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

/* Returns a host file handle, or -1. */
static inline int32_t sh_open(const char *name, int32_t mode)
{
    const uint32_t args[3] = {(uint32_t)name, (uint32_t)mode, sh_strlen(name)};
    return sh_call(SH_SYS_OPEN, args);
}

static inline int32_t sh_close(int32_t fd)
{
    const uint32_t args[1] = {(uint32_t)fd};
    return sh_call(SH_SYS_CLOSE, args);
}

/* Returns the number of bytes read (the call itself reports the bytes NOT read). */
static inline uint32_t sh_read(int32_t fd, void *buf, uint32_t len)
{
    const uint32_t args[3] = {(uint32_t)fd, (uint32_t)buf, len};
    return len - (uint32_t)sh_call(SH_SYS_READ, args);
}

/* Returns 0 when every byte was written. */
static inline uint32_t sh_write(int32_t fd, const void *buf, uint32_t len)
{
    const uint32_t args[3] = {(uint32_t)fd, (uint32_t)buf, len};
    return (uint32_t)sh_call(SH_SYS_WRITE, args);
}

static inline void sh_exit(uint32_t reason)
{
    for (;;) {
        sh_call(SH_SYS_EXIT, (const void *)reason);
    }
}

#endif
