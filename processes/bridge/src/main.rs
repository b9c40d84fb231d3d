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

/// The host's options, its files read; the error names the option.
fn host_options(h: HostArgs) -> Result<HostOptions, String> {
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
        iox_base: h.iox_base.unwrap_or_else(qc_runtime::names::iox_base),
        sessions: h.sessions,
    })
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
    /// The base directory of this host's iceoryx2 roots (default: `$QCB_IOX_BASE` or the
    /// bench's default).
    #[arg(long, value_name = "DIR")]
    iox_base: Option<PathBuf>,
    /// End after this many sessions.
    #[arg(long, value_name = "N")]
    sessions: Option<u64>,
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
        Verb::Host(h) => match host_options(h).and_then(|o| host::serve(&o)) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("qc-bridge: {e}");
                1
            }
        },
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
