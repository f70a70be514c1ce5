//! The `grouser` binary: parses the command line and hands over to `cli` (glue only).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
