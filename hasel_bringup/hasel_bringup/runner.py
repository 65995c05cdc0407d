"""Process runner: start a whole graph from one YAML description. Imports no ROS.

``launch`` does not exist in this environment, so this is a small stand-in::

    hasel_run hasel_bringup/config/sim_graph.yaml      # or sim_graph_fast.yaml (lock-step)
              [--set recorder.bag_name=run1] [--log-dir out/logs]

Every node is a separate process (its console script, with ``--ros-args``
built from the description). The runner

* starts the nodes in the listed order; a node with ``ready`` waits until that
  regex appears in its output (bounded by ``ready_timeout_s``) before the
  next one starts;
* prefixes every child's output with ``[name]`` and also keeps a log file per
  node;
* on Ctrl-C / SIGTERM stops every child with SIGINT (in reverse start order,
  ``stop_last`` nodes -- the recorder -- after the others), waits, escalates
  to SIGTERM and SIGKILL only after ``stop_timeout_s``;
* restarts only a node with ``respawn: true`` (launch_ros's ``respawn`` and
  ``respawn_delay``): it is started again ``respawn_delay_s`` after it exited,
  and the graph goes on. Any other child that exits by itself ends the whole
  graph. That is a normal end (exit code 0) only for a node with ``ends_graph:
  true`` that exited with 0; otherwise the runner reports which node died and
  exits 1. Which nodes may be respawned safely is in docs/driver.md ("Faults and
  the graph's reaction"): a respawned controller finds a latched output and
  cannot re-energise it, a respawned driver starts disarmed;
* prints where the bag is (the recorder's ``recorder: BAG <path>`` line).

Description format (see ``hasel_bringup/config/sim_graph.yaml``)::

    name: sim_graph
    env: {VAR: value}              # added to every child's environment
    use_sim_time: true             # -p use_sim_time:=true for nodes without clock_source
    nodes:
      - name: sim                  # unique; also the key for --set name.param=value
        exe: hasel_sim             # lib/<pkg>/<exe> on AMENT_PREFIX_PATH (or <pkg>/<exe>), else PATH
        params_file: pkg://hasel_sim/config/sim.yaml   # or a path (relative to the YAML)
        params: {real_time_factor: 0.0}
        args: []                   # extra command-line arguments
        clock_source: true
        ready: "hasel_sim READY"
        ends_graph: false
        stop_last: false
        nice: 0                    # scheduling priority (-20..19, lower = sooner; below 0
                                   # needs CAP_SYS_NICE: without it the node runs at 0
                                   # and `nice` says so in its log)
        cpus: "0"                  # CPU affinity (taskset list, e.g. "0" or "0-1"); ignored
                                   # where taskset is missing or a CPU does not exist
        respawn: false             # start it again when it exits (not with ends_graph)
        respawn_delay_s: 0.0       # ... this long after it exited, s
        rt_priority: 0             # 1..98: run under SCHED_FIFO at this priority (chrt -f),
                                   # for the real-time latency chain; 0 = normal scheduling.
                                   # Without the privilege (CAP_SYS_NICE or an rtprio
                                   # limit) or chrt, the node runs normally and the runner
                                   # says so. Never for a lock-step (as fast as possible)
                                   # node: a busy SCHED_FIFO process starves its core.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

__all__ = ["GraphDescription", "GraphError", "GraphRunner", "NodeSpec", "main",
           "resolve_path"]

_REPO_ROOT = Path(__file__).resolve().parents[2]
_NODE_KEYS = {"name", "exe", "params_file", "params", "args", "clock_source", "ready",
              "ready_timeout_s", "ends_graph", "stop_last", "env", "nice", "cpus",
              "rt_priority", "respawn", "respawn_delay_s"}
_GRAPH_KEYS = {"name", "env", "use_sim_time", "nodes", "stop_timeout_s", "description"}


def _cpus_exist(cpus: str) -> bool:
    """Whether every CPU of a taskset list is one this process may run on."""
    allowed = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
    want = set()
    for part in cpus.split(","):
        lo, _, hi = part.partition("-")
        want.update(range(int(lo), int(hi or lo) + 1))
    return bool(allowed) and want <= allowed


_RT_ALLOWED: dict = {}


def rt_allowed(priority: int) -> bool:
    """Whether this process may start a child under SCHED_FIFO at ``priority`` (tried
    once with ``chrt -f <priority> true``; cached)."""
    if priority not in _RT_ALLOWED:
        chrt = shutil.which("chrt")
        ok = False
        if chrt:
            try:
                ok = subprocess.run([chrt, "-f", str(priority), "true"], capture_output=True,
                                    timeout=10).returncode == 0
            except (OSError, subprocess.SubprocessError):
                ok = False
        _RT_ALLOWED[priority] = ok
    return _RT_ALLOWED[priority]


class GraphError(RuntimeError):
    """A bad description, a node that cannot start, or a node that died."""


def resolve_path(ref: str, base_dir: Path) -> Path:
    """``pkg://<pkg>/<rel>`` -> the package's share folder (ament prefixes, then the
    repo's source folder); a relative path -> relative to ``base_dir``."""
    if ref.startswith("pkg://"):
        pkg, _, rel = ref[len("pkg://"):].partition("/")
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        for cand in [Path(p) / "share" / pkg / rel for p in prefixes] + [_REPO_ROOT / pkg / rel]:
            if cand.exists():
                return cand
        raise GraphError(f"{ref}: not found in share/{pkg} on AMENT_PREFIX_PATH nor in "
                         f"{_REPO_ROOT / pkg}")
    path = Path(ref)
    return path if path.is_absolute() else (base_dir / path).resolve()


def find_executable(exe: str) -> str | None:
    """Where ``ros2 run`` would find ``exe``: ``<prefix>/lib/<pkg>/<exe>`` for each
    prefix of AMENT_PREFIX_PATH (``exe`` may be ``<pkg>/<exe>`` to pick the package),
    then next to this Python and on PATH (this workspace's .venv/bin)."""
    pkg, _, name = exe.rpartition("/")
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        for cand in ([prefix / "lib" / pkg / name] if pkg
                     else sorted((prefix / "lib").glob(f"*/{name}"))):
            if cand.is_file() and os.access(cand, os.X_OK):
                return str(cand)
    if pkg:
        return None
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else shutil.which(name)


def _param_literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f'"{v}"' if isinstance(v, str) else _param_literal(v)
                               for v in value) + "]"
    return str(value)


@dataclass
class NodeSpec:
    """One node of a graph description (see the module docstring)."""

    name: str
    exe: str
    params_file: str = ""
    params: dict = field(default_factory=dict)
    args: list = field(default_factory=list)
    clock_source: bool = False
    ready: str = ""
    ready_timeout_s: float = 30.0
    ends_graph: bool = False
    stop_last: bool = False
    env: dict = field(default_factory=dict)
    nice: int = 0
    cpus: str = ""
    rt_priority: int = 0
    respawn: bool = False
    respawn_delay_s: float = 0.0

    def argv(self, base_dir: Path, use_sim_time: bool, priorities: bool = True) -> list:
        found = find_executable(self.exe)
        if found is None:
            raise GraphError(f"node {self.name!r}: executable {self.exe!r} not found in "
                             "lib/<pkg>/ of AMENT_PREFIX_PATH, next to this Python, nor on PATH "
                             "(run bash scripts/setup.sh, or source your ROS workspace?)")
        if isinstance(self.nice, bool) or not isinstance(self.nice, int) or \
                not -20 <= self.nice <= 19:
            raise GraphError(f"node {self.name!r}: nice must be an integer in -20..19, got "
                             f"{self.nice!r}")
        # coreutils nice execs the node (same pid); without the privilege for a
        # negative value it prints a warning and runs the node at the inherited priority
        prefix = (["nice", "-n", str(self.nice)]
                  if priorities and self.nice and shutil.which("nice") else [])
        cpus = str(self.cpus).strip()
        if cpus and not re.fullmatch(r"\d+(-\d+)?(,\d+(-\d+)?)*", cpus):
            raise GraphError(f"node {self.name!r}: cpus must be a CPU list like '0' or "
                             f"'0-1,3', got {self.cpus!r}")
        if priorities and cpus and shutil.which("taskset") and _cpus_exist(cpus):
            prefix += ["taskset", "-c", cpus]
        rt = self.rt_priority
        if isinstance(rt, bool) or not isinstance(rt, int) or not 0 <= rt <= 98:
            raise GraphError(f"node {self.name!r}: rt_priority must be an integer in 0..98 "
                             f"(0 = normal scheduling), got {rt!r}")
        if priorities and rt and rt_allowed(rt):
            prefix += [shutil.which("chrt"), "-f", str(rt)]
        argv = [*prefix, found, *map(str, self.args), "--ros-args"]
        if self.params_file:
            argv += ["--params-file", str(resolve_path(self.params_file, base_dir))]
        params = dict(self.params)
        if use_sim_time and not self.clock_source:
            params.setdefault("use_sim_time", True)
        for k, v in params.items():
            argv += ["-p", f"{k}:={_param_literal(v)}"]
        return argv


@dataclass
class GraphDescription:
    """A parsed graph YAML."""

    name: str
    nodes: list
    env: dict
    use_sim_time: bool
    base_dir: Path
    stop_timeout_s: float = 15.0

    @classmethod
    def load(cls, path, overrides=()) -> GraphDescription:
        """Read a description; ``overrides`` are ``node.param=value`` strings."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise GraphError(f"cannot read graph description {path}: {exc}") from exc
        return cls.from_dict(data, base_dir=path.resolve().parent, overrides=overrides)

    @classmethod
    def from_dict(cls, data, base_dir=Path("."), overrides=()) -> GraphDescription:
        if not isinstance(data, dict) or not isinstance(data.get("nodes"), list):
            raise GraphError("a graph description is a mapping with a 'nodes' list")
        unknown = set(data) - _GRAPH_KEYS
        if unknown:
            raise GraphError(f"unknown graph keys {sorted(unknown)}; allowed: {sorted(_GRAPH_KEYS)}")
        nodes = []
        for i, nd in enumerate(data["nodes"]):
            if not isinstance(nd, dict) or "name" not in nd or "exe" not in nd:
                raise GraphError(f"node #{i} needs at least 'name' and 'exe'")
            bad = set(nd) - _NODE_KEYS
            if bad:
                raise GraphError(f"node {nd['name']!r}: unknown keys {sorted(bad)}; allowed: "
                                 f"{sorted(_NODE_KEYS)}")
            spec = NodeSpec(**{k: v for k, v in nd.items()})
            if not isinstance(spec.respawn, bool):
                raise GraphError(f"node {spec.name!r}: respawn must be true or false, got "
                                 f"{spec.respawn!r}")
            if isinstance(spec.respawn_delay_s, bool) or not isinstance(
                    spec.respawn_delay_s, (int, float)) or not 0 <= spec.respawn_delay_s < 3600:
                raise GraphError(f"node {spec.name!r}: respawn_delay_s must be a number of "
                                 f"seconds in [0, 3600), got {spec.respawn_delay_s!r}")
            if spec.respawn and spec.ends_graph:
                raise GraphError(f"node {spec.name!r}: respawn and ends_graph exclude each other")
            nodes.append(spec)
        names = [n.name for n in nodes]
        if len(set(names)) != len(names):
            raise GraphError(f"node names must be unique, got {names}")
        by_name = {n.name: n for n in nodes}
        for ov in overrides:
            key, sep, value = ov.partition("=")
            node, dot, param = key.partition(".")
            if not sep or not dot or node not in by_name:
                raise GraphError(f"override {ov!r} must be <node>.<param>=<value> with node in "
                                 f"{names}")
            by_name[node].params[param] = yaml.safe_load(value)
        return cls(name=str(data.get("name", "graph")), nodes=nodes,
                   env={str(k): str(v) for k, v in (data.get("env") or {}).items()},
                   use_sim_time=bool(data.get("use_sim_time", False)),
                   base_dir=Path(base_dir),
                   stop_timeout_s=float(data.get("stop_timeout_s", 15.0)))


class _Child:
    def __init__(self, spec: NodeSpec, argv: list, env: dict, log_dir: Path, echo,
                 append: bool = False):
        self.spec = spec
        self.argv, self.env = argv, env
        self.log_path = log_dir / f"{spec.name}.log"
        self._log = open(self.log_path, "a" if append else "w", buffering=1)
        self.lines: list = []
        self._echo = echo
        self.popen = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      start_new_session=True, text=True, bufsize=1,
                                      errors="replace")
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.popen.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            self._log.write(line + "\n")
            if self._echo:
                self._echo(f"[{self.spec.name}] {line}")
        self._log.close()

    def signal(self, sig) -> None:
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout):
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def join_output(self, timeout=2.0):
        self._reader.join(timeout)


class GraphRunner:
    """Start, watch and stop the processes of a :class:`GraphDescription`.

    Parameters
    ----------
    graph : GraphDescription
    log_dir : str or Path, optional
        Per-node log files (default: a fresh folder under ``out/logs``).
    echo : callable or None
        Called with every prefixed output line (default: print).
    env : dict, optional
        Base environment (default ``os.environ``).
    priorities : bool
        Apply the nodes' ``nice``, ``cpus`` and ``rt_priority`` (default); False
        runs every node at the runner's own priority, on any CPU.
    """

    def __init__(self, graph: GraphDescription, log_dir=None, echo=print, env=None,
                 priorities: bool = True):
        self.graph = graph
        self.priorities = priorities
        stamp = time.strftime("%Y%m%d_%H%M%S")
        self.log_dir = Path(log_dir) if log_dir else Path("out") / "logs" / f"{graph.name}_{stamp}"
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.echo = echo
        self.base_env = dict(os.environ if env is None else env)
        self.children: list = []
        self.failure: str | None = None
        #: respawns so far, by node name
        self.respawns: dict = {}
        self._respawn_at: dict = {}

    # ------------------------------------------------------------ start
    def start(self, only=None) -> None:
        """Start the nodes in order (waiting for ``ready`` lines).

        ``only``: names to start now (in description order; the rest can be
        started by a later call); default every node not started yet. On any
        failure the nodes already started are stopped and :class:`GraphError`
        is raised.
        """
        started = {c.spec.name for c in self.children}
        names = [n.name for n in self.graph.nodes]
        if only is not None:
            unknown = set(only) - set(names)
            if unknown:
                raise GraphError(f"unknown node(s) {sorted(unknown)}; graph has {names}")
        try:
            for spec in self.graph.nodes:
                if spec.name in started or (only is not None and spec.name not in only):
                    continue
                env = dict(self.base_env)
                env.update(self.graph.env)
                env.update({str(k): str(v) for k, v in spec.env.items()})
                env.setdefault("PYTHONUNBUFFERED", "1")
                argv = spec.argv(self.graph.base_dir, self.graph.use_sim_time,
                                 priorities=self.priorities)
                if self.priorities and spec.rt_priority and not rt_allowed(spec.rt_priority):
                    self._say(f"{spec.name}: SCHED_FIFO {spec.rt_priority} is not permitted "
                              "here (needs chrt and CAP_SYS_NICE or an rtprio limit); it runs "
                              "at normal priority")
                self._say(f"start {spec.name}: {' '.join(argv)}")
                child = _Child(spec, argv, env, self.log_dir, self.echo)
                self.children.append(child)
                if spec.ready:
                    self._wait_ready(child)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, child: _Child) -> None:
        rx = re.compile(child.spec.ready)
        deadline = time.monotonic() + child.spec.ready_timeout_s
        seen = 0
        while True:
            lines = child.lines
            for line in lines[seen:]:
                if rx.search(line):
                    return
            seen = len(lines)
            if child.popen.poll() is not None:
                raise GraphError(f"node {child.spec.name!r} exited with {child.popen.returncode} "
                                 f"before it was ready; log: {child.log_path}")
            if time.monotonic() > deadline:
                raise GraphError(f"node {child.spec.name!r} not ready ({child.spec.ready!r}) "
                                 f"within {child.spec.ready_timeout_s:g} s; log: {child.log_path}")
            time.sleep(0.02)

    # ------------------------------------------------------------ watch
    def poll(self) -> str | None:
        """None while every child runs; else why the graph must end ("ok: ..." for a
        normal end by an ``ends_graph`` node)."""
        for i, c in enumerate(self.children):
            rc = c.popen.poll()
            if rc is not None:
                if c.spec.respawn:
                    self._respawn(i, c, rc)
                    continue
                if c.spec.ends_graph and rc == 0:
                    return f"ok: {c.spec.name} finished"
                return f"node {c.spec.name!r} exited with code {rc} (log: {c.log_path})"
        return None

    def _respawn(self, i: int, c: _Child, rc: int) -> None:
        """A ``respawn`` child exited: schedule it, and start it again once due."""
        name = c.spec.name
        now = time.monotonic()
        if name not in self._respawn_at:
            self._respawn_at[name] = now + float(c.spec.respawn_delay_s)
            self._say(f"{name} exited with code {rc}: respawn in {c.spec.respawn_delay_s:g} s")
        if now < self._respawn_at[name]:
            return
        del self._respawn_at[name]
        c.join_output()
        self.respawns[name] = self.respawns.get(name, 0) + 1
        self._say(f"respawn {name} (#{self.respawns[name]}): {' '.join(c.argv)}")
        self.children[i] = _Child(c.spec, c.argv, c.env, self.log_dir, self.echo, append=True)

    def wait(self, stop_event: threading.Event | None = None, timeout_s: float | None = None) -> str:
        """Block until a child exits, ``stop_event`` is set or ``timeout_s`` passes."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            why = self.poll()
            if why:
                return why
            if stop_event is not None and stop_event.is_set():
                return "ok: stop requested"
            if deadline is not None and time.monotonic() > deadline:
                return "ok: time limit reached"
            time.sleep(0.05)

    # ------------------------------------------------------------ stop
    def stop(self) -> dict:
        """Stop every child (SIGINT, then SIGTERM, then SIGKILL); return ``{name: rc}``."""
        first = [c for c in reversed(self.children) if not c.spec.stop_last]
        last = [c for c in reversed(self.children) if c.spec.stop_last]
        for group in (first, last):
            for c in group:
                c.signal(signal.SIGINT)
            deadline = time.monotonic() + self.graph.stop_timeout_s
            for c in group:
                if c.wait(max(0.0, deadline - time.monotonic())) is None:
                    self._say(f"{c.spec.name} ignored SIGINT for "
                              f"{self.graph.stop_timeout_s:g} s: SIGTERM")
                    c.signal(signal.SIGTERM)
                    if c.wait(5.0) is None:
                        self._say(f"{c.spec.name} ignored SIGTERM: SIGKILL")
                        c.signal(signal.SIGKILL)
                        c.wait(5.0)
        codes = {}
        for c in self.children:
            c.join_output()
            codes[c.spec.name] = c.popen.returncode
        return codes

    # ------------------------------------------------------------ results
    def output(self, name: str) -> list:
        for c in self.children:
            if c.spec.name == name:
                return list(c.lines)
        raise KeyError(name)

    def bag_path(self) -> str | None:
        """The bag folder announced by a recorder (``recorder: BAG <path>``)."""
        for c in self.children:
            for line in c.lines:
                m = re.search(r"recorder: BAG (\S+)", line)
                if m:
                    return m.group(1)
        return None

    def _say(self, text: str) -> None:
        if self.echo:
            self.echo(f"[runner] {text}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hasel_run", description=__doc__.split("\n")[0])
    ap.add_argument("graph", help="graph description YAML (e.g. "
                    "hasel_bringup/config/sim_graph.yaml)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override a node parameter (repeatable)")
    ap.add_argument("--log-dir", default=None, help="per-node logs (default out/logs/...)")
    ap.add_argument("--duration", type=float, default=None,
                    help="stop the graph after this many wall seconds")
    args = ap.parse_args(argv)
    try:
        graph = GraphDescription.load(args.graph, args.set)
    except GraphError as exc:
        print(f"hasel_run: {exc}", file=sys.stderr)
        return 2
    runner = GraphRunner(graph, log_dir=args.log_dir)
    stop = threading.Event()

    def on_signal(signum, _frame):
        runner._say(f"got {signal.Signals(signum).name}: stopping every node")
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        runner.start()
    except GraphError as exc:
        print(f"hasel_run: {exc}", file=sys.stderr)
        return 1
    runner._say(f"graph {graph.name!r} up: {len(runner.children)} processes; Ctrl-C stops")
    why = runner.wait(stop, args.duration)
    runner._say(f"ending: {why}")
    codes = runner.stop()
    runner._say(f"exit codes: {codes}; logs in {runner.log_dir}")
    bag = runner.bag_path()
    if bag:
        runner._say(f"bag at {bag}")
    return 0 if why.startswith("ok") else 1


if __name__ == "__main__":
    sys.exit(main())
