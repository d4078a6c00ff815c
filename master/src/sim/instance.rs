//! One instantiated FMU in the stepping loop: its value-reference buffers resolved once,
//! where each input comes from, where its outputs go, its doStep timing.

use std::ffi::c_int;
use std::ops::Range;

use super::RunError;
use crate::fmi2::{self, Instance};
use crate::util::{ticks, Histogram};

/// Where an input's value comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Src {
    /// A slot of the value store (another instance's output), as `gain * v + offset`.
    Slot { slot: usize, gain: f64, offset: f64 },
    /// An external input value (CSV column), by index.
    Ext {
        index: usize,
        gain: f64,
        offset: f64,
    },
}

impl Src {
    /// The value for the next step.
    #[inline]
    fn value(self, store: &[f64], ext: &[f64]) -> f64 {
        match self {
            Src::Slot { slot, gain, offset } => gain * store[slot] + offset,
            Src::Ext {
                index,
                gain,
                offset,
            } => gain * ext[index] + offset,
        }
    }
}

/// The inputs of one type: value references, the values handed over, their sources.
#[derive(Default)]
pub(super) struct Port<T> {
    pub vr: Vec<u32>,
    pub val: Vec<T>,
    pub src: Vec<Src>,
}

impl<T: Copy + Default> Port<T> {
    /// Adds an input.
    pub fn push(&mut self, vr: u32, src: Src) {
        self.vr.push(vr);
        self.val.push(T::default());
        self.src.push(src);
    }
}

/// Why a call on an instance failed, before it becomes a [`RunError`].
pub(super) enum Fail {
    /// An FMI call returned an error status.
    Status { call: &'static str, status: c_int },
    /// An output is NaN or infinite.
    NotFinite { variable: String, value: f64 },
}

fn status(call: &'static str, st: c_int) -> Result<(), Fail> {
    if st > fmi2::WARNING {
        Err(Fail::Status { call, status: st })
    } else {
        Ok(())
    }
}

/// One instance with its resolved buffers.
///
/// Its outputs occupy one block of the value store (`block`): the Real ones first (read
/// by one `fmi2GetReal` straight into it), then the Integer and Boolean ones as f64.
pub(super) struct Rt {
    pub inst: Instance,
    pub name: String,
    pub every: u64,
    pub in_real: Port<f64>,
    pub in_int: Port<i32>,
    pub in_bool: Port<i32>,
    pub out_real_vr: Vec<u32>,
    pub out_real_names: Vec<String>,
    /// (index among the Real outputs read, map): outputs converted into the system's units.
    pub out_real_conv: Vec<(usize, crate::units::Affine)>,
    pub out_int_vr: Vec<u32>,
    pub out_int_val: Vec<i32>,
    pub out_bool_vr: Vec<u32>,
    pub out_bool_val: Vec<i32>,
    /// This instance's range of the value store.
    pub block: Range<usize>,
    /// The block as read on a worker thread, copied into the store after the step.
    pub scratch: Vec<f64>,
    /// doStep durations (ticks of [`crate::util::ticks`]).
    pub hist: Histogram,
    /// doStep ticks and calls since the last [`Rt::take_window`].
    window: (u64, u64),
    /// A call failed: no more calls except as FMI allows after an error.
    pub failed: bool,
    /// fmi2ExitInitializationMode succeeded: the FMI 2.0 state machine allows
    /// fmi2Terminate only from here on (before, an instance is only freed).
    pub initialized: bool,
}

impl Rt {
    /// A runtime for `inst` whose outputs live in `block` of the store.
    pub fn new(inst: Instance, name: String, every: u64, block: Range<usize>) -> Rt {
        let len = block.len();
        Rt {
            inst,
            name,
            every,
            in_real: Port::default(),
            in_int: Port::default(),
            in_bool: Port::default(),
            out_real_vr: Vec::new(),
            out_real_names: Vec::new(),
            out_real_conv: Vec::new(),
            out_int_vr: Vec::new(),
            out_int_val: Vec::new(),
            out_bool_vr: Vec::new(),
            out_bool_val: Vec::new(),
            block,
            scratch: vec![0.0; len],
            hist: Histogram::new(),
            window: (0, 0),
            failed: false,
            initialized: false,
        }
    }

    /// Whether this instance steps at `tick`.
    #[inline]
    pub fn steps_at(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.every)
    }

    /// Sets the inputs from the store (connections) and the external values.
    #[inline]
    pub fn set_inputs(&mut self, store: &[f64], ext: &[f64]) -> Result<(), Fail> {
        if !self.in_real.vr.is_empty() {
            for (v, &s) in self.in_real.val.iter_mut().zip(&self.in_real.src) {
                *v = s.value(store, ext);
            }
            status(
                "fmi2SetReal",
                self.inst.set_real(&self.in_real.vr, &self.in_real.val),
            )?;
        }
        if !self.in_int.vr.is_empty() {
            for (v, &s) in self.in_int.val.iter_mut().zip(&self.in_int.src) {
                *v = s.value(store, ext).round() as i32;
            }
            status(
                "fmi2SetInteger",
                self.inst.set_integer(&self.in_int.vr, &self.in_int.val),
            )?;
        }
        if !self.in_bool.vr.is_empty() {
            for (v, &s) in self.in_bool.val.iter_mut().zip(&self.in_bool.src) {
                *v = i32::from(s.value(store, ext) != 0.0);
            }
            status(
                "fmi2SetBoolean",
                self.inst.set_boolean(&self.in_bool.vr, &self.in_bool.val),
            )?;
        }
        Ok(())
    }

    /// Reads the outputs into `block` (this instance's block of the store, or its
    /// scratch copy); a Real output that is not finite is a failure.
    #[inline]
    pub fn read_outputs_into(&mut self, block: &mut [f64]) -> Result<(), Fail> {
        let nr = self.out_real_vr.len();
        let ni = self.out_int_vr.len();
        let (reals, rest) = block.split_at_mut(nr);
        if nr > 0 {
            status("fmi2GetReal", self.inst.get_real(&self.out_real_vr, reals))?;
            for &(k, a) in &self.out_real_conv {
                reals[k] = a.apply(reals[k]);
            }
            if let Some(k) = reals.iter().position(|v| !v.is_finite()) {
                return Err(Fail::NotFinite {
                    variable: self.out_real_names[k].clone(),
                    value: reals[k],
                });
            }
        }
        let (ints, bools) = rest.split_at_mut(ni);
        if ni > 0 {
            status(
                "fmi2GetInteger",
                self.inst
                    .get_integer(&self.out_int_vr, &mut self.out_int_val),
            )?;
            for (d, &v) in ints.iter_mut().zip(&self.out_int_val) {
                *d = f64::from(v);
            }
        }
        if !self.out_bool_vr.is_empty() {
            status(
                "fmi2GetBoolean",
                self.inst
                    .get_boolean(&self.out_bool_vr, &mut self.out_bool_val),
            )?;
            for (d, &v) in bools.iter_mut().zip(&self.out_bool_val) {
                *d = f64::from(u8::from(v != 0));
            }
        }
        Ok(())
    }

    /// Reads the outputs into this instance's block of `store`.
    #[inline]
    pub fn read_outputs(&mut self, store: &mut [f64]) -> Result<(), Fail> {
        let range = self.block.clone();
        self.read_outputs_into(&mut store[range])
    }

    /// Reads the outputs into the scratch block (on a worker thread).
    #[inline]
    pub fn read_outputs_to_scratch(&mut self) -> Result<(), Fail> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let r = self.read_outputs_into(&mut scratch);
        self.scratch = scratch;
        r
    }

    /// `fmi2DoStep(t, h)`, timed; the raw status.
    #[inline]
    pub fn timed_step(&mut self, t: f64, h: f64) -> c_int {
        let k0 = ticks();
        let st = self.inst.do_step(t, h);
        let dt = ticks().wrapping_sub(k0);
        self.hist.record(dt);
        self.window.0 += dt;
        self.window.1 += 1;
        st
    }

    /// The doStep ticks and calls since the last call (for the Jacobi thread decision).
    pub fn take_window(&mut self) -> (u64, u64) {
        std::mem::take(&mut self.window)
    }

    /// Steps from `t` to `t + h`: OK or Warning -> `Ok(false)`, Discard -> `Ok(true)`.
    #[inline]
    pub fn step(&mut self, t: f64, h: f64) -> Result<bool, Fail> {
        let st = self.timed_step(t, h);
        if st == fmi2::DISCARD {
            return Ok(true);
        }
        status("fmi2DoStep", st)?;
        Ok(false)
    }

    /// Turns a failure at `time` (in the step to `time_end`) into the run's error, and
    /// marks the instance failed (fatal: no further call at all).
    pub fn make_error(&mut self, f: Fail, time: f64, time_end: f64) -> RunError {
        self.failed = true;
        if matches!(f, Fail::Status { status, .. } if status == fmi2::FATAL) {
            self.inst.mark_fatal();
        }
        match f {
            Fail::Status { call, status } => RunError::Fmi {
                instance: self.name.clone(),
                call: call.to_string(),
                status,
                time,
                messages: self.inst.recent_messages(),
            },
            Fail::NotFinite { variable, value } => RunError::NotFinite {
                instance: self.name.clone(),
                variable,
                value,
                time,
                time_end,
            },
        }
    }

    /// Checks the status of a set-up call (`call` names it, with the variable where one is
    /// concerned); an invalid status counts as an error.
    pub fn check(&mut self, st: c_int, call: &str, time: f64) -> Result<(), RunError> {
        if (0..=fmi2::WARNING).contains(&st) {
            Ok(())
        } else {
            self.failed = true;
            if st == fmi2::FATAL {
                self.inst.mark_fatal();
            }
            Err(RunError::Fmi {
                instance: self.name.clone(),
                call: call.to_string(),
                status: st,
                time,
                messages: self.inst.recent_messages(),
            })
        }
    }

    /// What the run says when this instance returned fmi2Discard at `t`.
    /// After fmi2Discard from the step that started at `t`: the time FMPy records the
    /// outputs at (`fmi2LastSuccessfulTime`, when the FMU says it terminated and the time
    /// lies after `t` within the step), else `None`. (At `t` itself FMPy records the row of
    /// `t` a second time; the master keeps it once.)
    pub fn discard_sample_time(&mut self, t: f64, t_end: f64) -> Option<f64> {
        if self.inst.terminated() != Some(true) {
            return None;
        }
        self.inst
            .last_successful_time()
            .filter(|&lst| lst > t && lst <= t_end + 1e-9 * t_end.abs().max(1.0))
    }

    pub fn discard_message(&mut self, t: f64) -> String {
        let terminated = match self.inst.terminated() {
            Some(true) => " and asks to terminate",
            _ => "",
        };
        format!(
            "instance '{}' returned fmi2Discard from fmi2DoStep at t = {t}{terminated}; the run stopped there cleanly and the results up to t = {t} are kept",
            self.name
        )
    }
}
