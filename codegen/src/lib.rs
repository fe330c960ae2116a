//! rotorgen's front end: the `rotorgen` command-line interface and the reports it prints.
//!
//! The maths lives in `synth`; this crate turns its results into text, JSON and (later) code.

pub mod accept_arg;
pub mod allocate_report;
pub mod check_report;
pub mod cli;
pub mod control_report;
pub mod destination;
pub mod diagnostics;
/// The code generator, a crate of its own (`rotorgen-generate`), under the name the CLI and its
/// tests have always used.
pub use rotorgen_generate as generate;
pub mod generate_cmd;
pub mod px4;
pub mod px4_cmd;
pub mod report;
pub mod simulate_report;
pub mod verify_cmd;
pub mod verify_shard;
