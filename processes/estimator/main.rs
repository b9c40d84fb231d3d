fn main() {
    eprintln!("the multi-process stages are not built yet");
    std::process::exit(2);
}
