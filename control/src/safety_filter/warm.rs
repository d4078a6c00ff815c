//! Warm start of the decision variable P (per-wheel pressures over the horizon): the previous
//! solution shifted by one interval (its last interval repeated), with the first interval
//! either set to the AI proposal or kept from the shifted solution.

use serde::{Deserialize, Serialize};

/// How the decision variable is initialised at each invocation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum InitMode {
    /// The first interval is the AI proposal, the rest the shifted previous solution (the
    /// paper's first mode).
    #[default]
    AiFirst,
    /// The shifted previous solution throughout (pure warm start).
    WarmStart,
}

impl InitMode {
    /// The FMI integer code (0 AI first, 1 pure warm start).
    pub fn code(self) -> i32 {
        match self {
            InitMode::AiFirst => 0,
            InitMode::WarmStart => 1,
        }
    }

    /// From the FMI integer code.
    pub fn from_code(c: i32) -> Option<Self> {
        match c {
            0 => Some(InitMode::AiFirst),
            1 => Some(InitMode::WarmStart),
            _ => None,
        }
    }
}

/// The initial P for a horizon of `n` intervals: without a previous solution (or one of
/// another length) the AI proposal everywhere; else the shifted previous solution, its first
/// interval replaced by the AI proposal in [`InitMode::AiFirst`]. `ai` is already within the
/// bounds.
pub fn initial(mode: InitMode, previous: &[[f64; 4]], ai: [f64; 4], n: usize) -> Vec<[f64; 4]> {
    if previous.len() != n || n == 0 {
        return vec![ai; n];
    }
    let mut p: Vec<[f64; 4]> = previous[1..].to_vec();
    p.push(previous[n - 1]);
    if mode == InitMode::AiFirst {
        p[0] = ai;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_and_modes() {
        let prev = vec![[1.0; 4], [2.0; 4], [3.0; 4]];
        let ai = [9.0, 8.0, 7.0, 6.0];
        assert_eq!(
            initial(InitMode::WarmStart, &prev, ai, 3),
            vec![[2.0; 4], [3.0; 4], [3.0; 4]]
        );
        assert_eq!(
            initial(InitMode::AiFirst, &prev, ai, 3),
            vec![ai, [3.0; 4], [3.0; 4]]
        );
        assert_eq!(initial(InitMode::WarmStart, &[], ai, 2), vec![ai; 2]);
        assert_eq!(initial(InitMode::AiFirst, &prev, ai, 4), vec![ai; 4]);
    }
}
