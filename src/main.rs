//! `capsule-view`: thin binary — parse the command line, call the library, map errors to exit
//! codes (0 ok, 1 failure, 2 invalid input, 3 the run went unstable).

mod cli;

fn main() {
    std::process::exit(cli::main());
}
