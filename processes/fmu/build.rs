//! Builds the FMU stage's logger shim (src/logger.c): FMI 2.0's logger callback is a C
//! variadic function (printf-style arguments), which stable Rust cannot define.

fn main() {
    println!("cargo:rerun-if-changed=src/logger.c");
    println!("cargo:rerun-if-changed=fmi2/headers");
    cc::Build::new()
        .file("src/logger.c")
        .include("fmi2/headers")
        .warnings(true)
        .extra_warnings(true)
        .compile("qcb_fmi2_logger");
}
