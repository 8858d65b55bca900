"""Session-wide test isolation for bslip_ros.

When this conftest is imported (before collection, so before any rclpy init or child
process), every pytest session gets, in ``os.environ`` so that child processes inherit it:

- its own ``ROS_DOMAIN_ID``: an id in 1..101 tried in random order, taken only if this
  session can hold an exclusive lock on ``/tmp/bslip_ros_domain_<id>.lock``; the lock is held
  until the session ends, so concurrent sessions on one machine never share a domain;
- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no traffic to or from other hosts);
- a temporary ``ROS_LOG_DIR`` and ``ROS_HOME`` (nothing written to ``~/.ros``), removed at the end;
- ``MPLBACKEND=Agg`` (no display needed).

Fixtures for ROS tests live in ``ros_helpers.py`` (imported from here so tests can use them
by name): ``ros_node`` (an rclpy node + executor in a private Context) and ``launch``
(start package executables in separate processes; stopped and reaped at teardown, their
output printed if the test failed).
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import tempfile
from pathlib import Path

import pytest

#: 1..101: above 101 Fast DDS's ports (7400 + 250 d + ...) fall into Linux's ephemeral port
#: range (32768-60999), where they can collide with other sockets (the ROS 2 docs' advice)
DOMAIN_ID_RANGE = range(1, 102)
LOCK_PATTERN = "/tmp/bslip_ros_domain_{}.lock"

_domain_lock = None  # the open, flock'ed file of this session's ROS_DOMAIN_ID
_tmp_ros_home: Path | None = None


def _take_domain_id() -> int:
    """Lock and return a ROS_DOMAIN_ID no other live session holds."""
    global _domain_lock
    ids = list(DOMAIN_ID_RANGE)
    random.SystemRandom().shuffle(ids)
    for domain_id in ids:
        fh = open(LOCK_PATTERN.format(domain_id), "a+")  # noqa: SIM115 (held for the session)
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        _domain_lock = fh
        return domain_id
    raise RuntimeError(
        f"no free ROS_DOMAIN_ID in {DOMAIN_ID_RANGE.start}..{DOMAIN_ID_RANGE.stop - 1}: "
        f"all {LOCK_PATTERN.format('<id>')} are locked by other test sessions"
    )


def _isolate_session() -> None:
    """Set this session's ROS / matplotlib environment (see the module docstring)."""
    global _tmp_ros_home
    domain_id = _take_domain_id()
    _tmp_ros_home = Path(tempfile.mkdtemp(prefix="bslip_ros_test_"))
    (_tmp_ros_home / "log").mkdir()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; would conflict
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ["ROS_HOME"] = str(_tmp_ros_home)
    os.environ["ROS_LOG_DIR"] = str(_tmp_ros_home / "log")
    os.environ["MPLBACKEND"] = "Agg"
    os.environ["PYTHONUNBUFFERED"] = "1"


# At import, i.e. before collection imports any test module or a test starts a process.
_isolate_session()


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} "
        f"ROS_LOG_DIR={os.environ.get('ROS_LOG_DIR')}"
    )


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the core's Numba functions once, into their on-disk cache, before any test
    starts a node process: a fresh checkout would otherwise compile in each child at once
    (~10 s on 2 cores), racing the tests' discovery timeouts."""
    from bslip_ros.model import BO, Walker, find_periodic, reference_walker

    sol = find_periodic(reference_walker())
    walker = Walker.from_xc(sol.params, sol.xc)
    walker.place(2, BO()(2, walker.t, walker.y, sol.params))
    walker.run_phase(0.01)
    walker.run_phase(0.01)


def pytest_unconfigure(config: pytest.Config) -> None:
    global _domain_lock
    if _tmp_ros_home is not None:
        shutil.rmtree(_tmp_ros_home, ignore_errors=True)
    if _domain_lock is not None:
        fcntl.flock(_domain_lock, fcntl.LOCK_UN)
        _domain_lock.close()
        _domain_lock = None


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """Store each phase's report on the item (``item.rep_call``) for fixtures' teardown."""
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report


from ros_helpers import launch, ros_node  # noqa: E402,F401  (fixtures, by name)
