//! `robocook-torch`: the `robocook` command-line program with libtorch's model runtime. `robocook` runs the commands
//! that need a learned model (`robocook real-check --predictor gnn`) as this binary, found beside it; it can be run
//! directly too.

/// The same allocator as `robocook`'s (see its `main.rs`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    robocook_executive::cli::main(Some(&robocook_models::TorchRuntime))
}
