//! What the loop needs, resolved before the first step: which outputs each instance reads,
//! where they live in the value store, the external inputs, the instances with their
//! buffers.

use std::collections::HashMap;

use super::instance::{Rt, Src};
use super::RunError;
use crate::fmu::VarType;
use crate::input::Source;
use crate::system::{System, VarRef};
use crate::units::Affine;

/// The value store's layout: per instance one contiguous block of the variables it reads
/// after a step (Real first, then Integer/Enumeration, then Boolean, each as f64), and
/// the slot of every such variable.
#[derive(Debug)]
pub(super) struct Layout {
    /// Per instance: the variable indices it reads, in block order.
    pub reads: Vec<Vec<usize>>,
    /// Per instance: its block of the store.
    pub blocks: Vec<std::ops::Range<usize>>,
    /// The slot of each variable read.
    pub slot: HashMap<VarRef, usize>,
    /// Length of the store.
    pub len: usize,
}

impl Layout {
    /// The variables that connections, the recorder and the metrics need, laid out.
    pub fn new(sys: &System) -> Layout {
        let n = sys.instances.len();
        let mut needed: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut need = |r: VarRef| {
            if !needed[r.inst].contains(&r.var) {
                needed[r.inst].push(r.var);
            }
        };
        for c in &sys.connections {
            need(c.from);
        }
        for &r in &sys.record {
            need(r);
        }
        for m in &sys.metrics {
            for &r in &m.signals {
                need(r);
            }
            if let Some(r) = m.reference {
                need(r);
            }
        }
        let rank = |ty: VarType| match ty {
            VarType::Real => 0,
            VarType::Integer | VarType::Enumeration => 1,
            VarType::Boolean => 2,
            VarType::String => 3,
        };
        let mut reads = Vec::with_capacity(n);
        let mut blocks = Vec::with_capacity(n);
        let mut slot = HashMap::new();
        let mut next = 0;
        for (i, vars) in needed.into_iter().enumerate() {
            let ty = |v: usize| sys.instances[i].fmu.model.variables[v].ty;
            let mut vars: Vec<usize> = vars
                .into_iter()
                .filter(|&v| ty(v) != VarType::String)
                .collect();
            // Stable: within a type, the order in which they were first needed.
            vars.sort_by_key(|&v| rank(ty(v)));
            let start = next;
            for &v in &vars {
                slot.insert(VarRef { inst: i, var: v }, next);
                next += 1;
            }
            blocks.push(start..next);
            reads.push(vars);
        }
        Layout {
            reads,
            blocks,
            slot,
            len: next,
        }
    }
}

/// The external inputs: the CSV sources and their current values, flattened.
pub(super) struct External {
    /// The sources (their own copies: the run advances them).
    sources: Vec<Source>,
    /// Offset of each source's values in `values`.
    offsets: Vec<usize>,
    /// Every source's values at the last [`External::advance`].
    pub values: Vec<f64>,
}

impl External {
    /// Copies the system's sources.
    pub fn new(sys: &System) -> External {
        let mut offsets = Vec::new();
        let mut n = 0;
        for inp in &sys.inputs {
            offsets.push(n);
            n += inp.source.values.len();
        }
        External {
            sources: sys
                .inputs
                .iter()
                .map(|i| Source {
                    table: i.source.table.clone(),
                    modes: i.source.modes.clone(),
                    values: i.source.values.clone(),
                })
                .collect(),
            offsets,
            values: vec![0.0; n],
        }
    }

    /// No inputs (a placeholder while the real ones are lent to the thread pool).
    pub fn empty() -> External {
        External {
            sources: Vec::new(),
            offsets: Vec::new(),
            values: Vec::new(),
        }
    }

    /// The index in `values` of column `col` of input `k`.
    pub fn index(&self, k: usize, col: usize) -> usize {
        self.offsets[k] + col
    }

    /// Whether there are any.
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// Evaluates every source at `t`.
    #[inline]
    pub fn advance(&mut self, t: f64) {
        for (s, &off) in self.sources.iter_mut().zip(&self.offsets) {
            s.advance(t);
            self.values[off..off + s.values.len()].copy_from_slice(&s.values);
        }
    }
}

/// Loads every binary, calls fmi2Instantiate (only after all checks passed), and resolves
/// each instance's output reads and input sources.
pub(super) fn instantiate(
    sys: &System,
    layout: &Layout,
    ext: &External,
) -> Result<Vec<Rt>, RunError> {
    let mut rts: Vec<Rt> = Vec::with_capacity(sys.instances.len());
    for (i, def) in sys.instances.iter().enumerate() {
        let inst = def.fmu.instantiate(&def.name, def.logging)?;
        let mut rt = Rt::new(inst, def.name.clone(), def.every, layout.blocks[i].clone());
        for &v in &layout.reads[i] {
            let var = &def.fmu.model.variables[v];
            match var.ty {
                VarType::Real => {
                    if let Some(a) = var.conv {
                        rt.out_real_conv.push((rt.out_real_vr.len(), a));
                    }
                    rt.out_real_vr.push(var.vr);
                    rt.out_real_names.push(var.name.clone());
                }
                VarType::Integer | VarType::Enumeration => {
                    rt.out_int_vr.push(var.vr);
                    rt.out_int_val.push(0);
                }
                VarType::Boolean => {
                    rt.out_bool_vr.push(var.vr);
                    rt.out_bool_val.push(0);
                }
                VarType::String => {}
            }
        }
        rts.push(rt);
    }
    let add_input = |rts: &mut Vec<Rt>, to: VarRef, src: Src| {
        let var = sys.var(to);
        // An input the system sees in other units than the FMU: give the FMU its own.
        let src = match (var.conv.map(|a| a.inverse()), src) {
            (None, s) => s,
            (Some(inv), Src::Slot { slot, gain, offset }) => {
                let a = inv.after(Affine { gain, offset });
                Src::Slot {
                    slot,
                    gain: a.gain,
                    offset: a.offset,
                }
            }
            (
                Some(inv),
                Src::Ext {
                    index,
                    gain,
                    offset,
                },
            ) => {
                let a = inv.after(Affine { gain, offset });
                Src::Ext {
                    index,
                    gain: a.gain,
                    offset: a.offset,
                }
            }
        };
        let rt = &mut rts[to.inst];
        match var.ty {
            VarType::Real => rt.in_real.push(var.vr, src),
            VarType::Integer | VarType::Enumeration => rt.in_int.push(var.vr, src),
            VarType::Boolean => rt.in_bool.push(var.vr, src),
            VarType::String => {}
        }
    };
    for c in &sys.connections {
        let src = Src::Slot {
            slot: layout.slot[&c.from],
            gain: c.gain,
            offset: c.offset,
        };
        add_input(&mut rts, c.to, src);
    }
    for (k, inp) in sys.inputs.iter().enumerate() {
        for &(col, to) in &inp.targets {
            let src = Src::Ext {
                index: ext.index(k, col),
                gain: 1.0,
                offset: 0.0,
            };
            add_input(&mut rts, to, src);
        }
    }
    Ok(rts)
}
