//! The `exocal` binary: parse the command line, call the library, print the error chain
//! and map it to an exit status (0 success, 1 a check failed, 2 bad input or usage).

mod cli;

fn main() {
    std::process::exit(cli::main());
}
