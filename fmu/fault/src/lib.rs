//! FMU `fault`: adapts [`control::fault::Fault`] to FMI 2.0 Co-Simulation. Inputs
//! brake_pressure_in_fl.._rr \[bar\] (a controller's proposal), outputs
//! brake_pressure_ai_fl.._rr \[bar\] (the proposal through the selected fault from
//! `fault_start` on), so it sits between a controller and the safety filter (or the plant)
//! without touching the controller. No logic beyond the fault itself.

use control::fault::Fault;
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{export_fmu, Context, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable};
use serde::{Deserialize, Serialize};

/// The FMU's model: the fault, its start time, the held inputs and the outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FaultFmu {
    fault: i32,
    start: f64,
    input: [f64; 4],
    output: [f64; 4],
}

const WHEELS: [(&str, &str); 4] = [
    ("fl", "front left"),
    ("fr", "front right"),
    ("rl", "rear left"),
    ("rr", "rear right"),
];

impl FaultFmu {
    fn update(&mut self, t: f64) -> Result<(), String> {
        let fault = Fault::from_code(self.fault)
            .ok_or_else(|| format!("parameter 'fault' = {}: must be 0 to 4", self.fault))?;
        self.output = if t >= self.start {
            fault.apply(self.input)
        } else {
            self.input
        };
        Ok(())
    }
}

impl FmuModel for FaultFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "fault",
            model_identifier: "fault",
            description: "Fault injection on a brake-pressure proposal: the four pressures pass \
                          through a selectable fault (0 none, 1 left and right swapped: the \
                          yaw moment inverted, 2 front and rear swapped, 3 all released, 4 \
                          diagonals swapped: inverted and on the other axle) from \
                          fault_start on. Makes a deliberately faulty AI out of a good controller.",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(9.0),
                tolerance: None,
                step_size: Some(0.001),
            }),
            type_definitions: vec![],
        }
    }

    fn variables() -> Vec<Variable<Self>> {
        let mut v = Vec::new();
        for (w, (suffix, which)) in WHEELS.iter().enumerate() {
            v.push(
                Variable::real(
                    &format!("brake_pressure_in_{suffix}"),
                    1 + w as u32,
                    move |m: &Self| m.input[w],
                )
                .set_real(move |m, x| m.input[w] = x)
                .input(0.0.into())
                .signal_range()
                .unit("bar")
                .describe(&format!("Proposed brake pressure, {which} wheel")),
            );
        }
        for (w, (suffix, which)) in WHEELS.iter().enumerate() {
            v.push(
                Variable::real(
                    &format!("brake_pressure_ai_{suffix}"),
                    10 + w as u32,
                    move |m: &Self| m.output[w],
                )
                .output()
                .unit("bar")
                .describe(&format!("Proposal through the fault, {which} wheel")),
            );
        }
        v.push(
            Variable::integer("fault", 20, |m: &Self| m.fault)
                .set_integer(|m, x| m.fault = x)
                .parameter(Start::Integer(Fault::SwapLeftRight.code()))
                .integer_range(0, 4)
                .describe("0 none, 1 left and right swapped (yaw moment inverted), 2 front and rear swapped, 3 all released, 4 diagonals swapped (yaw moment inverted and moved to the other axle)"),
        );
        v.push(Variable::real_parameter(
            "fault_start",
            21,
            |m: &Self| m.start,
            |m, x| m.start = x,
            0.0,
            "s",
            (-1e9, 1e9),
            "Time from which the fault acts (before it the proposal passes unchanged)",
        ));
        v
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(FaultFmu {
            fault: Fault::SwapLeftRight.code(),
            start: 0.0,
            input: [0.0; 4],
            output: [0.0; 4],
        })
    }

    fn initialize(&mut self, _log: &Log, start_time: f64) -> Result<(), String> {
        self.update(start_time)
    }

    fn do_step(&mut self, _log: &Log, t: f64, _h: f64) -> Result<StepOutcome, String> {
        self.update(t)?;
        Ok(StepOutcome::Done)
    }
}

export_fmu!(FaultFmu);
