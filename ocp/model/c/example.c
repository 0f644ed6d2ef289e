/* headscan example: static holding torques at the first penetration of the report.
 *
 * The pose comes from the inverse geometric model at the report's intuitive d2 = sqrt(x^2 + y^2)
 * (eq. 29) on branch i = 1, j = 1; the torques of joints 3-5 hold it against gravity and the
 * contact force F (ON the end effector BY the head, in F0). The numbers (parameters p, task X,
 * d2, F) are in example_data.h, written by `headscan codegen` / `headscan derive` from a
 * scenario file. Prints one line:
 *     tau3 tau4 tau5 [N m]: <tau3> <tau4> <tau5>
 * and exits with status 1 if the pose is unreachable or the torques are not finite (every
 * headscan function returns a status: 0 is success, see headscan.h).
 */
#include <stdio.h>

#include "headscan.h"
#include "example_data.h"

int main(void) {
    double q[5], tau[3];
    int rc = headscan_igm(headscan_example_X, headscan_example_d2, 1, 1, headscan_example_p, q);
    if (rc != 0) {
        fprintf(stderr, "example: penetration 0 is not reachable at d2 = %.17g m on branch "
                "[1, 1] (headscan_igm returned %d)\n", headscan_example_d2, rc);
        return 1;
    }
    rc = headscan_static_torques(q, headscan_example_F, headscan_example_p, tau);
    if (rc != 0) {
        fprintf(stderr, "example: the torques at penetration 0 are not finite "
                "(headscan_static_torques returned %d)\n", rc);
        return 1;
    }
    printf("tau3 tau4 tau5 [N m]: %.17g %.17g %.17g\n", tau[0], tau[1], tau[2]);
    return 0;
}
