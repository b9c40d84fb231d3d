fn main() -> std::process::ExitCode {
    qc_bench::cli::main()
}
