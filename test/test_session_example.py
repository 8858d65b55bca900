"""docs/session.md's example: a proportional heading law straightens config/circle.yaml in
the ROS-free session, and the same law through the Gymnasium env walks the same walk.

ROS-free. The uncorrected walker turns by the core's gamma per stride (~5 deg); with the law
the heading change per stride must vanish (a straight walk), the script must say so, and the
env's headings must equal the session's to the bit (one kernel, one half stride per step).
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bslip_ros.envs import WalkerEnv
from bslip_ros.model import wrap_angle

REPO = Path(__file__).resolve().parents[1]
CIRCLE = REPO / "config" / "circle.yaml"


@pytest.fixture(scope="module")
def example():
    sys.path.insert(0, str(REPO))
    try:
        import examples.session_heading as example
    finally:
        sys.path.remove(str(REPO))
    return example


def test_the_law_straightens_the_circle(example, monkeypatch):
    monkeypatch.chdir(REPO)
    sections = example.main(60)
    assert len(sections) == 61
    turns = [wrap_angle(b.heading - a.heading) for a, b in zip(sections[:-1], sections[1:],
                                                                strict=True)]
    gamma = WalkerEnv(config=CIRCLE).periodic.metrics.heading_change  # BO alone, per stride
    assert abs(math.degrees(turns[0])) > 4.0  # it starts on the circling gait
    assert abs(math.degrees(turns[-1])) < 1e-3, [math.degrees(t) for t in turns[-5:]]
    assert math.degrees(gamma) > 4.0  # the walker alone circles (~5 deg per stride)


def test_the_script_prints_what_docs_say():
    proc = subprocess.run([sys.executable, "-m", "examples.session_heading"], cwd=REPO,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0, proc.stderr
    last = float(re.search(r"([-+]\d+\.\d+) deg in the last", proc.stdout).group(1))
    assert proc.stdout.startswith("done: 60 strides") and abs(last) < 1e-3, proc.stdout
    assert proc.stdout.strip() in (REPO / "docs" / "session.md").read_text()


def test_the_same_law_through_the_env_walks_the_sessions_walk(example, monkeypatch):
    monkeypatch.chdir(REPO)
    sections = example.main(20)
    env = WalkerEnv(config=CIRCLE)
    obs, info = env.reset(seed=0)
    headings = [obs[4]]
    while len(headings) < len(sections):
        leg, heading = int(obs[0]), obs[4]
        beta = env.params.beta[leg - 1] - example.KP * (heading - example.TARGET)
        obs, reward, terminated, truncated, info = env.step([0.0, beta])
        assert not terminated, info["failure"]
        if info["xc"] is not None:
            headings.append(obs[4])
    assert headings == [s.heading for s in sections]
