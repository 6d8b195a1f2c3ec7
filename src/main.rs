//! The `relight` binary: a thin shell over the library's `cli` module.

fn main() {
    std::process::exit(relight::cli::run());
}
