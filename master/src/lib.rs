//! The yawguard co-simulation master.
//!
//! Loads FMI 2.0 Co-Simulation FMUs (ours, and those of other exporters),
//! connects them as a TOML system file says, steps them on a fixed grid of
//! integer ticks (multi-rate, Gauss-Seidel or parallel Jacobi), records CSV and
//! MCAP, computes metrics and writes summary.json. It talks to FMUs only
//! through the FMI C ABI, never by linking an FMU crate.
//!
//! # Import crate: `fmi-rs`, not `fmi`
//!
//! Two maintained crates read FMI 2.0 FMUs. `fmi` (jondo2010) generates its C
//! bindings with bindgen (`fmi-sys` needs libclang at build time, which this
//! machine and a fresh CI machine do not have), uses a strict schema-derived
//! deserializer, and brings second copies of `zip` (8.x) and `libloading`
//! (0.8.x) into the tree. `fmi-rs` (CATIA-Systems, the FMPy authors) needs no
//! bindgen, shares our `zip` 9 / `libloading` 0.9 / `quick-xml`, parses the
//! modelDescription tolerantly (annotations, vendor extensions, either naming
//! convention) and carries a port of FMPy's validator. So the master uses
//! `fmi-rs` for reading and validating modelDescription.xml ([`fmu::Model`],
//! [`validate`]).
//!
//! The C-ABI calls are a thin layer of our own ([`fmi2`]) over `libloading`:
//! `fmi-rs`'s `FMU2<CS>` hands `fmi2Instantiate` a callback struct that lives on
//! the stack, is not `Send` (the Jacobi scheme steps instances on worker
//! threads), and trusts the raw status integer to be a valid Rust enum. Our
//! layer owns the callback struct for the instance's lifetime, resolves each
//! function once to a plain pointer, and never allocates in the stepping loop.
//! FMU log messages are printf-formatted by a 40-line C shim (`csrc/logger.c`),
//! because stable Rust cannot define a C-variadic callback.
//!
//! # Modules
//!
//! - [`fmu`]: safe extraction (no `..`, no absolute paths, no links, size cap,
//!   binary required), the model description, instantiation.
//! - [`system`]: the system file and its checks ([`system::load`]).
//! - [`simulate`]: one FMU as a system (the `simulate` command).
//! - [`sim`]: the stepping engine, recorders, failures, summary.json.
//! - [`report`]: PNG plots and report.md of a run directory (`yawguard report`).
//! - [`eval`]: the closed-loop evaluation matrix (`yawguard eval`).
//! - [`map`] (`--map`: a foreign FMU's names), [`units`] (conversions from the
//!   FMUs' UnitDefinitions).
//! - [`record`], [`input`], [`metrics`], [`batch`], [`validate`], [`util`].

pub mod batch;
pub mod eval;
pub mod fmi2;
pub mod fmu;
pub mod input;
pub mod map;
pub mod metrics;
pub mod record;
pub mod report;
pub mod sim;
pub mod simulate;
pub mod system;
pub mod traces;
pub mod units;
pub mod util;
pub mod validate;
