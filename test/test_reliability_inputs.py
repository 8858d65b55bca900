"""Bad input at every public entry point (issue 7): refused clearly, nothing crashes.

Table-driven, one row per (entry point, bad value):

1. every ``bslip`` sub-command's options (solve, stability, table1, bench, map, gait, energy,
   replay, analyze-bag, bag-reindex): exit status 2, one message on stderr that names the
   option and its allowed range, nothing on stdout, no traceback;
2. every node's parameter file at start-up (bslip-simulator, -controller, -analyzer,
   -bringup as real processes): a missing file, malformed YAML, wrong types, NaN/inf,
   out-of-range values, unknown config / policy names, an energy too low to walk: exit 2, the
   parameter and its range on stderr, no traceback;
3. parameter updates at run time through the nodes' real rcl_interfaces ``set_parameters``
   services (simulator, controller, analyzer running together over DDS): every bad update is
   refused with a reason naming the parameter and its range; reading the parameters back gives
   the previous values; the nodes keep publishing / answering, and their stderr holds no
   traceback when they are stopped;
4. service requests that cannot be answered (analyzer Trigger services for a walker without
   a periodic gait, stop when not recording, ...): ``success: false`` with the reason.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from ros_helpers import node_output, spin_until, stop_all
from std_srvs.srv import Trigger
from walker_probe import call, get_parameters, node_args, set_parameters

from bslip_ros.cli.main import main as bslip_main
from bslip_ros.model import find_periodic, reference_walker

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SIM, CTRL, ANA = "bslip_simulator", "bslip_controller", "bslip_analyzer"

# ------------------------------------------------------------------------------------------
# 1. the bslip command line (in-process: an exception escaping main() is a user's traceback)
# ------------------------------------------------------------------------------------------
#: (argv, fragments that must all be on stderr: the option and its allowed range)
CLI_CASES: list[tuple[str, tuple[str, ...]]] = [
    ("solve --k1 0", ("--k1", "k1 = 0.0 refused", "[1000, 200000] N/m")),
    ("solve --k2 -5", ("--k2", "[1000, 200000] N/m")),
    ("solve --l01 0", ("--l01", "[0.1, 3] m")),
    ("solve --l02 -1", ("--l02", "[0.1, 3] m")),
    ("solve --alpha1 0", ("--alpha1", "[1, 89] deg")),
    ("solve --alpha2 90", ("--alpha2", "[1, 89] deg")),
    ("solve --alpha1 -10", ("--alpha1", "[1, 89] deg")),
    ("solve --k1 nan", ("--k1", "not a finite number")),
    ("solve --energy inf", ("--energy", "not a finite number")),
    ("solve --k1 abc", ("--k1", "not a number")),
    ("solve --energy lots", ("--energy", "not a number")),
    ("solve --energy 100", ("--energy", "too low to walk", "> 732.7 J")),
    ("solve --config Z", ("--config", "config = 'Z'", "A, B, C")),
    ("solve --beta0 5", ("--beta0", "beta0 = 5.0", "[-1, 1] rad")),
    ("solve --dk 1e9", ("--dk", "dk = 1000000000.0", "[-40000, 40000] N/m")),
    ("solve --dk 30000", ("--config/--dk", "k2 = -1000 N/m", "> 0 N/m")),
    ("solve --dalpha 90", ("--dalpha", "[-40, 40] deg")),
    ("solve --dalpha 30 --config C", ("--config/--dalpha", "alpha1 = 91.5 deg", "(0, 90) deg")),
    ("stability --l01 0", ("--l01", "[0.1, 3] m")),
    ("stability --alpha1 90", ("--alpha1", "[1, 89] deg")),
    ("stability --config D", ("--config", "A, B, C")),
    ("stability --energy 700", ("--energy", "too low to walk")),
    ("table1 --case Z0.05", ("--case", "A(0.05)")),
    ("table1 --workers 0", ("--workers", ">= 1")),
    ("table1 --workers abc", ("--workers", "invalid int")),
    ("bench --seconds 0", ("--seconds", "> 0")),
    ("bench --seconds nan", ("--seconds", "not a finite number")),
    ("map --config Q", ("--config", "A, B, C")),
    ("map --energy 10", ("--energy", "too low to walk")),
    ("map --beta0 nan", ("--beta0", "finite")),
    ("map --beta0 2", ("--beta0", "[-1, 1] rad")),
    ("map --dk-step 0", ("--dk-step", "> 0")),
    ("map --dalpha-step -1", ("--dalpha-step", "> 0")),
    ("map --dk-max inf", ("--dk-max", "finite")),
    ("map --workers 0", ("--workers", ">= 1")),
    ("map --scheduler foo", ("--scheduler", "local")),
    ("map --energy abc", ("--energy", "invalid float")),
    ("gait --strides 0", ("--strides", ">= 1")),
    ("gait --config Q", ("--config", "A, B, C")),
    ("gait --energy 700", ("energy", "too low to walk")),
    ("gait --dalpha 200", ("--dalpha", "[-40, 40] deg")),
    ("gait --dk nan", ("--dk", "finite")),
    ("energy --from 10", ("--from", "too low to walk")),
    ("energy --to nan", ("--to", "finite")),
    ("energy --step 0", ("--step", "> 0")),
    ("energy --from 840 --to 800", ("--to", ">= --from")),
    ("energy --workers -2", ("--workers", ">= 1")),
    ("replay {missing}", ("no such bag",)),
    ("replay {empty} --rate 0", ("--rate", "> 0")),
    ("replay {empty} --rate nan", ("--rate", "> 0")),
    ("replay {empty} --rate abc", ("--rate", "invalid float")),
    ("replay {empty} --delay -1", ("--delay", ">= 0")),
    ("replay {corrupt}", ("cannot open bag",)),
    ("replay {empty} --topics", ("--topics", "expected at least one")),
    ("analyze-bag {missing}", ("no such bag",)),
    ("analyze-bag {empty}", ("is not a bag", "no metadata.yaml")),
    ("analyze-bag {corrupt}", ("cannot open bag",)),
    ("analyze-bag {garbage_mcap}", ("cannot open bag",)),
    ("bag-reindex {missing}", ("no such bag",)),
    ("bag-reindex {empty}", ("exactly one .mcap",)),
    ("bag-reindex {corrupt}", ("no readable MCAP",)),
    ("walk", ("invalid choice",)),
    ("solve --k3 1", ("unrecognized arguments", "--k3")),
]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> dict[str, str]:
    """Paths for the bag commands: missing, an empty dir, a corrupt bag, a garbage .mcap."""
    root = tmp_path_factory.mktemp("bad_bags")
    (root / "empty").mkdir()
    corrupt = root / "corrupt"
    corrupt.mkdir()
    (corrupt / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    (corrupt / "corrupt.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 7)
    (root / "garbage.mcap").write_bytes(b"not an mcap file at all")
    return {"missing": str(root / "missing"), "empty": str(root / "empty"),
            "corrupt": str(corrupt), "garbage_mcap": str(root / "garbage.mcap")}


@pytest.mark.parametrize(("argv", "fragments"), CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_refuses_bad_options(argv, fragments, bad_files, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # map/gait/energy would write into ./out
    args = argv.format(**bad_files).split()
    try:
        status = bslip_main(args)
    except SystemExit as exc:  # argparse errors
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2, f"exit status {status}\nstdout: {out}\nstderr: {err}"
    assert "Traceback" not in err and out == "", err
    assert err.startswith("bslip"), err
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in: {err}"
    assert list(tmp_path.iterdir()) == [], "a refused command wrote files"


# ------------------------------------------------------------------------------------------
# 2. parameter files at start-up (real processes, run concurrently, checked row by row)
# ------------------------------------------------------------------------------------------
def _yaml(**values: object) -> str:
    lines = ["/**:", "  ros__parameters:"]
    for key, value in values.items():
        lines.append(f"    {key}: {value}")
    return "\n".join(lines) + "\n"


#: name -> (file content, fragments on stderr). None = no file (missing).
FILE_CASES: dict[str, tuple[str | bytes | None, tuple[str, ...]]] = {
    "missing-file": (None, ("params file", "missing-file.yaml")),
    "malformed-yaml": ("/**:\n  ros__parameters:\n    config: [A\n  bad: : :\n",
                       ("params file", "malformed-yaml.yaml")),
    "string-for-number": (_yaml(k1='"abc"'), ("k1 = 'abc'", "finite number")),
    "nan-energy": (_yaml(energy=".nan"), ("energy = nan", "[1, 100000]")),
    "inf-dk": (_yaml(dk=".inf"), ("dk = inf", "[-40000, 40000]")),
    "unknown-config": (_yaml(config="Z"), ("config = 'Z'", "A, B, C")),
    "unknown-policy": (_yaml(policy="zigzag"), ("policy = 'zigzag'", "bo, wo")),
    "energy-too-low": (_yaml(energy=100.0), ("energy = 100 J", "too low to walk")),
    "alpha-90": (_yaml(alpha1_deg=90.0), ("alpha1_deg = 90.0", "[1, 89] deg")),
    "k-zero": (_yaml(k2=0.0), ("k2 = 0.0", "[1000, 200000] N/m")),
    "k-negative": (_yaml(k1=-5.0), ("k1 = -5.0", "[1000, 200000] N/m")),
    "l0-zero": (_yaml(l01=0.0), ("l01 = 0.0", "[0.1, 3] m")),
    "alpha-zero": (_yaml(alpha2_deg=0.0), ("alpha2_deg = 0.0", "[1, 89] deg")),
    "psi0-range": (_yaml(psi0_deg=1000.0), ("psi0_deg", "[-360, 360]")),
    # node settings
    "sim-placement": (_yaml(leg_placement="teleport"), ("leg_placement", "bo, wo, external")),
    "sim-rate-zero": (_yaml(publish_rate=0.0), ("publish_rate = 0.0", "[1, 10000]")),
    "sim-start": (_yaml(start="sideways"), ("start = 'sideways'", "periodic, xc")),
    "sim-start-xc": (_yaml(start_xc="[1.0, 2.0]"), ("start_xc", "5 finite numbers")),
    "sim-rtf-string": (_yaml(real_time_factor='"fast"'), ("real_time_factor", "[0, 1000]")),
    "ana-executor": (_yaml(executor="foo"), ("executor = 'foo'", "one of", "events", "single")),
    "ana-chunk": (_yaml(chunk_seconds=0.0), ("chunk_seconds", "[0.01, 10]")),
    "ana-bag-name": (_yaml(bag_name="../escape"), ("bag_name", "no '/', no '..'")),
    "ana-output-dir": (_yaml(output_dir="{afile}"), ("output_dir", "afile")),
    "ana-topics": (_yaml(topics='["odom", "x:nope_msgs/msg/Nothing"]'),
                   ("topics entry", "not a message type of the installed")),
    # unknown parameters (issue 12) and files that are no params file (issue 14)
    "typo-wildcard": (_yaml(dbeta_dge=2.0), ("unknown parameter 'dbeta_dge'", "/** block",
                                             "did you mean 'dbeta_deg'")),
    "typo-sim-block": ("bslip_simulator:\n  ros__parameters:\n    max_stides: 5\n",
                       ("unknown parameter 'max_stides'", "did you mean 'max_strides'")),
    "typo-ana-block": ("bslip_analyzer:\n  ros__parameters:\n    chunk_secs: 1.0\n",
                       ("unknown parameter 'chunk_secs'", "did you mean 'chunk_seconds'")),
    "not-utf8": (b"\xff\xfe\x00/**:\n  ros__parameters:\n    energy: 820.0\n",
                 ("not UTF-8 text", "0xff at offset 0")),
    "no-node": ("bslip_simulatr:\n  ros__parameters:\n    lockstep: true\n",
                ("bslip_simulatr", "did you mean 'bslip_simulator'")),
    # a file with bslip blocks that match no node here (a bare name under another namespace)
    "other-ns-only": ("/robot9/bslip_simulator:\n  ros__parameters:\n    lockstep: true\n"
                      "/robot9/bslip_controller:\n  ros__parameters:\n    policy: bo\n"
                      "/robot9/bslip_analyzer:\n  ros__parameters:\n    record: true\n"
                      "/robot9/bslip_heartbeat:\n  ros__parameters:\n    rate: 2.0\n",
                      ("names no node this executable runs", "robot9")),
}

#: -p rows: name -> (-p argument, fragments on stderr)
P_CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "p-typo": ("max_stides:=5", ("-p max_stides", "did you mean 'max_strides'")),
    "p-typo-node": ("bslip_simulator:dbeta_dge:=1.0", ("dbeta_dge", "did you mean 'dbeta_deg'")),
    "p-typo-policy": ("polcy:=wo", ("-p polcy", "did you mean 'policy'")),
    "p-typo-rate": ("rat:=5.0", ("-p rat", "did you mean 'rate'")),
    "p-rate-range": ("rate:=0.0", ("rate = 0.0", "[0.1, 1000] Hz")),
}

COMMON = ("missing-file", "malformed-yaml", "string-for-number", "nan-energy",
          "unknown-config", "unknown-policy", "energy-too-low", "alpha-90", "typo-wildcard",
          "not-utf8", "other-ns-only")
NODE_CASES = {
    "bslip-simulator": COMMON + ("k-negative", "l0-zero", "sim-placement", "sim-rate-zero",
                                 "sim-start", "sim-start-xc", "sim-rtf-string", "typo-sim-block",
                                 "no-node", "p-typo", "p-typo-node"),
    "bslip-controller": ("missing-file", "malformed-yaml", "string-for-number", "nan-energy",
                         "unknown-policy", "energy-too-low", "k-zero", "alpha-zero",
                         "psi0-range", "typo-wildcard", "not-utf8", "other-ns-only",
                         "p-typo-policy"),
    "bslip-heartbeat": ("missing-file", "not-utf8", "other-ns-only", "p-typo-rate",
                        "p-rate-range"),
    "bslip-analyzer": COMMON + ("inf-dk", "ana-executor", "ana-chunk", "ana-bag-name",
                                "ana-output-dir", "ana-topics", "typo-ana-block"),
    "bslip-bringup": ("missing-file", "malformed-yaml", "string-for-number", "energy-too-low",
                      "sim-rate-zero", "ana-bag-name", "typo-wildcard", "typo-sim-block",
                      "typo-ana-block", "not-utf8", "no-node", "p-typo", "p-typo-node"),
}
STARTUP_ROWS = [(exe, case) for exe, cases in NODE_CASES.items() for case in cases]


@pytest.fixture(scope="module")
def startup_results(tmp_path_factory) -> dict[tuple[str, str], tuple[int, str, str, str]]:
    """Run every start-up row (3 at a time); (exe, case) -> (status, stdout, stderr, cwd)."""
    root = tmp_path_factory.mktemp("startup")
    afile = root / "afile"
    afile.write_text("a file where output_dir should be a directory\n")
    files = {}
    for case, (content, _) in FILE_CASES.items():
        path = root / f"{case}.yaml"
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif content is not None:
            path.write_text(content.replace("{afile}", str(afile)))
        files[case] = path

    def run(row: tuple[str, str]) -> tuple[int, str, str, str]:
        exe, case = row
        cwd = root / f"cwd-{exe}-{case}"
        cwd.mkdir()
        ros = ["-p", P_CASES[case][0]] if case in P_CASES else ["--params-file", str(files[case])]
        proc = subprocess.run(
            [str(BIN / exe), "--ros-args", *ros],
            cwd=cwd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=90)
        return proc.returncode, proc.stdout, proc.stderr, str(cwd)

    with ThreadPoolExecutor(max_workers=3) as pool:
        return dict(zip(STARTUP_ROWS, pool.map(run, STARTUP_ROWS), strict=True))


@pytest.mark.ros
@pytest.mark.parametrize(("exe", "case"), STARTUP_ROWS, ids=[f"{e}-{c}" for e, c in STARTUP_ROWS])
def test_node_refuses_bad_parameter_file(exe, case, startup_results):
    status, out, err, cwd = startup_results[(exe, case)]
    report = f"{exe} {case}: exit {status}\nstdout: {out}\nstderr: {err}"
    assert status == 2, report
    assert "Traceback" not in err + out, report
    ours = [line for line in err.splitlines() if line.startswith(f"{exe}: error: ")]
    assert len(ours) == 1, report  # one clear line (rcl may add its own [ERROR] line)
    for fragment in (P_CASES[case][1] if case in P_CASES else FILE_CASES[case][1]):
        assert fragment in ours[0], f"{fragment!r} not in {ours[0]!r}"
    # nothing written, except that bringup starts the analyzer first (default output_dir
    # ./bags), whose empty bag is closed when a later node refuses to start
    allowed = {"bags"} if exe == "bslip-bringup" else set()
    assert {p.name for p in Path(cwd).iterdir()} <= allowed, f"{exe} wrote into cwd: {report}"


def test_bringup_refuses_bad_options():
    for argv, fragment in ((["--strides", "-1"], "--strides -1: must be an integer >= 0"),
                           (["--strides", "abc"], "invalid int value: 'abc'")):
        proc = subprocess.run([str(BIN / "bslip-bringup"), *argv], capture_output=True,
                              text=True, timeout=60, stdin=subprocess.DEVNULL)
        assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr


# ------------------------------------------------------------------------------------------
# 3. + 4. run-time parameter updates and service requests (three nodes over DDS)
# ------------------------------------------------------------------------------------------
#: walker parameters, the same on every node: (name, bad value, fragments of the reason)
WALKER_UPDATES: list[tuple[str, object, tuple[str, ...]]] = [
    ("k1", 0.0, ("k1", "[1000, 200000] N/m")),
    ("k1", -5.0, ("k1", "[1000, 200000] N/m")),
    ("k2", math.inf, ("k2", "finite number")),
    ("l01", 0.0, ("l01", "[0.1, 3] m")),
    ("l02", -0.5, ("l02", "[0.1, 3] m")),
    ("alpha1_deg", 0.0, ("alpha1_deg", "[1, 89] deg")),
    ("alpha2_deg", 90.0, ("alpha2_deg", "[1, 89] deg")),
    ("alpha1_deg", 120.0, ("alpha1_deg", "[1, 89] deg")),
    ("energy", math.nan, ("energy", "[1, 100000]")),
    ("energy", math.inf, ("energy", "[1, 100000]")),
    ("energy", "lots", ("energy", "[1, 100000]")),
    ("energy", 100.0, ("energy", "too low to walk")),
    ("dk", "abc", ("dk", "[-40000, 40000]")),
    ("dk", 1.0e9, ("dk", "[-40000, 40000]")),
    ("beta0", True, ("beta0", "[-1, 1]")),
    ("config", "Z", ("config", "A, B, C")),
    ("config", 3, ("config", "A, B, C")),
    ("policy", "zigzag", ("policy", "bo, wo")),
]
NODE_UPDATES: dict[str, list[tuple[str, object, tuple[str, ...]]]] = {
    SIM: [
        ("publish_rate", 0.0, ("publish_rate", "[1, 10000]")),
        ("publish_rate", math.nan, ("publish_rate", "[1, 10000]")),
        ("command_timeout", -1.0, ("command_timeout", "[0.001, 3600]")),
        ("leg_placement", "teleport", ("leg_placement", "bo, wo, external")),
        ("real_time_factor", "fast", ("real_time_factor", "[0, 1000]")),
        ("start_xc", [1.0, 2.0], ("start_xc", "5 finite numbers")),
        ("max_strides", 1.5, ("max_strides", "integer")),
        ("qos_depth", 10, ("qos_depth", "read-only")),
    ],
    CTRL: [("psi0_deg", 1000.0, ("psi0_deg", "[-360, 360]"))],
    ANA: [
        ("bag_name", "../escape", ("bag_name", "no '/', no '..'")),
        ("bag_name", "a/b", ("bag_name", "no '/', no '..'")),
        ("chunk_seconds", 0.0, ("chunk_seconds", "[0.01, 10]")),
        ("radius_window", 0, ("radius_window", "[1, 100000]")),
        ("executor", "single", ("executor", "read-only")),
        ("record", "yes", ("record", "true or false")),
    ],
}


_RANGE = re.compile(r"^\[(\S+), (\S+)\]$")
_RCLPY_RANGE = re.compile(r"out of range\.? Min: (\S+), Max: (\S+), value")


def _names(fragment: str, reason: str) -> bool:
    """``fragment`` is in ``reason``; a range ``[a, b]`` may also be stated by rclpy's own
    descriptor check ("Parameter x out of range Min: a, Max: b, value: v"), which answers
    before the node's callback for a number outside the declared FloatingPointRange."""
    if fragment in reason:
        return True
    ours, theirs = _RANGE.match(fragment), _RCLPY_RANGE.search(reason)
    return bool(ours and theirs) and all(
        float(a) == float(b) for a, b in zip(ours.groups(), theirs.groups(), strict=True))


def _value(pv) -> object:
    """A ParameterValue message as a Python value (NaN stays NaN)."""
    return {
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(pv.string_array_value),
    }.get(pv.type, lambda: None)()


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.fixture(scope="module")
def running_nodes(tmp_path_factory):
    """Simulator (BO in-process, real time, 100 Hz), controller and analyzer, running."""
    from ros_helpers import start_node

    root = tmp_path_factory.mktemp("running")
    work = root / "work"
    work.mkdir()
    procs = {
        SIM: start_node(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                                  publish_rate=100.0, markers_rate=0.0), "sim", root / "logs"),
        CTRL: start_node(node_args("bslip-controller", CTRL, "walker.yaml"), "ctrl",
                         root / "logs"),
        ANA: start_node(node_args("bslip-analyzer", ANA, "walker.yaml",
                                  output_dir=str(work / "bags"), bag_name="inputs"), "ana",
                        root / "logs"),
    }
    yield procs, work
    stop_all(procs.values())


@pytest.mark.ros
@pytest.mark.parametrize("node", [SIM, CTRL, ANA])
def test_bad_runtime_updates_are_refused_and_the_node_keeps_running(node, running_nodes,
                                                                    ros_node):
    procs, _work = running_nodes
    proc = procs[node]
    table = WALKER_UPDATES + NODE_UPDATES[node]
    names = sorted({name for name, _, _ in table})
    before = [_value(v) for v in get_parameters(ros_node, node, *names)]
    assert all(v is not None for v in before), (names, before, node_output(proc))

    for name, value, fragments in table:
        (result,) = set_parameters(ros_node, node, **{name: value})
        assert not result.successful, f"{node}: {name} = {value!r} was accepted"
        for fragment in fragments:
            assert _names(fragment, result.reason), \
                f"{node}: {name} = {value!r}: {result.reason!r}"

    after = [_value(v) for v in get_parameters(ros_node, node, *names)]
    changed = [(n, a, b) for n, a, b in zip(names, before, after, strict=True) if not _same(a, b)]
    assert not changed, f"{node}: refused updates changed values: {changed}"

    # still working with the previous values
    if node == ANA:
        answer = call(ros_node, Trigger, f"/{ANA}/find_periodic_solution", Trigger.Request(),
                      timeout=30.0)
        assert answer.success, answer.message
        xc = json.loads(answer.message)["x_c"]
        core = find_periodic(reference_walker("A", 0.05)).xc
        assert abs(xc["v"] - core[2]) < 1e-9 and abs(xc["z"] - core[0]) < 1e-9
    else:
        # the controller answers the simulator's swing requests (2 per stride)
        topic, msg_type = ("odom", Odometry) if node == SIM else ("leg1/placement",
                                                                    Vector3Stamped)
        got: list = []
        ros_node.node.create_subscription(msg_type, topic, got.append, 100)
        assert spin_until(ros_node.executor, lambda: len(got) >= 2, 20.0), node_output(proc)
    assert proc.poll() is None, node_output(proc)


@pytest.mark.ros
def test_unanswerable_service_requests_say_why(running_nodes, ros_node):
    procs, _work = running_nodes

    def trigger(node: str, service: str) -> Trigger.Response:
        return call(ros_node, Trigger, f"/{node}/{service}", Trigger.Request(), timeout=60.0)

    # a valid walker without a periodic gait (continuation fails): the simulator accepts it
    # (the gait check runs outside the on-set callback) and sets it back once the check
    # fails (test_parameter_updates.py has the report); the analyzer's service says why
    before = get_parameters(ros_node, SIM, "energy")[0].double_value
    (r,) = set_parameters(ros_node, SIM, energy=900.0)
    assert r.successful, r.reason
    deadline = time.monotonic() + 60.0
    while get_parameters(ros_node, SIM, "energy")[0].double_value != before:
        assert time.monotonic() < deadline, "the gaitless energy was never set back"
        time.sleep(0.2)
    (r,) = set_parameters(ros_node, ANA, energy=900.0)
    assert r.successful, r.reason
    answer = trigger(ANA, "find_periodic_solution")
    assert not answer.success and "no periodic solution" in answer.message, answer.message
    (r,) = set_parameters(ros_node, ANA, energy=816.0)
    assert r.successful and trigger(ANA, "find_periodic_solution").success

    # recording services out of order
    assert not (a := trigger(ANA, "start_recording")).success and "already recording" in \
        a.message, a.message
    assert (a := trigger(ANA, "stop_recording")).success, a.message
    assert not (a := trigger(ANA, "stop_recording")).success and "not recording" in a.message
    assert (a := trigger(ANA, "start_recording")).success, a.message
    assert Path(json.loads(a.message)["bag"]).name == "inputs_1"  # the name was taken
    # the simulator's reset always answers
    assert (a := trigger(SIM, "reset")).success, a.message

    # nothing crashed, and nothing reached stderr as a traceback
    time.sleep(0.5)
    for proc in procs.values():
        assert proc.poll() is None, node_output(proc)
    for proc, status in zip(procs.values(), stop_all(procs.values(), signal.SIGINT),
                            strict=True):
        assert status == 0, node_output(proc)
        text = proc.stderr_path.read_text() + proc.stdout_path.read_text()
        assert "Traceback" not in text, node_output(proc)
