//! Cost of the calibration gradient per model step: duals through the roll-out vs
//! per-step Jacobians with the forward sensitivity recursion.
fn main() {}
