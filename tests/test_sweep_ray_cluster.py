"""The ray backend on a real two-node Ray cluster, with the second node killed mid-sweep.

A head and a second node are started with ``ray start`` (two raylets on this machine, every
address on loopback), a small ``fiasco-sim sweep --backend ray --address`` of real episodes is
submitted, and the second node's raylet is SIGKILLed while it runs one of the sweep's runs:

- with Ray's retries (the default) the lost run is retried on the head and the sweep finishes;
- with ``--ray-retries 0`` the sweep ends with the lost run named and a one-line hint, keeps
  the finished records, and rerunning the same command runs only the lost run.

Both must end with complete records only and the summary and records (``without_timings``) of
a one-machine run of the same grid.

Loopback: Ray 2.61 rewrites a literal ``127.0.0.1`` (``--node-ip-address``, ``--address``,
``ray.init(address=...)``) to the machine's routable address (``resolve_ip_for_localhost``), and
the only switch that stops it (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``) forbids worker nodes. So
the cluster lives on another loopback address, 127.0.0.2 (all of 127.0.0.0/8 is ``lo``), which
Ray leaves alone; the test checks that every node registered with it and that no TCP connection
of any Ray process of the test leaves 127.0.0.0/8. Every process the test starts is in one of
its own sessions and is SIGKILLed at the end, pass or fail.
"""

from __future__ import annotations

import ipaddress
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from fiasco_sim.experiment.record import read_record, without_timings

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
IP = "127.0.0.2"
#: A small store and two 30 s intervals: a run takes a few seconds.
QUICK = [
    "world.n_classes=6",
    "world.n_containers=16",
    "protocol.procedural_train_per_class=6",
    "protocol.procedural_test_per_class=2",
    "protocol.procedural_image_size=64",
    "protocol.n_intervals=2",
    "protocol.interval_s=30",
]
N_SEEDS = 3


def _ray_cli() -> str:
    pytest.importorskip("ray")
    found = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    if found is None:
        pytest.skip("the ray command is not installed")
    return found


def _free_ports(n: int) -> list[int]:
    """``n`` distinct ports free on ``IP`` now (held open together so they differ)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind((IP, 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _session_pids(sid: int) -> list[int]:
    """Live processes of session ``sid`` (a ``ray start`` and everything it started)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


def _cmdline(pid: int) -> str:
    try:
        return (
            (Path("/proc") / str(pid) / "cmdline")
            .read_bytes()
            .replace(b"\0", b" ")
            .decode(errors="replace")
        )
    except OSError:
        return ""


def _kill_session(sid: int) -> None:
    for _ in range(20):
        pids = _session_pids(sid)
        if not pids:
            return
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.1)


class _Cluster:
    """``ray start`` processes of one test, each in its own session (its id: the launcher's pid)."""

    def __init__(self, ray: str, tmp: Path, env: dict[str, str]) -> None:
        self.ray, self.tmp, self.env = ray, tmp, env
        self.procs: list[subprocess.Popen[bytes]] = []
        self.port = 0

    def _start(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        ports = _free_ports(6 + 16)
        args += [
            f"--node-manager-port={ports[0]}",
            f"--object-manager-port={ports[1]}",
            f"--dashboard-agent-listen-port={ports[2]}",
            f"--dashboard-agent-grpc-port={ports[3]}",
            f"--runtime-env-agent-port={ports[4]}",
            f"--metrics-export-port={ports[5]}",
            "--worker-port-list=" + ",".join(map(str, ports[6:])),
            "--disable-usage-stats",
            "--block",
        ]
        log = open(self.tmp / f"{name}.log", "wb")
        proc = subprocess.Popen(
            [self.ray, "start", *args],
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        self.procs.append(proc)
        return proc

    def start_head(self) -> None:
        self.port, dashboard = _free_ports(2)
        self._start(
            "head",
            [
                "--head",
                f"--node-ip-address={IP}",
                f"--port={self.port}",
                f"--dashboard-port={dashboard}",
                "--include-dashboard=false",
                "--num-cpus=1",
                f"--temp-dir={self.tmp / 'ray'}",
            ],
        )

    def start_node(self, name: str) -> subprocess.Popen[bytes]:
        """A second node: one CPU and a resource of its own (``name``), so it can be told apart."""
        return self._start(
            name,
            [
                f"--address={self.address}",
                f"--node-ip-address={IP}",
                "--num-cpus=1",
                "--resources=" + json.dumps({name: 1}),
            ],
        )

    @property
    def address(self) -> str:
        return f"{IP}:{self.port}"

    def wait_nodes(self, n: int, timeout: float = 120) -> list[dict]:
        """Block until exactly ``n`` nodes are alive (after a kill the head lists the dead node as
        alive until its health checks fail); their (address, resources), from a separate driver."""
        script = textwrap.dedent(f"""
            import json, time, ray
            ray.init(address={self.address!r}, log_to_driver=False)
            deadline = time.monotonic() + {timeout}
            while True:
                alive = [n for n in ray.nodes() if n["Alive"]]
                if len(alive) == {n} or time.monotonic() > deadline:
                    break
                time.sleep(0.5)
            print(json.dumps([
                {{"ip": n["NodeManagerAddress"], "resources": n["Resources"]}} for n in alive
            ]))
        """)
        out = subprocess.run(
            [sys.executable, "-c", script],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout + 60,
            start_new_session=True,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        nodes = json.loads(out.stdout.strip().splitlines()[-1])
        assert len(nodes) == n, (nodes, self.logs())
        return nodes

    def pids(self) -> list[int]:
        return [pid for proc in self.procs for pid in _session_pids(proc.pid)]

    def logs(self) -> str:
        return "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-1500:]}"
            for p in sorted(self.tmp.glob("*.log"))
        )

    def stop(self) -> None:
        for proc in self.procs:
            _kill_session(proc.pid)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass


def _raylet(node: subprocess.Popen[bytes]) -> int:
    pids = [p for p in _session_pids(node.pid) if "/raylet/raylet " in _cmdline(p)]
    assert len(pids) == 1, pids
    return pids[0]


def _running_run(node: subprocess.Popen[bytes]) -> int | None:
    """The pid of a Ray worker of ``node`` running a sweep run now (its title is the task's)."""
    for pid in _session_pids(node.pid):
        if _cmdline(pid).startswith("ray::_execute"):
            return pid
    return None


def _remote_addresses(pids: list[int]) -> set[str]:
    """Remote IPv4 addresses of the TCP connections that processes ``pids`` hold open."""
    inodes: set[str] = set()
    for pid in pids:
        try:
            for fd in (Path("/proc") / str(pid) / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    remote = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if cols[9] not in inodes or cols[3] == "0A":  # 0A: listening, no peer
                continue
            addr = cols[2].split(":")[0]
            raw = bytes.fromhex(addr)
            if len(raw) == 4:
                remote.add(str(ipaddress.IPv4Address(raw[::-1])))
            else:  # IPv6: four little-endian 32-bit words
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                ip6 = ipaddress.IPv6Address(words)
                remote.add(str(ip6.ipv4_mapped or ip6))
    return remote


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[_Cluster]:
    ray = _ray_cli()
    short = Path(tempfile.mkdtemp(prefix="fsray", dir="/tmp"))  # Ray's socket paths must stay short
    env = dict(
        os.environ,
        RAY_AUTH_TOKEN=secrets.token_hex(32),
        RAY_USAGE_STATS_ENABLED="0",
        PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p),
        OMP_NUM_THREADS="1",
        LP_NUM_THREADS="1",
        FIASCO_THREADS="1",
    )
    env.pop("RAY_ADDRESS", None)
    c = _Cluster(ray, short, env)
    try:
        yield c
    finally:
        c.stop()
        leftover = [(pid, _cmdline(pid)[:80]) for pid in c.pids()]
        shutil.rmtree(short, ignore_errors=True)
        assert not leftover, leftover


def _sweep_args(out: Path, *extra: str) -> list[str]:
    sets = [a for o in QUICK for a in ("--set", o)]
    return [
        sys.executable,
        "-m",
        "fiasco_sim.cli",
        "sweep",
        "store_procedural",
        *sets,
        "--seeds",
        str(N_SEEDS),
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def _records(out: Path) -> dict[str, dict]:
    found = {}
    for path in sorted(out.glob("runs/*/record.json")):
        record = read_record(path)
        assert record is not None, f"{path} is not a complete record"
        found[path.parent.name] = without_timings(record)
    assert not list(out.rglob(".*tmp*")), "temporary files left behind"
    return found


def _sweep_killing(
    c: _Cluster, node: subprocess.Popen[bytes], out: Path, *extra: str
) -> subprocess.CompletedProcess[str]:
    """Submit the sweep to the cluster, SIGKILL ``node``'s raylet while it runs a run, wait."""
    with open(out.parent / f"{out.name}.log", "w+") as log:
        driver = subprocess.Popen(
            _sweep_args(out, "--backend", "ray", "--address", c.address, *extra),
            env=c.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        try:
            deadline = time.monotonic() + 180
            while _running_run(node) is None:
                assert driver.poll() is None and time.monotonic() < deadline, (
                    "no run reached the second node"
                )
                time.sleep(0.1)
            time.sleep(1.0)  # well inside the run (imports and the store built), not at its edge
            victim = _running_run(node)
            assert victim is not None, "the second node's run ended before the kill"
            in_flight = len(list(out.glob("runs/*/record.json")))
            assert in_flight < N_SEEDS
            connections = _remote_addresses(c.pids() + _session_pids(driver.pid))
            os.kill(_raylet(node), signal.SIGKILL)
            rc = driver.wait(timeout=400)
        finally:
            _kill_session(driver.pid)
        log.seek(0)
        text = log.read()
    assert connections and all(ipaddress.ip_address(a).is_loopback for a in connections), (
        connections
    )
    return subprocess.CompletedProcess(driver.args, rc, text, "")


def test_sweep_survives_a_lost_ray_node(cluster: _Cluster, tmp_path: Path) -> None:
    env = cluster.env
    # the one-machine reference
    ref = tmp_path / "one_machine"
    done = subprocess.run(
        _sweep_args(ref, "--workers", "2"), env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout + done.stderr
    expected = _records(ref)
    assert len(expected) == N_SEEDS

    cluster.start_head()
    node_a = cluster.start_node("node_a")
    nodes = cluster.wait_nodes(2)
    assert {n["ip"] for n in nodes} == {IP}
    assert any("node_a" in n["resources"] for n in nodes)

    # 1. Ray retries the lost run on the head; the sweep finishes
    retried = tmp_path / "retried"
    result = _sweep_killing(cluster, node_a, retried)
    assert result.returncode == 0, result.stdout + cluster.logs()
    assert f"{N_SEEDS} runs done, 0 already finished, 0 failed" in result.stdout
    assert _records(retried) == expected
    assert (retried / "summary.csv").read_text() == (ref / "summary.csv").read_text()
    assert node_a.wait(timeout=60) is not None  # the node is gone, not just its raylet
    assert len(cluster.wait_nodes(1)) == 1

    # 2. no retries: the sweep stops naming the lost run; the same command resumes it
    node_b = cluster.start_node("node_b")
    cluster.wait_nodes(2)
    stopped = tmp_path / "stopped"
    result = _sweep_killing(cluster, node_b, stopped, "--ray-retries", "0")
    assert result.returncode == 1, result.stdout + cluster.logs()
    assert f"{N_SEEDS - 1} runs done, 0 already finished, 1 failed" in result.stdout
    assert (
        "lost with its Ray worker or node" in result.stdout
        and "after 1 try (no retries)" in result.stdout
    )
    assert "run the same command again" in result.stdout
    kept = _records(stopped)
    assert len(kept) == N_SEEDS - 1 and all(expected[k] == v for k, v in kept.items())
    cluster.wait_nodes(1)
    again = subprocess.run(
        _sweep_args(stopped, "--backend", "ray", "--address", cluster.address),
        env=env,
        capture_output=True,
        text=True,
        timeout=400,
        start_new_session=True,
    )
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"1 runs done, {N_SEEDS - 1} already finished, 0 failed" in again.stdout
    assert _records(stopped) == expected
    assert (stopped / "summary.csv").read_text() == (ref / "summary.csv").read_text()
