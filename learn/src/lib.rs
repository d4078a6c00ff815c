//! learn: fitting Vehicle7 to reference traces, and the RL brake policy; FMI-free.
//!
//! Calibration (`yawguard calibrate`, the binary `yawguard-learn calibrate`): the paper's
//! pipeline of fitting the differentiable 7-DOF model to high-fidelity traces by gradients
//! through roll-outs.
//!
//! - [`data`]: trace sets as `yawguard traces` writes them, or foreign ones through a
//!   column mapping (name, gain, offset per signal);
//! - [`config`]: the calibration config (windows, loss weights, optimiser, freezing, stages);
//! - [`start`]: the start guess, the reference vehicle's configuration mapped onto Vehicle7;
//! - [`rollout`]: windows, InitState, the loss and its exact gradient (forward sensitivities
//!   carried by dual numbers), validation roll-outs;
//! - [`calibrate`]: Adam in the bounds, schedule, early stopping, stages, parallel and
//!   deterministic;
//! - [`output`]: validation, params.toml, report.json and the plots.
//!
//! The known answer (learn/tests/calibration.rs, `recovers_perturbed_parameters`): traces
//! made by Vehicle7 itself, the six well-excited parameters steering_ratio, yaw_inertia,
//! pky1, brake_gain_front, cg_height and pdy1 perturbed by -20 % to +20 %; the fit recovers
//! each within 2 % of its true value and at least 4x closer than its start, the held-out
//! loss falls below 1 % of its start, and the parameters outside the fit stay put.
//!
//! RL (`yawguard train`, the binary `yawguard-learn train`): [`rl`], the vector environment
//! over Vehicle7 (or the reference plant), PPO on candle, the three-stage curriculum and the
//! policy export read by `control::policy`.

#![warn(missing_docs)]

pub mod calibrate;
pub mod config;
pub mod data;
pub mod output;
pub mod rl;
pub mod rollout;
pub mod start;
