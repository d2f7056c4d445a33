/* semihost.c - see semihost.h. */
#include "semihost.h"

static int qp_sh_call(int op, const void *arg)
{
    register int r0 __asm("r0") = op;
    register const void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void qp_sh_puts(const char *s) { (void)qp_sh_call(0x04, s); }

void qp_sh_put_long(long v)
{
    char buf[24];
    int i = 22;
    unsigned long u = v < 0 ? (unsigned long)(-(v + 1)) + 1u : (unsigned long)v;
    buf[23] = '\0';
    do {
        buf[i--] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u != 0u && i > 0);
    if (v < 0) buf[i--] = '-';
    qp_sh_puts(&buf[i + 1]);
}

void qp_sh_put_float(float v)
{
    char buf[16];
    int e = 0, n = 0, d, k;
    long m;
    if (v != v) {
        qp_sh_puts("nan");
        return;
    }
    if (v < 0.0f) {
        buf[n++] = '-';
        v = -v;
    }
    if (v > 3.0e38f) {
        buf[n] = '\0';
        qp_sh_puts(buf);
        qp_sh_puts("inf");
        return;
    }
    if (v != 0.0f) {
        while (v >= 10.0f) {
            v /= 10.0f;
            ++e;
        }
        while (v < 1.0f) {
            v *= 10.0f;
            --e;
        }
    }
    m = (long)(v * 1000.0f + 0.5f); /* 1000 .. 10000 */
    if (m >= 10000) {
        m /= 10;
        ++e;
    }
    d = (int)(m / 1000);
    buf[n++] = (char)('0' + d);
    buf[n++] = '.';
    for (k = 100; k >= 1; k /= 10) buf[n++] = (char)('0' + (int)((m / k) % 10));
    buf[n++] = 'e';
    buf[n++] = e < 0 ? '-' : '+';
    if (e < 0) e = -e;
    buf[n++] = (char)('0' + (e / 10) % 10);
    buf[n++] = (char)('0' + e % 10);
    buf[n] = '\0';
    qp_sh_puts(buf);
}

void qp_sh_exit(int code)
{
    /* SYS_EXIT with ADP_Stopped_ApplicationExit (QEMU exit code 0) or ADP_Stopped_RunTimeError (1) */
    (void)qp_sh_call(0x18, (const void *)(code == 0 ? 0x20026 : 0x20023));
    for (;;) {
    }
}
