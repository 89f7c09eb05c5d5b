"""The sensor side of ABB EGM, played by abb-robot-client's `EGM` class (a third-party client),
against `armada robot-sim egm`: it reads the robot's state, then drives joint 1 by `--step`
degrees over one second, answering every robot message as a sensor must. Prints one JSON line.

Usage: python abb_egm_sensor.py --port P --step DEG [--seconds S]
"""

import argparse
import json
import sys
import time

from abb_robot_client.egm import EGM


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--step", type=float, default=5.0)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()

    egm = EGM(port=args.port)
    first = None
    states = 0
    motors_on = rapid_running = False
    seqnos = []
    last = None
    deadline = time.monotonic() + args.seconds + 5.0
    ramp_start = None
    while time.monotonic() < deadline:
        ok, state = egm.receive_from_robot(timeout=0.5)
        if not ok:
            continue
        states += 1
        seqnos.append(state.robot_message.header.seqno)
        motors_on = bool(state.motors_on)
        rapid_running = bool(state.rapid_running)
        joints = [float(v) for v in state.joint_angles]
        if first is None:
            first = joints
            ramp_start = time.monotonic()
        last = joints
        s = min(max((time.monotonic() - ramp_start) / 1.0, 0.0), 1.0)
        command = list(first)
        command[0] = first[0] + args.step * s
        egm.send_to_robot(command)
        if time.monotonic() - ramp_start > args.seconds:
            break
    print(
        json.dumps(
            {
                "states": states,
                "first_deg": first,
                "last_deg": last,
                "motors_on": motors_on,
                "rapid_running": rapid_running,
                "seqno_increasing": all(b > a for a, b in zip(seqnos, seqnos[1:])),
            }
        )
    )
    return 0 if states > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
