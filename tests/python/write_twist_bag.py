#!/usr/bin/env python3
"""Write a bag of INS and aid velocities with Python's mcap-ros2-support writer.

Usage: write_twist_bag.py OUT.mcap

60 s of a straight, steady flight: `/ins/velocity` at 50 Hz and `/aid/velocity` at
10 Hz, `geometry_msgs/msg/TwistStamped` in ENU. The INS velocity carries a slowly
drifting error (a 1 cm/s bias growing by 1 mm/s per minute), the aid 0.1 m/s white
noise: well inside the default nominal model, so a replay with the default
parameters (and the site's latitude, which the default coupled model needs) never flags. Deterministic (fixed seed); no channel metadata (no QoS, no
type hash), as a writer outside rosbag2 produces it.
"""

from __future__ import annotations

import random
import sys

from mcap_ros2.writer import Writer

SEP = '=' * 80
TWIST_STAMPED = f"""std_msgs/Header header
Twist twist
{SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
{SEP}
MSG: geometry_msgs/Twist
Vector3 linear
Vector3 angular
{SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""

T0 = 1_700_000_000_000_000_000
INS_STEP = 20_000_000  # 50 Hz
AID_EVERY = 5  # 10 Hz
N_INS = 3001


def twist(t: int, v: tuple[float, float, float]) -> dict:
    return {
        'header': {'stamp': {'sec': t // 1_000_000_000, 'nanosec': t % 1_000_000_000}, 'frame_id': 'enu'},
        'twist': {'linear': {'x': v[0], 'y': v[1], 'z': v[2]}, 'angular': {'x': 0.0, 'y': 0.0, 'z': 0.0}},
    }


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    rng = random.Random(1)
    with open(sys.argv[1], 'wb') as f:
        w = Writer(f)
        schema = w.register_msgdef('geometry_msgs/msg/TwistStamped', TWIST_STAMPED)
        seq_aid = 0
        for k in range(N_INS):
            t = T0 + k * INS_STEP
            s = k * INS_STEP / 1e9
            truth = (150.0, 100.0, 0.0)
            err = 0.01 + 0.001 * s / 60.0
            ins = (truth[0] + err, truth[1] - err, truth[2])
            w.write_message('/ins/velocity', schema, twist(t, ins), log_time=t, publish_time=t, sequence=k)
            if k % AID_EVERY == 0:
                aid = tuple(x + rng.gauss(0.0, 0.1) for x in truth)
                w.write_message('/aid/velocity', schema, twist(t, aid), log_time=t, publish_time=t, sequence=seq_aid)
                seq_aid += 1
        w.finish()
    print(f'wrote {sys.argv[1]}: {N_INS} INS, {seq_aid} aid messages')
    return 0


if __name__ == '__main__':
    sys.exit(main())
