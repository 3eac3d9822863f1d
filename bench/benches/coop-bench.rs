//! `cargo bench -p coop-bench -- [section ...] [--quick]`: coop's figures, each next to its
//! reference (coop_bench's docs).

fn main() -> std::process::ExitCode {
    coop_bench::main()
}
