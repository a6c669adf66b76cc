//! The `cpsbench` binary: parse the command line and dispatch into the library.
//! The command line lives here ([`cli`]), not in the library.

mod cli;

/// mimalloc instead of the system allocator: matrix cells run on several
/// threads and rapier allocates small buffers every physics substep; glibc's
/// malloc made concurrent cells ~35% slower each than running them alone.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    // Die quietly on a closed pipe (`cpsbench plants | head`) like other Unix
    // tools, instead of Rust's default of ignoring SIGPIPE and panicking in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of a signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::process::exit(cli::main());
}
