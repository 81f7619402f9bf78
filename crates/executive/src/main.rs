//! `robocook`: the RoboCook-rs command-line program ([`robocook_executive::cli`]). It does not link libtorch; the
//! commands that run a learned model re-run as `robocook-torch`, the same program with libtorch's runtime.

/// mimalloc keeps freed memory for reuse: a camera frame's ~5-18 MB of images, allocated anew for each frame the
/// IPC cell delivers, otherwise comes from fresh pages each time (glibc maps and unmaps blocks that large), and the
/// page faults were a third of a frame's transfer.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    robocook_executive::cli::main(None)
}
