/*
 * The scalar type of the whole library, switched by one macro: define
 * FEASCTRL_USE_FLOAT (make FLOAT=1) to build everything, OSQP and the
 * generated code included, in float instead of double. The build records
 * its choice in feasctrl_build_config.h so that firmware including these
 * headers sees the same layout as the library it links.
 */
#ifndef FEASCTRL_REAL_H
#define FEASCTRL_REAL_H

#include "feasctrl_build_config.h"

#ifdef FEASCTRL_USE_FLOAT
typedef float feasctrl_real;
#else
typedef double feasctrl_real;
#endif

/*
 * The wide scalar of the few sums a float build may take in double
 * (FEASCTRL_WIDE_ETA: the tracking error eta, tick_rows.c): double in a
 * float build that defines it (make FLOAT=1 FLOAT_WIDE_ETA=1), else
 * feasctrl_real, so a double build computes exactly what it did.
 */
#if defined(FEASCTRL_USE_FLOAT) && defined(FEASCTRL_WIDE_ETA)
typedef double feasctrl_wide;
#else
typedef feasctrl_real feasctrl_wide;
#endif

#endif /* FEASCTRL_REAL_H */
