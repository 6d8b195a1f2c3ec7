//! The `relight` binary: the command line over the library. `cli` parses the arguments, calls
//! the library and turns its typed errors into messages on stderr and an exit code; it is not
//! part of the library's public interface.

mod cli;

fn main() {
    std::process::exit(cli::run());
}
