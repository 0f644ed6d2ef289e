/* The torque ratings' certificate of headscan_ratings.h, exported for tests/model/test_ratings.py
 * to hold against the exact rating rows. */
#include "headscan_ratings.h"

int ratings_decided_of(const double *tau, const double *b, const int *counts);

int ratings_decided_of(const double *tau, const double *b, const int *counts) {
    return ratings_decided(tau, b, counts);
}
