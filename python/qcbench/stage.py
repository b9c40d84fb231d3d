"""The stage loop in Python: the same contract as ``processes/runtime/src/stage.rs``.

Inputs per stage: plant: command k-1 (none at k = 0, Fa = 0.0) then the tick release k;
sensor: plant sample k; estimator: measurement k; controller: estimate k. The stage publishes
its output of tick k with the same tick number and notifies the topic's event. A message with
the STOP flag is checked, forwarded downstream, and the stage exits 0. A gap or a repeat of the
tick numbers is an error naming the stage. SIGINT/SIGTERM end the stage (exit 128 + signal),
and so does the bench's death (``QCB_PARENT_PID``; the kernel also sends SIGKILL, as for the
Rust stages). Every port and the node are released before the process exits, so nothing of
the stage is left in /dev/shm.

Exit codes: 0 after the stop message; 1 for an error (named on stderr); 2 for a usage error;
128 + signal after SIGINT/SIGTERM.
"""

import ctypes
import ctypes.util
import os
import signal
import sys
import time
import traceback

from .names import RunNames
from .wire import (
    FLAG_STOP,
    Command,
    CommandMsg,
    Estimate,
    EstimateMsg,
    Header,
    Measurement,
    MeasMsg,
    PlantMsg,
    PlantSample,
    TickMsg,
)

#: The iceoryx2 release the bench is built with; the Python binding must be the same.
REQUIRED_ICEORYX2 = "0.10.0"

ENV_PARENT_PID = "QCB_PARENT_PID"
DEFAULT_INPUT_TIMEOUT_MS = 30_000
DEFAULT_FIFO_PRIORITY = 40
#: A blocked wait wakes up at least this often to look at the termination flags and the parent.
WAIT_SLICE_MS = 100

# The run's quality of service (processes/runtime/src/ports.rs): a service opened with other
# values is refused by iceoryx2 or breaks the bench's start-up handshake.
BUFFER = 16
MAX_SUBSCRIBERS = 4
MAX_PUBLISHERS = 2
MAX_LISTENERS = 4
MAX_NOTIFIERS = 2

USAGE = (
    "--run-id ID --scenario FILE [--cpu N] [--fifo] [--fifo-prio P] [--mlock] "
    "[--input-timeout-ms N] [--empty]"
)

ROLES = ("plant", "sensor", "estimator", "controller")

# role -> (input topics, output topic, output body type, what step receives)
_ROLE_IO = {
    "plant": ((("command", CommandMsg), ("tick", TickMsg)), ("plant", PlantMsg), PlantSample),
    "sensor": ((("plant", PlantMsg),), ("meas", MeasMsg), Measurement),
    "estimator": ((("meas", MeasMsg),), ("estimate", EstimateMsg), Estimate),
    "controller": ((("estimate", EstimateMsg),), ("command", CommandMsg), Command),
}
_INPUT_BODY = {"sensor": PlantSample, "estimator": Measurement, "controller": Estimate}

_now_ns = time.monotonic_ns
if hasattr(time, "clock_gettime_ns") and hasattr(time, "CLOCK_MONOTONIC"):

    def _now_ns() -> int:  # noqa: F811 - the exact clock the Rust stages read
        return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class StageExit(Exception):
    """Ends the stage with an exit code and a message (None: silent)."""

    def __init__(self, code: int, msg: "str | None"):
        super().__init__(msg)
        self.code = code
        self.msg = msg


class StageArgs:
    """The arguments the bench passes to every stage (see ``StageArgs`` in stage.rs)."""

    def __init__(self, argv):
        self.run_id = None
        self.scenario = None
        self.cpu = None
        self.fifo = False
        self.fifo_prio = DEFAULT_FIFO_PRIORITY
        self.mlock = False
        self.input_timeout_ms = DEFAULT_INPUT_TIMEOUT_MS
        self.empty = False
        it = iter(argv)
        for a in it:

            def value(name):
                v = next(it, None)
                if v is None:
                    raise ValueError(f"{name} needs a value")
                return v

            if a == "--run-id":
                self.run_id = value(a)
            elif a == "--scenario":
                self.scenario = value(a)
            elif a == "--cpu":
                v = value(a)
                if not v.isdigit():
                    raise ValueError(f"--cpu {v!r}: not a CPU number")
                self.cpu = int(v)
            elif a == "--fifo":
                self.fifo = True
            elif a == "--fifo-prio":
                v = value(a)
                if not (v.isdigit() and 1 <= int(v) <= 99):
                    raise ValueError(f"--fifo-prio {v!r}: not 1..=99")
                self.fifo_prio = int(v)
            elif a == "--mlock":
                self.mlock = True
            elif a == "--empty":
                self.empty = True
            elif a == "--input-timeout-ms":
                v = value(a)
                if not v.isdigit():
                    raise ValueError(f"--input-timeout-ms {v!r}: not a number")
                self.input_timeout_ms = max(int(v), 1)
            elif a in ("-h", "--help"):
                raise ValueError(f"usage: {USAGE}")
            else:
                raise ValueError(f"unknown argument {a!r} (usage: {USAGE})")
        if self.run_id is None:
            raise ValueError(f"--run-id is required (usage: {USAGE})")
        if self.scenario is None:
            raise ValueError(f"--scenario is required (usage: {USAGE})")
        if self.fifo:
            self.mlock = True


def _script_name() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "python"


def stage_label(role: str) -> str:
    """How the stage names itself in its messages: ``controller stage (skyhook.py)``."""
    return f"{role} stage ({_script_name()})"


_ARGS = None
_SCENARIO = None


def stage_args(role: str = "controller") -> StageArgs:
    """The parsed stage arguments of this process (a usage error exits 2, naming the stage)."""
    global _ARGS
    if _ARGS is None:
        try:
            _ARGS = StageArgs(sys.argv[1:])
        except ValueError as e:
            print(f"{stage_label(role)}: {e}", file=sys.stderr)
            sys.exit(2)
    return _ARGS


def stage_scenario(role: str = "controller") -> dict:
    """The run's resolved scenario (the TOML file the bench passes with ``--scenario``), as a
    dict: every key is present with its value (e.g. ``["controller"]["fa_max"]``)."""
    global _SCENARIO
    if _SCENARIO is None:
        args = stage_args(role)
        try:
            import tomllib  # type: ignore[import-not-found]
        except ModuleNotFoundError:  # Python < 3.11
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            with open(args.scenario, "rb") as f:
                _SCENARIO = tomllib.load(f)
        except (OSError, ValueError) as e:
            print(f"{stage_label(role)}: cannot read the scenario {args.scenario}: {e}",
                  file=sys.stderr)
            sys.exit(1)
    return _SCENARIO


def check_iceoryx2(role: str) -> None:
    """Exits 1 with a clear message unless iceoryx2 == REQUIRED_ICEORYX2 is installed."""
    from importlib import metadata

    try:
        found = metadata.version("iceoryx2")
    except metadata.PackageNotFoundError:
        found = None
    if found != REQUIRED_ICEORYX2:
        what = "is not installed" if found is None else f"is version {found}"
        print(
            f"{stage_label(role)}: the Python package iceoryx2=={REQUIRED_ICEORYX2} is required "
            f"(the bench's iceoryx2 release); it {what} in {sys.executable}. "
            f"Install it with: {sys.executable} -m pip install iceoryx2=={REQUIRED_ICEORYX2}",
            file=sys.stderr,
        )
        sys.exit(1)


# ---- process set-up: signals, parent, scheduling ---------------------------------------------

_TERM = [0]


def _on_term(signum, _frame):
    _TERM[0] = signum


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def _setup_process(role: str, args: StageArgs):
    """Termination flags, death with the parent, CPU, timer slack, FIFO, mlock. Returns the
    parent pid to watch (or None) and the warnings to print."""
    # A closed terminal (SIGHUP) and Ctrl-\ (SIGQUIT) end the stage as SIGINT/SIGTERM do.
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(sig, _on_term)
    warnings = []
    libc = _libc()
    pr_set_pdeathsig, pr_set_timerslack = 1, 29
    if libc.prctl(pr_set_pdeathsig, ctypes.c_ulong(signal.SIGKILL), 0, 0, 0) != 0:
        raise StageExit(1, f"prctl(PR_SET_PDEATHSIG): {os.strerror(ctypes.get_errno())}")
    parent = os.environ.get(ENV_PARENT_PID, "")
    parent = int(parent) if parent.isdigit() else None
    if parent is not None and os.getppid() != parent:
        raise StageExit(1, f"the bench (pid {parent}) is gone")
    if args.cpu is not None:
        try:
            os.sched_setaffinity(0, {args.cpu})
        except OSError as e:
            raise StageExit(1, f"sched_setaffinity(cpu {args.cpu}): {e.strerror}") from None
    if libc.prctl(pr_set_timerslack, ctypes.c_ulong(1), 0, 0, 0) != 0:
        warnings.append(f"prctl(PR_SET_TIMERSLACK, 1): {os.strerror(ctypes.get_errno())}")
    if args.mlock:
        mcl_current, mcl_future = 1, 2
        if libc.mlockall(mcl_current | mcl_future) != 0:
            warnings.append(f"mlockall: {os.strerror(ctypes.get_errno())}; pages are not locked")
    if args.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo_prio))
        except OSError as e:
            warnings.append(
                f"sched_setscheduler(SCHED_FIFO, {args.fifo_prio}): {e.strerror}; SCHED_FIFO is "
                "not permitted here, running with normal scheduling"
            )
    return parent, warnings


# ---- ports ------------------------------------------------------------------------------------


class _Ports:
    """The node and every port of the stage, released together (nothing left in /dev/shm)."""

    def __init__(self, iox, names: RunNames, role: str):
        self.iox = iox
        self.names = names
        self.ports = []
        self.spares = []
        cfg = iox.config.default()
        cfg.global_cfg.prefix = iox.FileName.new(names.prefix)
        cfg.global_cfg.root_path = iox.Path.new(names.root_path())
        self.node = (
            iox.NodeBuilder.new()
            .name(iox.NodeName.new(f"qc-{role}-py"))
            .config(cfg)
            .signal_handling_mode(iox.SignalHandlingMode.Disabled)
            .create(iox.ServiceType.Ipc)
        )
        self.services = []

    def open(self, topic: str, msg_type):
        iox = self.iox
        name = iox.ServiceName.new(self.names.service_name(topic))
        try:
            pubsub = (
                self.node.service_builder(name)
                .publish_subscribe(msg_type)
                .enable_safe_overflow(False)
                .subscriber_max_buffer_size(BUFFER)
                .subscriber_max_borrowed_samples(2)
                .history_size(0)
                .max_subscribers(MAX_SUBSCRIBERS)
                .max_publishers(MAX_PUBLISHERS)
                .open_or_create()
            )
        except Exception as e:
            raise StageExit(
                1,
                f"topic {topic}: cannot open the publish-subscribe service "
                f"{self.names.service_name(topic)} with payload {msg_type.type_name()}: {e!r}",
            ) from None
        try:
            event = (
                self.node.service_builder(name)
                .event()
                .max_listeners(MAX_LISTENERS)
                .max_notifiers(MAX_NOTIFIERS)
                .open_or_create()
            )
        except Exception as e:
            raise StageExit(
                1,
                f"topic {topic}: cannot open the event service "
                f"{self.names.service_name(topic)}: {e!r}",
            ) from None
        self.services += [pubsub, event]
        return pubsub, event

    def inbox(self, topic: str, msg_type):
        pubsub, event = self.open(topic, msg_type)
        sub = pubsub.subscriber_builder().buffer_size(BUFFER).create()
        self.ports.append(sub)
        lis = event.listener_builder().create()
        self.ports.append(lis)
        return _Inbox(self.iox, topic, msg_type, sub, lis)

    def outbox(self, topic: str, msg_type):
        pubsub, event = self.open(topic, msg_type)
        pub = (
            pubsub.publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(self.iox.BackpressureStrategy.RetryUntilDelivered)
            .create()
        )
        self.ports.append(pub)
        notifier = event.notifier_builder().create()
        self.ports.append(notifier)
        return _Outbox(topic, msg_type, pub, notifier, self.spares)

    def close(self):
        for s in self.spares:
            if s is not None:
                s.delete()
        self.spares.clear()
        for p in reversed(self.ports):
            p.delete()
        self.ports.clear()
        self.services.clear()
        self.node = None


class _Inbox:
    """Subscriber + listener of a topic; the message is copied into one preallocated struct."""

    def __init__(self, iox, topic, msg_type, sub, lis):
        self.topic = topic
        self.msg = msg_type()
        self._addr = ctypes.addressof(self.msg)
        self._size = ctypes.sizeof(msg_type)
        self._sub = sub
        self._lis = lis
        self._slice = iox.Duration.from_millis(WAIT_SLICE_MS)
        self._wait_error = iox.ListenerWaitError

    def try_recv(self) -> bool:
        s = self._sub.receive()
        if s is None:
            return False
        ctypes.memmove(self._addr, s.payload_ptr, self._size)
        s.delete()
        return True

    def wait(self) -> bool:
        """The next message (True), or False after a slice of time or a signal. Notifications
        are drained before the subscriber is read, so none is lost between the two."""
        if self.try_recv():
            return True
        try:
            self._lis.timed_wait(self._slice)
        except self._wait_error:
            pass  # interrupted by a signal: the caller looks at its flags
        return self.try_recv()


class _Outbox:
    """Publisher + notifier; the sample for the next message is loaned right after a publish."""

    def __init__(self, topic, msg_type, pub, notifier, spares):
        self.topic = topic
        self.msg = msg_type()
        self._addr = ctypes.addressof(self.msg)
        self._size = ctypes.sizeof(msg_type)
        self._pub = pub
        self._notifier = notifier
        self._spares = spares
        self._spares.append(pub.loan_uninit())
        self._slot = len(spares) - 1

    def publish(self):
        s = self._spares[self._slot]
        self._spares[self._slot] = None
        if s is None:
            s = self._pub.loan_uninit()
        ctypes.memmove(s.payload_ptr, self._addr, self._size)
        s.assume_init().send()
        self._notifier.notify()
        self._spares[self._slot] = self._pub.loan_uninit()


# ---- the loops ----------------------------------------------------------------------------------


class _Ctx:
    def __init__(self, role, input_timeout_ms, parent):
        self.role = role
        self.input_timeout_ns = input_timeout_ms * 1_000_000
        self.input_timeout_ms = input_timeout_ms
        self.parent = parent

    def check_alive(self):
        if _TERM[0]:
            raise StageExit(128 + _TERM[0], None)
        if self.parent is not None and os.getppid() != self.parent:
            raise StageExit(1, f"the bench (pid {self.parent}) is gone")


def _wait_input(inbox: _Inbox, ctx: _Ctx, tick: int):
    start = 0
    while True:
        if inbox.wait():
            return inbox.msg
        ctx.check_alive()
        now = _now_ns()
        if start == 0:
            start = now
        elif now - start > ctx.input_timeout_ns:
            raise StageExit(
                1, f"no input on topic {inbox.topic} for tick {tick} within {ctx.input_timeout_ms} ms"
            )


def _check_tick(topic: str, got: int, expected: int):
    if got != expected:
        what = "repeated or old tick" if got < expected else "tick gap"
        raise StageExit(
            1, f"{what} on topic {topic}: expected tick {expected}, got tick {got}"
        )


def _call_step(step, k, arg, out_type):
    try:
        y = step(k, arg)
    except Exception as e:
        traceback.print_exc(file=sys.stderr)
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        raise StageExit(1, f"step raised at tick {k}: {last}") from None
    if not isinstance(y, out_type):
        raise StageExit(
            1,
            f"step returned {type(y).__module__}.{type(y).__qualname__} at tick {k}; expected "
            f"qcbench.{out_type.__name__}",
        )
    return y


def _set_header(h: Header, tick, recv_ns, cmd_recv_ns, flags):
    h.tick = tick
    h.input_recv_ns = recv_ns
    h.cmd_recv_ns = cmd_recv_ns
    h.flags = flags
    h._pad = 0
    h.publish_ns = _now_ns()


def _run_chain(role, step, ports: _Ports, ctx: _Ctx, empty: bool, every_tick: bool) -> int:
    (in_topic, in_type), = _ROLE_IO[role][0]
    out_topic, out_type = _ROLE_IO[role][1]
    out_body = _ROLE_IO[role][2]
    in_body = _INPUT_BODY[role]
    inbox = ports.inbox(in_topic, in_type)
    outbox = ports.outbox(out_topic, out_type)
    out = outbox.msg
    controller = role == "controller"
    default_body = out_body()
    k = 0
    while True:
        m = _wait_input(inbox, ctx, k)
        recv_ns = _now_ns()
        h = m.hdr
        if h.flags & FLAG_STOP:
            _check_tick(in_topic, h.tick, k)
            out.body = default_body
            _set_header(out.hdr, h.tick, recv_ns, 0, FLAG_STOP)
            outbox.publish()
            return k
        _check_tick(in_topic, h.tick, k)
        if empty:
            y = default_body
        elif controller and not every_tick and not m.body.active:
            # Before the active phase the controller does not act (as the Rust controllers).
            y = default_body
        else:
            y = _call_step(step, k, in_body.from_buffer_copy(m.body), out_body)
            if controller and not every_tick:
                y.active = 1
        out.body = y
        _set_header(out.hdr, k, recv_ns, 0, 0)
        outbox.publish()
        k += 1


def _run_plant(step, ports: _Ports, ctx: _Ctx, empty: bool) -> int:
    ticks = ports.inbox("tick", TickMsg)
    cmds = ports.inbox("command", CommandMsg)
    outbox = ports.outbox("plant", PlantMsg)
    out = outbox.msg
    default_body = PlantSample()
    k = 0
    fa_prev = 0.0
    cmd_recv_ns = 0
    while True:
        if k > 0:
            c = _wait_input(cmds, ctx, k - 1)
            cmd_recv_ns = _now_ns()
            if c.hdr.flags & FLAG_STOP:
                return k
            _check_tick("command", c.hdr.tick, k - 1)
            fa_prev = c.body.fa
        t = _wait_input(ticks, ctx, k)
        recv_ns = _now_ns()
        _check_tick("tick", t.hdr.tick, k)
        if t.hdr.flags & FLAG_STOP:
            out.body = default_body
            _set_header(out.hdr, k, recv_ns, cmd_recv_ns, FLAG_STOP)
            outbox.publish()
            return k
        y = default_body if empty else _call_step(step, k, fa_prev, PlantSample)
        out.body = y
        _set_header(out.hdr, k, recv_ns, cmd_recv_ns if k > 0 else 0, 0)
        outbox.publish()
        k += 1


def _run(role, step, args: StageArgs, every_tick: bool) -> int:
    parent, warnings = _setup_process(role, args)
    for w in warnings:
        print(f"{stage_label(role)}: warning: {w}", file=sys.stderr)
    import iceoryx2 as iox

    iox.set_log_level_from_env_or(iox.LogLevel.Error)
    try:
        names = RunNames(args.run_id)
    except ValueError as e:
        raise StageExit(1, str(e)) from None
    ctx = _Ctx(role, args.input_timeout_ms, parent)
    ports = _Ports(iox, names, role)
    try:
        if role == "plant":
            return _run_plant(step, ports, ctx, args.empty)
        return _run_chain(role, step, ports, ctx, args.empty, every_tick)
    finally:
        ports.close()
        del ports


def run_stage(role: str, step, every_tick: bool = False) -> None:
    """Runs this process as the stage ``role`` of a bench run and exits (never returns).

    ``step(tick, input)`` is called once per tick with the stage's input of tick k and returns
    its output: plant: ``step(k, fa_prev: float) -> PlantSample``; sensor:
    ``step(k, PlantSample) -> Measurement``; estimator: ``step(k, Measurement) -> Estimate``;
    controller: ``step(k, Estimate) -> Command``.

    The controller's ``step`` is called on the active ticks only (``estimate.active == 1``):
    before the active phase the loop publishes ``Command()`` (no force), and on active ticks it
    sets ``Command.active = 1`` (the bench ends the run after the scenario's active ticks), as
    the bench's Rust controllers do. With ``every_tick=True`` it sees every tick and sets
    ``active`` itself.

    The process arguments are the bench's (``--run-id ID --scenario FILE [--cpu N] [--fifo]
    ...``). Exit codes: 0 after the stop message, 1 on an error (named on stderr), 2 for a
    usage error, 128 + signal after SIGINT/SIGTERM.
    """
    if role not in ROLES:
        print(
            f"{stage_label(str(role))}: run_stage: unknown role {role!r}; expected one of "
            f"{', '.join(ROLES)}",
            file=sys.stderr,
        )
        sys.exit(2)
    if not callable(step):
        print(f"{stage_label(role)}: run_stage: step must be callable", file=sys.stderr)
        sys.exit(2)
    args = stage_args(role)
    check_iceoryx2(role)
    try:
        _run(role, step, args, every_tick)
        code = 0
    except StageExit as e:
        code = e.code
        if e.msg is not None:
            print(f"{stage_label(role)}: run {args.run_id}: {e.msg}", file=sys.stderr)
    except Exception as e:  # an iceoryx2 error, or a bug here: named, with its traceback
        traceback.print_exc(file=sys.stderr)
        print(f"{stage_label(role)}: run {args.run_id}: {type(e).__name__}: {e}", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(code)
