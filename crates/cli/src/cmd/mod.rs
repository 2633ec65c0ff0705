//! One file per subcommand; each owns its clap `Args` struct and a `run` function.

pub mod debug;
pub mod eval;
pub mod export;
pub mod plan;
pub mod report;
pub mod suite;
pub mod sweep;
pub mod train;
pub mod validate;
pub mod view;
