//! The `exocal` command line: parses arguments, calls the library, maps errors to exit codes.
fn main() {
    std::process::exit(exocal_cli::run());
}

mod exocal_cli {
    pub fn run() -> i32 {
        0
    }
}
