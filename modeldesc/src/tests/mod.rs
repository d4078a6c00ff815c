//! Tests of the writer, the checker and the GUID, on descriptions written here from scratch.

mod check_rules;
mod guid;
mod writer;

use crate::units;

mod sample;

pub(crate) use sample::{ra, real, sample};

#[test]
fn sample_is_valid() {
    let md = sample();
    if let Err(problems) = crate::check(&md) {
        let lines: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
        panic!("sample refused:\n{}", lines.join("\n"));
    }
}

#[test]
fn every_known_unit_passes_the_checker() {
    let mut md = sample();
    md.unit_definitions = units::known_names()
        .iter()
        .map(|n| units::lookup(n).unwrap())
        .collect();
    assert_eq!(crate::check(&md), Ok(()));
}
