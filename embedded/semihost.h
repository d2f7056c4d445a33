/* semihost.h - minimal ARM semihosting output for the bare-metal image: strings, integers and
 * floats printed with float arithmetic only (no stdio, no double helpers in the image). */
#ifndef QP_SEMIHOST_H
#define QP_SEMIHOST_H

void qp_sh_puts(const char *s);               /* SYS_WRITE0 */
void qp_sh_put_long(long v);
void qp_sh_put_float(float v);                /* 4 significant digits, d.ddde+XX */
void qp_sh_exit(int code);                    /* SYS_EXIT: 0 = success, else failure */

#endif /* QP_SEMIHOST_H */
