//! `qc-bridge`: a stage of the ring on another host, over Zenoh (see the crate's docs and
//! docs/architecture.md, "A stage on another host").

use clap::{Args, Parser, Subcommand};
use qc_bridge::host::{self, HostOptions};
use qc_bridge::link::{Side, Tls};
use qc_runtime::stage::run_stage_with;
use qc_runtime::StageArgs;
use qc_stages::StageName;
use std::path::PathBuf;

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

#[derive(Parser)]
#[command(
    name = "qc-bridge",
    version,
    about = "Run one stage of the bench's ring on another host, joined by Zenoh"
)]
struct Cli {
    #[command(subcommand)]
    verb: Verb,
}

#[derive(Subcommand)]
enum Verb {
    /// The local half, started by the bench in the stage's place: `[stages] controller =
    /// ["qc-bridge", "stage", "controller", "--connect", "tls/HOST:7447", "--certs", "DIR"]`
    /// (the bench appends the stage options).
    Stage {
        /// The stage to run remotely: sensor, estimator or controller.
        role: StageName,
        /// The host's Zenoh endpoint, e.g. `tls/192.168.1.20:7447` (TLS only; the host's
        /// certificate must name that address).
        #[arg(long, value_name = "ENDPOINT")]
        connect: String,
        /// The folder of this side's certificate: ca.pem, client.pem, client.key
        /// (`qc-bridge certs`).
        #[arg(long, value_name = "DIR")]
        certs: PathBuf,
        #[command(flatten)]
        args: StageArgs,
    },
    /// The host half, on the machine where the stage runs: serves the sessions of local benches
    /// one at a time (a request meanwhile is refused as busy) until SIGINT/SIGTERM. Only a peer
    /// with a certificate from the CA of --certs gets a link.
    Host(HostArgs),
    /// The bare Zenoh ring: pings a host's echo over the same configuration and transport as
    /// the bridge (mutual TLS over TCP) with messages of a stage's input size, and writes every
    /// round trip (ns, little-endian u64) to --out; `bench latency --vs` runs it beside the
    /// bridged stage.
    Ping(PingArgs),
    /// Makes a certificate authority and two pairs signed by it in DIR: ca.pem, host.pem +
    /// host.key (for `host --certs`), client.pem + client.key (for `stage --certs`). The CA's
    /// key is not kept. Never overwrites a file.
    Certs {
        /// The folder to write (created 0700).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// A name or address the local halves connect to the host by (repeat it; default:
        /// localhost, 127.0.0.1, ::1).
        #[arg(long = "host-name", value_name = "NAME")]
        host_names: Vec<String>,
    },
}

/// The host's options, its files read; the error names the option. Bad values of the
/// emulated delay are `Err(Ok(..))` (exit 2), the rest `Err(Err(..))`.
fn host_options(h: HostArgs) -> Result<HostOptions, Result<String, String>> {
    let delay = match h.emulate_delay_us {
        Some(d) => Some(std::sync::Arc::new(
            qc_bridge::emulate::EmulatedDelay::new(
                d,
                h.emulate_jitter_us.unwrap_or(0),
                h.seed.unwrap_or(1),
            )
            .map_err(|e| Ok(e.to_string()))?,
        )),
        None => None,
    };
    host_files(h, delay).map_err(Err)
}

fn host_files(
    h: HostArgs,
    delay: Option<std::sync::Arc<qc_bridge::emulate::EmulatedDelay>>,
) -> Result<HostOptions, String> {
    let tls = Tls::in_dir(&h.certs, Side::Listen)?;
    let stage_config = match &h.stage_config {
        Some(p) => Some(
            std::fs::read_to_string(p)
                .map_err(|e| format!("--stage-config {}: {e}", p.display()))?,
        ),
        None => None,
    };
    Ok(HostOptions {
        listen: h.listen,
        tls,
        role: h.stage,
        stage_config,
        bench: h.bench.unwrap_or_else(default_bench),
        cpu: h.cpu,
        fifo: h.fifo,
        poll: std::time::Duration::from_micros(h.poll_us),
        iox_base: h.iox_base.unwrap_or_else(qc_runtime::names::iox_base),
        sessions: h.sessions,
        delay,
    })
}

#[derive(Args)]
struct PingArgs {
    /// The host's Zenoh endpoint (as for `stage --connect`).
    #[arg(long, value_name = "ENDPOINT")]
    connect: String,
    /// The folder of this side's certificate (as for `stage --certs`).
    #[arg(long, value_name = "DIR")]
    certs: PathBuf,
    /// Messages of this stage's input size: sensor, estimator or controller.
    #[arg(long, value_name = "ROLE", default_value = "controller")]
    role: StageName,
    /// Round trips measured.
    #[arg(long, value_name = "N", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    count: u64,
    /// Unmeasured round trips first.
    #[arg(long, value_name = "N", default_value_t = 100)]
    warmup: u64,
    /// One ping per period (µs; 0: back to back). Default: the ring's tick, 1000 µs.
    #[arg(long, value_name = "US", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    period_us: u64,
    /// Pin the pinging thread to this CPU once the session is open.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// The file of the round trips.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

/// The size of `role`'s input message.
fn input_bytes(role: StageName) -> Result<usize, String> {
    use qc_wire::{EstimateMsg, MeasMsg, PlantMsg};
    match role {
        StageName::Sensor => Ok(std::mem::size_of::<PlantMsg>()),
        StageName::Estimator => Ok(std::mem::size_of::<MeasMsg>()),
        StageName::Controller => Ok(std::mem::size_of::<EstimateMsg>()),
        StageName::Plant => Err("--role plant: the plant cannot be remote".into()),
    }
}

fn run_ping(p: PingArgs) -> i32 {
    let opts = match input_bytes(p.role).and_then(|bytes| {
        Ok(qc_bridge::echo::PingOptions {
            connect: p.connect,
            tls: Tls::in_dir(&p.certs, Side::Connect)?,
            bytes,
            count: p.count,
            warmup: p.warmup,
            period: (p.period_us > 0).then(|| std::time::Duration::from_micros(p.period_us)),
            cpu: p.cpu,
            out: p.out,
        })
    }) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("qc-bridge ping: {e}");
            return 2;
        }
    };
    match qc_bridge::echo::ping(&opts) {
        Ok(mut rtts) => {
            rtts.sort_unstable();
            let q = |f: f64| rtts[((rtts.len() - 1) as f64 * f).round() as usize] as f64 / 1000.0;
            println!(
                "qc-bridge ping: {} round trips of {} bytes to {}: p50 {:.1} us, p99.9 {:.1} us, max {:.1} us",
                rtts.len(),
                opts.bytes,
                opts.connect,
                q(0.5),
                q(0.999),
                q(1.0)
            );
            0
        }
        Err(e) => {
            eprintln!("qc-bridge ping: {e}");
            1
        }
    }
}

#[derive(Args)]
struct HostArgs {
    /// The one stage this host runs: sensor, estimator or controller.
    #[arg(long, value_name = "ROLE")]
    stage: StageName,
    /// The Zenoh endpoint to listen on (TLS only; loopback unless you name another
    /// address).
    #[arg(long, value_name = "ENDPOINT", default_value = "tls/127.0.0.1:7447")]
    listen: String,
    /// The folder of this side's certificate: ca.pem, host.pem, host.key (`qc-bridge certs`).
    #[arg(long, value_name = "DIR")]
    certs: PathBuf,
    /// This host's own program or FMU for the stage: a TOML file holding only a `[stages]`
    /// table with the stage's entry (as in a scenario). Default: the bench's built-in stage.
    /// A caller's `[stages]` is never used.
    #[arg(long, value_name = "FILE")]
    stage_config: Option<PathBuf>,
    /// The bench executable that runs the stage (`bench stage ROLE`); default: the `bench`
    /// beside this executable, else `bench` in PATH.
    #[arg(long, value_name = "PATH")]
    bench: Option<PathBuf>,
    /// Pin the stage to this CPU of the host.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// SCHED_FIFO for the stage where permitted.
    #[arg(long)]
    fifo: bool,
    /// Poll for the stage's output this many µs after each input before sleeping on its
    /// notifier: the output's return is then seen at once, not after a thread's wake-up, at
    /// the cost of a CPU spinning for up to this long per tick (give the host a CPU of its
    /// own beside the stage's). 0: sleep at once.
    #[arg(long, value_name = "US", default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1000))]
    poll_us: u64,
    /// The base directory of this host's iceoryx2 roots (default: `$QCB_IOX_BASE` or the
    /// bench's default).
    #[arg(long, value_name = "DIR")]
    iox_base: Option<PathBuf>,
    /// End after this many sessions.
    #[arg(long, value_name = "N")]
    sessions: Option<u64>,
    /// TEST OPTION, standing in for a slower link: hold each reply (every output of a session,
    /// every echo) for a seeded delay of this many µs ± --emulate-jitter-us (uniform) before it
    /// is sent.
    #[arg(long, value_name = "US")]
    emulate_delay_us: Option<u64>,
    /// The emulated delay's spread (µs, at most the delay; default 0).
    #[arg(long, value_name = "US", requires = "emulate_delay_us")]
    emulate_jitter_us: Option<u64>,
    /// The emulated delay's seed (default 1).
    #[arg(long, value_name = "N", requires = "emulate_delay_us")]
    seed: Option<u64>,
}

/// The `bench` beside this executable (cargo puts both in target/release), else PATH's.
fn default_bench() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("bench")))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from("bench"))
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.verb {
        Verb::Stage {
            role,
            connect,
            certs,
            args,
        } => run_stage_with(role, &args, |role, args| {
            qc_bridge::local::run(role, args, &connect, &certs)
        }),
        Verb::Host(h) => match host_options(h) {
            Err(Ok(bad)) => {
                eprintln!("qc-bridge host: {bad}");
                2
            }
            Err(Err(e)) => {
                eprintln!("qc-bridge: {e}");
                1
            }
            Ok(o) => match host::serve(&o) {
                Ok(()) => 0,
                Err(e) => {
                    eprintln!("qc-bridge: {e}");
                    1
                }
            },
        },
        Verb::Ping(p) => run_ping(p),
        Verb::Certs { out, host_names } => {
            let names: Vec<String> = if host_names.is_empty() {
                qc_bridge::certs::DEFAULT_HOST_NAMES
                    .iter()
                    .map(|s| s.to_string())
                    .collect()
            } else {
                host_names
            };
            match qc_bridge::certs::write(&out, &names) {
                Ok(files) => {
                    for f in files {
                        println!("{}", f.display());
                    }
                    0
                }
                Err(e) => {
                    eprintln!("qc-bridge certs: {e}");
                    1
                }
            }
        }
    };
    std::process::exit(code);
}
