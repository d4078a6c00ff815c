//! Rules on ModelStructure: indices in range, Outputs exactly the outputs and
//! InitialUnknowns exactly what initialisation computes, each ascending.

use std::collections::BTreeSet;

use super::Checker;
use crate::types::*;

impl<'a> Checker<'a> {
    /// The 1-based index of `v` in ModelVariables, if `index` is valid.
    fn at(&self, index: u32) -> Option<&'a ScalarVariable> {
        (index as usize)
            .checked_sub(1)
            .and_then(|k| self.md.model_variables.get(k))
    }

    /// The variable named in a problem about the unknown `index`.
    fn name_at(&self, index: u32) -> Option<String> {
        self.at(index).map(|v| v.name.clone())
    }

    pub(super) fn structure(&mut self) {
        let md = self.md;
        let ms = &md.model_structure;
        let nvars = md.model_variables.len();

        // Indices in range, in every list.
        for (list, unknowns) in [
            ("Outputs", &ms.outputs),
            ("InitialUnknowns", &ms.initial_unknowns),
        ] {
            for u in unknowns {
                if self.at(u.index).is_none() {
                    self.top(
                        "unknown-index",
                        format!(
                            "ModelStructure/{list}: index {} is not a variable index (1..={nvars})",
                            u.index
                        ),
                    );
                }
            }
        }

        // Outputs: exactly the outputs, ascending.
        let expected: Vec<u32> = index_where(md, |v| v.causality == Causality::Output);
        self.exact_list("outputs", "Outputs", &ms.outputs, &expected);

        // InitialUnknowns: outputs with initial approx/calculated and calculated parameters.
        let expected: Vec<u32> = index_where(md, |v| {
            (v.causality == Causality::Output
                && matches!(
                    v.effective_initial(),
                    Some(Initial::Approx | Initial::Calculated)
                ))
                || v.causality == Causality::CalculatedParameter
        });
        self.exact_list(
            "initial-unknowns",
            "InitialUnknowns",
            &ms.initial_unknowns,
            &expected,
        );
    }

    /// `list` must hold exactly `expected` (ascending indices), each once, in that order.
    fn exact_list(&mut self, rule: &'static str, list: &str, got: &[Unknown], expected: &[u32]) {
        let got_idx: Vec<u32> = got.iter().map(|u| u.index).collect();
        if got_idx == expected {
            return;
        }
        let exp: BTreeSet<u32> = expected.iter().copied().collect();
        let have: BTreeSet<u32> = got_idx.iter().copied().collect();
        let mut specific = false;
        for i in exp.difference(&have) {
            specific = true;
            let name = self.name_at(*i).unwrap_or_default();
            self.var(
                &name,
                rule,
                format!("missing from ModelStructure/{list} (index {i})"),
            );
        }
        for i in have.difference(&exp) {
            if let Some(name) = self.name_at(*i) {
                specific = true;
                self.var(
                    &name,
                    rule,
                    format!("must not be listed in ModelStructure/{list} (index {i})"),
                );
            }
        }
        if have.len() != got_idx.len() {
            specific = true;
            self.top(
                rule,
                format!("ModelStructure/{list} lists an index more than once: {got_idx:?}"),
            );
        }
        if !specific {
            self.top(
                rule,
                format!(
                    "ModelStructure/{list} must list its indices in ascending order: got \
                     {got_idx:?}, expected {expected:?}"
                ),
            );
        }
    }
}

/// The 1-based indices of the variables that satisfy `pred`, ascending.
fn index_where(md: &ModelDescription, pred: impl Fn(&ScalarVariable) -> bool) -> Vec<u32> {
    md.model_variables
        .iter()
        .enumerate()
        .filter(|(_, v)| pred(v))
        .map(|(i, _)| (i + 1) as u32)
        .collect()
}
