/* qp_real.h - the controller's real type and math functions, one source for float and double.
 *
 * Define QP_SINGLE for the single-precision build (Cortex-M4F, embedded generated variant);
 * leave it undefined for the double build (host generated variant). Every literal in the
 * controller is written QP_R(1.0) so the float build performs no double arithmetic.
 */
#ifndef QP_REAL_H
#define QP_REAL_H

#include <math.h>

#ifdef QP_SINGLE
typedef float qp_real;
#define QP_R(x) x##f
#define QP_SIN sinf
#define QP_COS cosf
#define QP_TAN tanf
#define QP_SQRT sqrtf
#define QP_FABS fabsf
#define QP_TANH tanhf
#define QP_ATAN2 atan2f
#define QP_FLOOR floorf
#define QP_CEIL ceilf
#define QP_EXP expf
#define QP_LOG logf
#define QP_POW powf
#define QP_ASIN asinf
#define QP_ASINH asinhf
#define QP_ATANH atanhf
#define QP_ACOS acosf
#define QP_ATAN atanf
#define QP_SINH sinhf
#define QP_COSH coshf
#define QP_FMOD fmodf
#else
typedef double qp_real;
#define QP_R(x) x
#define QP_SIN sin
#define QP_COS cos
#define QP_TAN tan
#define QP_SQRT sqrt
#define QP_FABS fabs
#define QP_TANH tanh
#define QP_ATAN2 atan2
#define QP_FLOOR floor
#define QP_CEIL ceil
#define QP_EXP exp
#define QP_LOG log
#define QP_POW pow
#define QP_ASIN asin
#define QP_ASINH asinh
#define QP_ATANH atanh
#define QP_ACOS acos
#define QP_ATAN atan
#define QP_SINH sinh
#define QP_COSH cosh
#define QP_FMOD fmod
#endif

#define QP_PI QP_R(3.14159265358979323846)

#endif /* QP_REAL_H */
