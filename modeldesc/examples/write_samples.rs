//! Writes modelDescription.xml files for cross-checking this crate's writer and checker with
//! an external validator (FMPy), by hand:
//!
//! - `cargo run -p modeldesc --example write_samples -- samples DIR`: variants of the test
//!   sample as `DIR/<variant>/modelDescription.xml`; `fmpy.validation.validate_fmu(dir)` must
//!   report nothing for each.
//! - `cargo run -p modeldesc --example write_samples -- combinations DIR`: for every causality
//!   x variability x initial x (start or not) of one Real (and of one Integer) variable next
//!   to the sample, `DIR/<n>/modelDescription.xml` (ModelStructure completed as the checker
//!   expects) and a line "<n> accepted|refused(<rules>) <what>" in `DIR/manifest.txt`, to
//!   compare FMPy's verdicts with the checker's.

#[path = "../src/tests/sample.rs"]
mod sample;

use modeldesc::types::*;
use sample::{ra, real, sample};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["samples", dir] => samples(dir),
        ["combinations", dir] => combinations(dir),
        _ => {
            eprintln!("usage: write_samples samples DIR | write_samples combinations DIR");
            std::process::exit(2);
        }
    }
}

fn samples(dir: &str) {
    let mut variants = vec![("sample", sample())];
    let mut md = sample();
    md.model_variables.truncate(1);
    md.model_variables[0].causality = Causality::Local;
    md.model_variables[0].variability = Variability::Fixed;
    md.model_variables[0].kind = VariableKind::Real(RealAttrs {
        start: Some(1.0),
        ..Default::default()
    });
    md.model_variables[0].initial = Some(Initial::Approx);
    md.model_structure = ModelStructure::default();
    md.unit_definitions.clear();
    md.type_definitions.clear();
    md.log_categories.clear();
    md.default_experiment = None;
    variants.push(("minimal", md));
    for (name, md) in variants {
        let d = std::path::Path::new(&dir).join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(
            d.join("modelDescription.xml"),
            modeldesc::to_xml(&md).unwrap(),
        )
        .unwrap();
    }
}

fn combinations(dir: &str) {
    use std::fmt::Write as _;
    let causalities = [
        Causality::Parameter,
        Causality::CalculatedParameter,
        Causality::Input,
        Causality::Output,
        Causality::Local,
    ];
    let variabilities = [
        Variability::Constant,
        Variability::Fixed,
        Variability::Tunable,
        Variability::Discrete,
        Variability::Continuous,
    ];
    let initials = [
        None,
        Some(Initial::Exact),
        Some(Initial::Approx),
        Some(Initial::Calculated),
    ];
    let mut manifest = String::new();
    let mut n = 0;
    for integer in [false, true] {
        for c in causalities {
            for v in variabilities {
                for init in initials {
                    for with_start in [false, true] {
                        let mut md = sample();
                        let mut x = real("x", 100, c, v);
                        x.initial = init;
                        if integer {
                            x.kind = VariableKind::Integer(IntegerAttrs {
                                start: with_start.then_some(1),
                                ..Default::default()
                            });
                        } else {
                            ra(&mut x).start = with_start.then_some(1.0);
                        }
                        md.model_variables.push(x.clone());
                        let index = md.model_variables.len() as u32;
                        if c == Causality::Output {
                            md.model_structure.outputs.push(Unknown::new(index));
                        }
                        let computed = matches!(
                            x.effective_initial(),
                            Some(Initial::Approx | Initial::Calculated)
                        );
                        if (c == Causality::Output && computed)
                            || c == Causality::CalculatedParameter
                        {
                            md.model_structure
                                .initial_unknowns
                                .push(Unknown::new(index));
                        }
                        let verdict = match modeldesc::check(&md) {
                            Ok(()) => "accepted".to_string(),
                            Err(p) => {
                                let rules: Vec<&str> = p.iter().map(|p| p.rule).collect();
                                format!("refused({})", rules.join(","))
                            }
                        };
                        let d = std::path::Path::new(&dir).join(n.to_string());
                        std::fs::create_dir_all(&d).unwrap();
                        std::fs::write(
                            d.join("modelDescription.xml"),
                            modeldesc::write::to_xml_unchecked(&md),
                        )
                        .unwrap();
                        writeln!(
                            manifest,
                            "{n} {verdict} {} {} {} {:?} start={with_start}",
                            if integer { "Integer" } else { "Real" },
                            c.as_str(),
                            v.as_str(),
                            init.map(|i| i.as_str())
                        )
                        .unwrap();
                        n += 1;
                    }
                }
            }
        }
    }
    std::fs::write(std::path::Path::new(&dir).join("manifest.txt"), manifest).unwrap();
}
