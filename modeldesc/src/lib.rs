//! FMI 2.0 Co-Simulation modelDescription for yawguard's own FMUs: the types, the XML writer,
//! the rule checker and the unit registry. Reading foreign files is the master's job and
//! builds on an FMI library, not on this crate.

pub mod check;
pub mod types;
pub mod units;
pub mod write;

#[cfg(test)]
mod tests;

// The test sample is shared with the examples, which name this crate `modeldesc`.
#[cfg(test)]
extern crate self as modeldesc;

pub use check::{check, Problem};
pub use types::*;
pub use write::{derive_guid, to_xml, WriteError};
