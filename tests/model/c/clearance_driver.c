/* The clearance certificate of headscan_clearance.h, exported for tests/symbolic/test_clearance.py
 * to hold against the brute-force distance. */
#include "headscan_clearance.h"

int clearance_side_of(double u, double v, double a, double b, double h);

int clearance_side_of(double u, double v, double a, double b, double h) {
    return clearance_side(u, v, a, b, h);
}
