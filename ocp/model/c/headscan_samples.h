/* Samples of a batch (X: n x 4, F: n x 3, row-major): whether sample s repeats sample s - 1, as
 * in a dwell, where the probe stays pressed at one point for many samples. A batch function
 * then copies the previous sample's answer instead of computing it again: the same bits, since
 * every answer is a function of the sample's arguments alone. Internal to the C sources
 * (headscan.c, headscan_grid.c, headscan_ocp_grid.c); no part of the public API. */
#ifndef HEADSCAN_SAMPLES_H
#define HEADSCAN_SAMPLES_H

#include <stddef.h>
#include <string.h>

/* 1 where s > 0 and sample s has the bits of sample s - 1 in X and F. */
static inline int headscan_repeats(const double *X, const double *F, size_t s) {
    return s > 0 && !memcmp(X + 4 * s, X + 4 * (s - 1), 4 * sizeof *X) &&
           !memcmp(F + 3 * s, F + 3 * (s - 1), 3 * sizeof *F);
}

/* 1 where s > 0 and v[s] has the bits of v[s - 1]: a per-sample argument repeated too. */
static inline int headscan_repeats_value(const double *v, size_t s) {
    return s > 0 && !memcmp(v + s, v + s - 1, sizeof *v);
}

#endif
