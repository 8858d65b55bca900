"""A proportional heading law on config/circle.yaml through the ROS-free walk session.

Run from the repository root: ``python -m examples.session_heading`` (docs/session.md).
"""

import math

from bslip_ros.envs import load_walker
from bslip_ros.model import Frame, Placement, find_periodic, heading_direction, wrap_angle
from bslip_ros.session import StrideRecord, WalkSession

KP = 0.2  # azimuth shift per radian of heading error (rad/rad)
TARGET = 0.0  # the heading to hold (rad, counter-clockwise from world x)


def heading_law(leg, t, y, p):
    """BO placement with the swing leg's azimuth (towards the right) turned against the error."""
    error = wrap_angle(math.atan2(y[4], y[3]) - TARGET)
    beta = p.beta[leg - 1] - KP * error
    return Placement(heading_direction(p.alpha[leg - 1], beta), Frame.HEADING)


def main(strides=60):
    params = load_walker("config/circle.yaml")  # BO alone circles left, r ~ 11.6 m
    session = WalkSession.from_xc(params, find_periodic(params).xc, policy=heading_law,
                                  max_strides=strides)
    sections = [r for r in session.run() if isinstance(r, StrideRecord)]
    turns = [math.degrees(wrap_angle(b.heading - a.heading))
             for a, b in zip(sections[:-1], sections[1:], strict=True)]
    print(f"{session.state}: {len(turns)} strides; the heading turns {turns[0]:+.2f} deg in "
          f"the first, {turns[-1]:+.4f} deg in the last and holds "
          f"{math.degrees(sections[-1].heading):+.2f} deg (a P law's steady offset)")
    return sections


if __name__ == "__main__":
    main()
