//! The `cpsbench` binary: parse the command line and dispatch into the library.

/// mimalloc instead of the system allocator: matrix cells run on several
/// threads and rapier allocates small buffers every physics substep; glibc's
/// malloc made concurrent cells ~35% slower each than running them alone.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    std::process::exit(cpsbench::cli::main());
}
