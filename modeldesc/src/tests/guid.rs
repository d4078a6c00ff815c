//! derive_guid: format, stability, sensitivity to content, independence of the guid itself.

use super::{ra, sample};
use crate::derive_guid;

fn is_guid_format(g: &str) -> bool {
    let Some(inner) = g.strip_prefix('{').and_then(|s| s.strip_suffix('}')) else {
        return false;
    };
    let groups: Vec<&str> = inner.split('-').collect();
    groups.iter().map(|s| s.len()).eq([8, 4, 4, 4, 12])
        && groups.iter().all(|s| {
            s.bytes()
                .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
        })
}

#[test]
fn guid_has_braced_uuid_v5_format() {
    let g = derive_guid(&sample());
    assert!(is_guid_format(&g), "{g}");
    // Version nibble 5, RFC 4122 variant.
    let u = uuid::Uuid::parse_str(g.trim_matches(['{', '}'])).unwrap();
    assert_eq!(u.get_version_num(), 5);
    assert_eq!(u.get_variant(), uuid::Variant::RFC4122);
}

#[test]
fn guid_stable_for_equal_descriptions() {
    let a = sample();
    let b = sample();
    assert_eq!(derive_guid(&a), derive_guid(&b));
    assert_eq!(derive_guid(&a), derive_guid(&a.clone()));
}

#[test]
fn guid_ignores_the_guid() {
    let a = sample();
    let mut b = sample();
    b.guid = "{something else}".into();
    assert_eq!(derive_guid(&a), derive_guid(&b));
}

/// A mutation of the sample.
type Change = Box<dyn Fn(&mut crate::ModelDescription)>;

#[test]
fn guid_changes_when_a_variable_changes() {
    let base = derive_guid(&sample());
    let changes: Vec<Change> = vec![
        Box::new(|md| md.model_variables[1].name = "vy".into()),
        Box::new(|md| md.model_variables[1].value_reference = 42),
        Box::new(|md| ra(&mut md.model_variables[1]).start = Some(20.000000000000004)),
        Box::new(|md| ra(&mut md.model_variables[6]).start = Some(0.0)), // was -0
        Box::new(|md| ra(&mut md.model_variables[1]).unit = Some("km/h".into())),
        Box::new(|md| md.model_variables[1].description = Some("speed".into())),
        Box::new(|md| md.model_variables[1].causality = crate::Causality::Output),
        Box::new(|md| {
            md.model_variables.swap(0, 1);
        }),
        Box::new(|md| {
            md.model_variables.pop();
        }),
        Box::new(|md| {
            md.model_structure.initial_unknowns.pop();
        }),
        Box::new(|md| md.co_simulation.model_identifier = "other".into()),
        Box::new(|md| md.default_experiment = None),
    ];
    let mut seen = std::collections::HashSet::new();
    seen.insert(base.clone());
    for (i, change) in changes.iter().enumerate() {
        let mut md = sample();
        change(&mut md);
        let g = derive_guid(&md);
        assert_ne!(g, base, "change {i} did not change the GUID");
        assert!(seen.insert(g), "change {i} collides with another change");
    }
}
