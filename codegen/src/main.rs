//! The `rotorgen` command-line tool; all logic lives in [`codegen::cli`].

fn main() -> std::process::ExitCode {
    codegen::cli::run(std::env::args_os())
}
