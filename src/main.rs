//! The `cpsbench` binary: parse the command line and dispatch into the library.

fn main() {
    std::process::exit(cpsbench::cli::main());
}
