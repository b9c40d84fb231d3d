//! The generic stage loop: wait for the inputs of tick k (event wake-ups on the inputs'
//! listeners), step the stage, publish its output with the header, and the CLI of the stage
//! binaries.
//!
//! Inputs per stage: plant: command k-1 (none at k = 0, Fa = 0.0) then TickMsg k; sensor:
//! PlantMsg k; estimator: MeasMsg k; controller: EstimateMsg k. A message with `FLAG_STOP` is
//! forwarded downstream and the stage exits 0. Tick numbers are checked: a gap or a repeat is
//! an error naming the stage and the ticks.
//!
//! The hot loop allocates nothing and takes no lock: the listener's wait is a `recv` on a unix
//! datagram socket, receive and send copy a few hundred bytes in and out of preallocated shared
//! memory, and the stages are plain data. (iceoryx2's `WaitSet` is not used in the loop: its
//! `wait_and_process_once_with_timeout` allocates a `Vec` of triggered descriptors on every
//! wake-up. The inputs of a tick are waited for one after the other instead, which needs no
//! multiplexing because a stage needs all of them anyway.)
//!
//! Fault injection (the scenario's `[fault]`): the faulted stage compares its tick with the
//! fault's tick once per loop (one integer compare; `Tick::MAX` when the stage has no fault) and,
//! on the input of that tick and before it publishes the tick's output, either ends with
//! [`StageError::InjectedExit`] (exit status 3) or stalls: it reads and publishes nothing more,
//! sleeping in slices and looking at the termination flags and its parent, until the bench
//! terminates it.

use crate::alloc_count;
use crate::hygiene;
use crate::names::RunNames;
use crate::ports::{open_topic, Inbox, Outbox, TopicMsg, WaitEnd};
use crate::rt::{self, RtOptions};
pub use crate::try_stage::{StageError, TryStage, INJECTED_EXIT_STATUS};
use crate::RuntimeError;
use iceoryx2::prelude::*;
use qc_scenario::{FaultCfg, FaultKind, Scenario};
use qc_stages::divergence::{check_command_received, Checked};
use qc_stages::fault::{Channel, FaultPlan, FaultTarget, Injector};
use qc_stages::{Stage, StageName, Tick};
use qc_wire::{CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg, TickMsg, FLAG_STOP};
use std::path::PathBuf;
use std::time::Duration;

/// Environment variable through which the bench tells a stage its pid (the stage exits when its
/// parent is no longer that process).
pub const ENV_PARENT_PID: &str = "QCB_PARENT_PID";
/// The environment variable that names the folder a stage makes its temporary folders in (an
/// FMU stage unpacks its FMU there): the bench (and the bridge's host) create it private for the
/// run and remove it once every stage process has been reaped, so what a stage that was killed
/// left goes with it.
pub const ENV_STAGE_TMP: &str = "QCB_STAGE_TMP";
/// How long a stage waits for an input before it gives up (the bench's watchdog is much
/// shorter; this is the stage's own last resort).
pub const DEFAULT_INPUT_TIMEOUT: Duration = Duration::from_secs(30);
/// A blocked wait wakes up at least this often to look at the termination flags and the parent.
const WAIT_SLICE: Duration = Duration::from_millis(100);

/// What a stage loop needs besides its ports.
#[derive(Debug, Clone)]
pub struct LoopCtx {
    pub input_timeout: Duration,
    pub parent: Option<u32>,
    /// A fault to inject into this stage (the scenario's `[fault]`, when it names this stage).
    pub fault: Option<FaultCfg>,
    /// The scenario's signal faults (`[[faults]]`): the loop applies those of its input's
    /// channels to each input it receives, before the stage steps on it.
    pub signal_faults: FaultPlan,
}

impl Default for LoopCtx {
    fn default() -> Self {
        LoopCtx {
            input_timeout: DEFAULT_INPUT_TIMEOUT,
            parent: None,
            fault: None,
            signal_faults: FaultPlan::default(),
        }
    }
}

impl LoopCtx {
    /// The tick at which the stage misbehaves (`Tick::MAX`: never; the run ends long before).
    #[inline]
    fn fault_tick(&self) -> Tick {
        self.fault.map_or(Tick::MAX, |f| f.tick)
    }

    /// Whether the stage should go on waiting: an error after SIGINT/SIGTERM or when the bench
    /// is gone.
    fn check_alive(&self) -> Result<(), StageError> {
        if let Some(sig) = rt::termination_signal() {
            return Err(StageError::Terminated(sig));
        }
        match self.parent {
            Some(p) if !rt::parent_is(p) => Err(StageError::ParentGone(p)),
            _ => Ok(()),
        }
    }
}

/// The injected fault, at tick `k` (off the hot path: called once, when the fault fires).
/// `exit`: returns [`StageError::InjectedExit`]. `stall`: reads and publishes nothing more,
/// sleeps in slices looking at the termination flags and the parent, and returns when either
/// ends it (the bench's SIGTERM after its watchdog fired).
#[cold]
#[inline(never)]
fn inject_fault(ctx: &LoopCtx, k: Tick) -> StageError {
    let Some(f) = ctx.fault else {
        return StageError::Other(format!("internal error: no fault at tick {k}"));
    };
    match f.kind {
        FaultKind::Exit => StageError::InjectedExit(k),
        FaultKind::Stall => {
            eprintln!(
                "qc-{}: injected fault: stall at tick {k} (until terminated)",
                f.stage.name()
            );
            loop {
                if let Err(e) = ctx.check_alive() {
                    return e;
                }
                std::thread::sleep(WAIT_SLICE);
            }
        }
    }
}

/// Waits for the next message of an inbox, looking at the termination flags and the parent
/// between slices; fails after the input timeout.
#[inline]
fn wait_input<M: TopicMsg>(inbox: &Inbox<M>, ctx: &LoopCtx, tick: Tick) -> Result<M, StageError> {
    let mut start = 0u64;
    loop {
        match inbox.wait(WAIT_SLICE)? {
            Ok(m) => return Ok(m),
            Err(WaitEnd::Timeout) | Err(WaitEnd::Interrupted) => {}
        }
        ctx.check_alive()?;
        let now = rt::now_ns();
        if start == 0 {
            start = now;
        } else if now - start > ctx.input_timeout.as_nanos() as u64 {
            return Err(StageError::InputTimeout {
                topic: M::TOPIC.name(),
                tick,
                after: ctx.input_timeout,
            });
        }
    }
}

#[inline]
fn check_tick<M: TopicMsg>(m: &M, expected: Tick) -> Result<(), StageError> {
    let got = m.header().tick;
    if got != expected {
        return Err(StageError::TickMismatch {
            topic: M::TOPIC.name(),
            expected,
            got,
        });
    }
    Ok(())
}

/// Counts allocations between the first tick and the stop, less the one iceoryx2 makes per
/// loaned sample (see [`Outbox`]).
struct AllocWatch {
    at_first_tick: Option<(u64, u64)>,
}

impl AllocWatch {
    #[inline]
    fn first_tick(&mut self, loans: u64) {
        if self.at_first_tick.is_none() {
            self.at_first_tick = alloc_count::allocations().map(|a| (a, loans));
        }
    }
    fn finish(&self, loans: u64) -> Result<(), StageError> {
        if let (Some((a, l)), Some(b)) = (self.at_first_tick, alloc_count::allocations()) {
            let ours = (b - a).saturating_sub(loans - l);
            if ours > 0 && alloc_count::check_requested() {
                return Err(StageError::Allocated(ours));
            }
        }
        Ok(())
    }
}

/// The stage of the baseline ring (`--empty`): it does no work and outputs the default body, so
/// a ring of empty stages measures iceoryx2's transport and the wake-ups alone, with the same
/// processes, channels, loops and tick checks as the real stages.
pub struct EmptyStage<I, O>(std::marker::PhantomData<fn(I) -> O>);

impl<I, O> Default for EmptyStage<I, O> {
    fn default() -> Self {
        EmptyStage(std::marker::PhantomData)
    }
}

impl<I: Copy, O: Copy + Default> Stage for EmptyStage<I, O> {
    type Input = I;
    type Output = O;
    #[inline]
    fn step(&mut self, _k: Tick, _input: &I) -> O {
        O::default()
    }
}

/// The loop of a stage with one input topic `I` and one output topic `O` (sensor, estimator,
/// controller). Returns the number of ticks stepped when the stop message arrived.
pub fn run_chain<S, I, O>(
    stage: &mut S,
    node: &Node<ipc::Service>,
    names: &RunNames,
    ctx: &LoopCtx,
) -> Result<u64, StageError>
where
    I: TopicMsg,
    O: TopicMsg,
    I::Body: Checked + FaultTarget,
    O::Body: Default,
    S: TryStage<Input = I::Body, Output = O::Body>,
{
    let mut faults = Injector::new(&ctx.signal_faults);
    let inbox = Inbox::<I>::new(&open_topic::<I>(node, names)?, true)?;
    let mut outbox = Outbox::<O>::new(&open_topic::<O>(node, names)?)?;
    let mut watch = AllocWatch {
        at_first_tick: None,
    };
    let fault_tick = ctx.fault_tick();
    let mut k: Tick = 0;
    loop {
        let m = wait_input(&inbox, ctx, k)?;
        let recv_ns = rt::now_ns();
        let h = *m.header();
        if h.flags & FLAG_STOP != 0 {
            check_tick(&m, k)?;
            stage.finish(k)?;
            let hdr = Header {
                tick: h.tick,
                publish_ns: rt::now_ns(),
                input_recv_ns: recv_ns,
                cmd_recv_ns: 0,
                flags: FLAG_STOP,
                _pad: 0,
            };
            // The check ends at the stop: sending to downstream ports that are already gone makes
            // iceoryx2 update its connections, which allocates.
            watch.finish(outbox.loans())?;
            outbox.publish(O::make(hdr, O::Body::default()))?;
            return Ok(k);
        }
        check_tick(&m, k)?;
        if k == fault_tick {
            return Err(inject_fault(ctx, k));
        }
        if k == 1 {
            watch.first_tick(outbox.loans());
        }
        // The upstream stage's output, checked before it enters this one (a NaN or a diverged
        // state is named at the tick it first appears, with the stage that produced it).
        let input = m.body();
        input.check(k)?;
        // The signal faults on this input's channels, as the in-process chain applies them.
        let input = input.inject(k, &mut faults, &mut |_| {});
        let y = stage.try_step(k, &input)?;
        let hdr = Header {
            tick: k,
            publish_ns: rt::now_ns(),
            input_recv_ns: recv_ns,
            cmd_recv_ns: 0,
            flags: 0,
            _pad: 0,
        };
        outbox.publish(O::make(hdr, y))?;
        k += 1;
    }
}

/// The plant's loop: command k-1 (from k = 1 on), then tick k; step with Fa_{k-1}; publish
/// sample k with the time command k-1 arrived in `cmd_recv_ns`.
pub fn run_plant<S>(
    stage: &mut S,
    node: &Node<ipc::Service>,
    names: &RunNames,
    ctx: &LoopCtx,
) -> Result<u64, StageError>
where
    S: Stage<Input = f64, Output = qc_wire::PlantSample>,
{
    let mut faults = Injector::new(&ctx.signal_faults);
    let ticks = Inbox::<TickMsg>::new(&open_topic::<TickMsg>(node, names)?, true)?;
    let cmds = Inbox::<CommandMsg>::new(&open_topic::<CommandMsg>(node, names)?, true)?;
    let mut outbox = Outbox::<PlantMsg>::new(&open_topic::<PlantMsg>(node, names)?)?;
    let mut watch = AllocWatch {
        at_first_tick: None,
    };
    let fault_tick = ctx.fault_tick();
    let mut k: Tick = 0;
    let mut fa_prev = 0.0f64;
    let mut cmd_recv_ns = 0u64;
    loop {
        if k > 0 {
            let c = wait_input(&cmds, ctx, k - 1)?;
            cmd_recv_ns = rt::now_ns();
            if c.hdr.flags & FLAG_STOP != 0 {
                // The ring is being shut down from downstream: nothing more to do.
                watch.finish(outbox.loans())?;
                return Ok(k);
            }
            check_tick(&c, k - 1)?;
            // The controller's force, checked at the tick it arrives (also the last one's,
            // before the stop).
            check_command_received(k, &c.body)?;
            // A signal fault on `cmd.fa` (the actuator) acts on the force the plant applies.
            fa_prev = faults.apply_quiet(k - 1, Channel::CmdFa, c.body.fa);
        }
        let t = wait_input(&ticks, ctx, k)?;
        let recv_ns = rt::now_ns();
        check_tick(&t, k)?;
        if t.hdr.flags & FLAG_STOP != 0 {
            let hdr = Header {
                tick: k,
                publish_ns: rt::now_ns(),
                input_recv_ns: recv_ns,
                cmd_recv_ns,
                flags: FLAG_STOP,
                _pad: 0,
            };
            watch.finish(outbox.loans())?;
            outbox.publish(PlantMsg {
                hdr,
                body: Default::default(),
            })?;
            return Ok(k);
        }
        if k == fault_tick {
            return Err(inject_fault(ctx, k));
        }
        if k == 1 {
            watch.first_tick(outbox.loans());
        }
        let y = stage.step(k, &fa_prev);
        let hdr = Header {
            tick: k,
            publish_ns: rt::now_ns(),
            input_recv_ns: recv_ns,
            cmd_recv_ns: if k > 0 { cmd_recv_ns } else { 0 },
            flags: 0,
            _pad: 0,
        };
        outbox.publish(PlantMsg { hdr, body: y })?;
        k += 1;
    }
}

/// Command-line options of a stage process, as the bench starts it:
/// `bench stage ROLE --run-id ID --scenario FILE [--cpu N] [--fifo] ...` (or the same options
/// after a `qc-<role>` alias). An external stage executable gets the same options.
#[derive(Debug, Clone, clap::Args)]
pub struct StageArgs {
    /// The run's id: it names the iceoryx2 prefix, root path and services.
    #[arg(long, value_parser = parse_run_id)]
    pub run_id: String,
    /// The run's resolved scenario (TOML): the stage builds itself from it.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Pin the stage to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// SCHED_FIFO at `--fifo-prio` and mlockall (a warning and normal scheduling where refused).
    #[arg(long)]
    pub fifo: bool,
    /// The SCHED_FIFO priority with `--fifo`.
    #[arg(long, value_name = "P", default_value_t = rt::DEFAULT_FIFO_PRIORITY,
          value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo_prio: i32,
    /// Lock and pre-fault the memory (implied by `--fifo`).
    #[arg(long)]
    pub mlock: bool,
    /// How long to wait for an input before giving up (the bench's watchdog is much shorter).
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_INPUT_TIMEOUT.as_millis() as u64)]
    pub input_timeout_ms: u64,
    /// The baseline ring: forward empty messages, no math ([`EmptyStage`]).
    #[arg(long)]
    pub empty: bool,
}

fn parse_run_id(s: &str) -> Result<String, RuntimeError> {
    crate::names::validate_run_id(s).map(|()| s.to_string())
}

impl StageArgs {
    /// The real-time settings these options ask for.
    pub fn rt(&self) -> RtOptions {
        RtOptions {
            cpu: self.cpu,
            fifo: self.fifo.then_some(self.fifo_prio),
            mlock: self.mlock || self.fifo,
            ..RtOptions::default()
        }
    }

    pub fn input_timeout(&self) -> Duration {
        Duration::from_millis(self.input_timeout_ms.max(1))
    }
}

/// The stage alias executables' own command line: `qc-<role> [STAGE OPTIONS]`.
#[derive(Debug, clap::Parser)]
struct AliasCli {
    #[command(flatten)]
    args: StageArgs,
}

/// Creates the node of a process of the run (own prefix and root, iceoryx2's signal handling off:
/// the runtime has its own flags).
pub fn create_node(names: &RunNames, node_name: &str) -> Result<Node<ipc::Service>, RuntimeError> {
    create_node_in::<ipc::Service>(names, node_name)
}

/// [`create_node`] for any service variant `S` (the bridge's host: `ipc_threadsafe`).
pub fn create_node_in<S: iceoryx2::service::Service>(
    names: &RunNames,
    node_name: &str,
) -> Result<Node<S>, RuntimeError> {
    let cfg = names.iox_config()?;
    let nn = NodeName::new(node_name)
        .map_err(|e| RuntimeError::Node(format!("node name {node_name:?}: {e:?}")))?;
    NodeBuilder::new()
        .name(&nn)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| RuntimeError::Node(format!("cannot create the iceoryx2 node: {e:?}")))
}

/// What a stage process has set up before its loop: the run's names, the scenario, the
/// iceoryx2 node and the loop's context.
pub struct StageEnv {
    pub names: RunNames,
    pub scenario: Scenario,
    pub node: Node<ipc::Service>,
    pub ctx: LoopCtx,
}

/// The set-up every stage process does, in this order: follow the parent (`QCB_PARENT_PID`),
/// the termination flags, the run's names, the scenario file; then `prepare` (what must fail
/// or start before anything connects and before the process is pinned: loading an FMU,
/// opening a remote stage's link, whose threads should not share the ring's CPU); then the
/// real-time settings (their warnings to stderr) and the node.
pub fn set_up_stage<T>(
    role: StageName,
    args: &StageArgs,
    prepare: impl FnOnce(&Scenario) -> Result<T, StageError>,
) -> Result<(StageEnv, T), StageError> {
    let parent = std::env::var(ENV_PARENT_PID)
        .ok()
        .and_then(|v| v.parse::<u32>().ok());
    rt::die_with_parent(parent)?;
    rt::install_termination_flags()?;
    hygiene::quiet_iceoryx2_logging();
    let names = RunNames::new(&args.run_id)?;
    let text = std::fs::read_to_string(&args.scenario)
        .map_err(|e| format!("cannot read the scenario {}: {e}", args.scenario.display()))?;
    let origin = args.scenario.display().to_string();
    let mut scenario = Scenario::from_toml_str(&text, &origin).map_err(|e| e.to_string())?;
    // The bench wrote the road file's absolute path into the resolved scenario.
    let dir = args.scenario.parent().unwrap_or(std::path::Path::new(""));
    scenario.load_road_file(dir).map_err(|e| e.to_string())?;
    let prepared = prepare(&scenario)?;
    for w in rt::apply(&args.rt())? {
        eprintln!("{}: warning: {w}", role.binary());
    }
    let node = create_node(&names, role.binary())?;
    let ctx = LoopCtx {
        input_timeout: args.input_timeout(),
        parent,
        fault: scenario.fault.filter(|f| f.stage == role),
        signal_faults: scenario.fault_plan(),
    };
    let env = StageEnv {
        names,
        scenario,
        node,
        ctx,
    };
    Ok((env, prepared))
}

/// The built-in stages' body of a stage process. A scenario that puts an FMU in the stage's
/// place needs an executable built with the FMU stage (`qc_fmu::run_stage`): this one refuses
/// it at start-up, naming the feature.
fn run_role(role: StageName, args: &StageArgs) -> Result<u64, StageError> {
    let (env, ()) = set_up_stage(role, args, |scn| {
        match scn.stages.get(role).and_then(|c| c.fmu()) {
            Some(f) if !args.empty => Err(StageError::Other(format!(
                "the scenario puts the FMU {} in the {role} stage's place, and this executable \
                 was built without the FMU stage: rebuild with the `fmu` feature \
                 (cargo build --release --features fmu)",
                f.fmu
            ))),
            _ => Ok(()),
        }
    })?;
    run_builtin(role, args.empty, env)
}

/// Runs the built-in stage of `role` (or, with `empty`, the baseline ring's empty stage) in the
/// environment a stage process has set up.
pub fn run_builtin(role: StageName, empty: bool, env: StageEnv) -> Result<u64, StageError> {
    let StageEnv {
        names,
        scenario: scn,
        node,
        ctx,
    } = env;
    // One dispatch for both kinds of ring: each arm builds only its own stage.
    macro_rules! run_as {
        ($plant:expr, $sensor:expr, $estimator:expr, $controller:expr) => {
            match role {
                StageName::Plant => run_plant(&mut $plant, &node, &names, &ctx),
                StageName::Sensor => {
                    run_chain::<_, PlantMsg, MeasMsg>(&mut $sensor, &node, &names, &ctx)
                }
                StageName::Estimator => {
                    run_chain::<_, MeasMsg, EstimateMsg>(&mut $estimator, &node, &names, &ctx)
                }
                StageName::Controller => {
                    run_chain::<_, EstimateMsg, CommandMsg>(&mut $controller, &node, &names, &ctx)
                }
            }
        };
    }
    if empty {
        run_as!(
            EmptyStage::default(),
            EmptyStage::default(),
            EmptyStage::default(),
            EmptyStage::default()
        )
    } else {
        run_as!(
            scn.plant_stage(),
            scn.sensor_stage(),
            scn.estimator_stage(),
            scn.controller_stage()
        )
    }
}

/// The whole `main` of a stage alias executable (`qc-plant`, ...): parse its options and run
/// [`run_stage`]. A usage error exits with 2.
pub fn stage_main(role: StageName) -> i32 {
    stage_main_with(role, run_stage)
}

/// [`stage_main`] with another runner of the parsed options (`qc_fmu::run_stage`: the
/// built-in stages and an FMU in their place).
pub fn stage_main_with(role: StageName, run: impl FnOnce(StageName, &StageArgs) -> i32) -> i32 {
    use clap::Parser;
    match AliasCli::try_parse() {
        Ok(cli) => run(role, &cli.args),
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            code
        }
    }
}

/// Runs one stage process: build the stage from the scenario file, run the loop. Returns the
/// exit code (0 after a stop message; 3 for an injected `exit` fault; 1 for any other error;
/// 128 + signal after SIGINT/SIGTERM). Errors go to stderr, naming the stage.
pub fn run_stage(role: StageName, args: &StageArgs) -> i32 {
    run_stage_with(role, args, run_role)
}

/// A stage process whose loop is `body` (the bench's own stages, or another program that runs
/// [`run_chain`] with its own [`TryStage`], such as the Zenoh bridge): the thread's name, the
/// exit codes and the error messages of [`run_stage`].
pub fn run_stage_with(
    role: StageName,
    args: &StageArgs,
    body: impl FnOnce(StageName, &StageArgs) -> Result<u64, StageError> + std::panic::UnwindSafe,
) -> i32 {
    rt::set_thread_name(role.binary());
    match std::panic::catch_unwind(|| body(role, args)) {
        Ok(Ok(_ticks)) => 0,
        Ok(Err(StageError::Terminated(sig))) => 128 + sig,
        Ok(Err(e @ StageError::InjectedExit(_))) => {
            eprintln!("{}: {e}", role.binary());
            INJECTED_EXIT_STATUS
        }
        Ok(Err(e)) => {
            eprintln!("{}: run {}: {e}", role.binary(), args.run_id);
            1
        }
        Err(_) => {
            eprintln!(
                "{}: run {}: internal error (panic)",
                role.binary(),
                args.run_id
            );
            1
        }
    }
}
