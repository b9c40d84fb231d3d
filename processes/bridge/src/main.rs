//! `qc-bridge`: a stage of the ring on another host, over Zenoh (see the crate's docs and
//! docs/architecture.md, "A stage on another host").

use clap::{Parser, Subcommand};
use qc_bridge::host::{self, HostOptions};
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
    /// The local half, started by the bench in the stage's place:
    /// `[stages] controller = ["qc-bridge", "stage", "controller", "--connect", "tcp/HOST:7447"]`
    /// (the bench appends the stage options).
    Stage {
        /// The stage to run remotely: sensor, estimator or controller.
        role: StageName,
        /// The host's Zenoh endpoint, e.g. `tcp/192.168.1.20:7447`.
        #[arg(long, value_name = "ENDPOINT")]
        connect: String,
        #[command(flatten)]
        args: StageArgs,
    },
    /// The host half, on the machine where the stage runs: serves the sessions of local benches
    /// one after the other until SIGINT/SIGTERM.
    Host {
        /// The Zenoh endpoint to listen on (loopback unless you name another address).
        #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
        listen: String,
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
        /// The base directory of this host's iceoryx2 roots (default: `$QCB_IOX_BASE` or the
        /// bench's default).
        #[arg(long, value_name = "DIR")]
        iox_base: Option<PathBuf>,
        /// End after this many sessions.
        #[arg(long, value_name = "N")]
        sessions: Option<u64>,
    },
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
            args,
        } => run_stage_with(role, &args, |role, args| {
            qc_bridge::local::run(role, args, &connect)
        }),
        Verb::Host {
            listen,
            bench,
            cpu,
            fifo,
            iox_base,
            sessions,
        } => {
            let opts = HostOptions {
                listen,
                bench: bench.unwrap_or_else(default_bench),
                cpu,
                fifo,
                iox_base: iox_base.unwrap_or_else(qc_runtime::names::iox_base),
                sessions,
            };
            match host::serve(&opts) {
                Ok(()) => 0,
                Err(e) => {
                    eprintln!("qc-bridge: {e}");
                    1
                }
            }
        }
    };
    std::process::exit(code);
}
