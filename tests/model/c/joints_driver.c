/* The joint certificate of headscan_joints.h, exported for tests/model/test_joints.py to hold
 * against atan2 and the exact joint-range rows. */
#include "headscan_joints.h"

double joint_atan2_of(double y, double x);
int joints_decided_of(const double *j, const double *b);

double joint_atan2_of(double y, double x) { return joint_atan2(y, x); }

int joints_decided_of(const double *j, const double *b) { return joints_decided(j, b); }
