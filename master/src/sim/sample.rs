//! What happens at each communication point after the step: the metrics take their
//! samples and, every `record_every` ticks, the recorders a row (formatted and written on
//! the recording thread, [`RecordThread`]).

use super::{time_of, RunError, RunOptions};
use crate::fmu::VarType;
use crate::metrics::Accumulator;
use crate::record::{
    ChannelGroup, CsvRecorder, Kind, McapRecorder, RecordError, RecordThread, Recorders,
};
use crate::system::{Metric, System};

use super::plan::Layout;

/// The metrics' accumulators and the recorders, with their store slots.
pub(super) struct Sampler<'a> {
    sys: &'a System,
    record_slots: Vec<usize>,
    row: Vec<f64>,
    /// The recorders' thread (None when neither CSV nor MCAP is written).
    recorders: Option<RecordThread>,
    accs: Vec<Accumulator>,
    /// Per metric: the slots of its signals and of its reference.
    metric_slots: Vec<(Vec<usize>, Option<usize>)>,
    channels: Vec<f64>,
    /// Rows written.
    pub rows: u64,
}

impl<'a> Sampler<'a> {
    /// Creates result.csv and result.mcap as the system asks (in `opts.out_dir`; bare
    /// variable names in the CSV header for `simulate`) and the metrics' accumulators.
    pub fn create(sys: &'a System, opts: &RunOptions, layout: &Layout) -> Result<Self, RunError> {
        let out = &opts.out_dir;
        let record_slots: Vec<usize> = sys.record.iter().map(|r| layout.slot[r]).collect();
        let names: Vec<String> = if opts.bare_names {
            sys.record
                .iter()
                .map(|&r| sys.var(r).name.clone())
                .collect()
        } else {
            sys.record_names.clone()
        };
        let csv = if sys.csv {
            Some(
                CsvRecorder::create(&out.join("result.csv"), &names)?
                    .with_bool_words(opts.bare_names),
            )
        } else {
            None
        };
        let kinds: Vec<Kind> = sys
            .record
            .iter()
            .map(|&r| match sys.var(r).ty {
                VarType::Integer | VarType::Enumeration => Kind::Integer,
                VarType::Boolean => Kind::Boolean,
                _ => Kind::Real,
            })
            .collect();
        let mcap = if sys.mcap {
            Some(McapRecorder::create(
                &out.join("result.mcap"),
                &channel_groups(sys),
            )?)
        } else {
            None
        };
        Ok(Sampler {
            sys,
            row: vec![0.0; record_slots.len()],
            recorders: if csv.is_some() || mcap.is_some() {
                let n = record_slots.len();
                Some(RecordThread::spawn(
                    Recorders::new(csv, mcap, n).with_kinds(kinds),
                    n,
                )?)
            } else {
                None
            },
            record_slots,
            accs: sys
                .metrics
                .iter()
                .map(|m| Accumulator::with_options(m.kind, m.options.clone()))
                .collect(),
            metric_slots: sys
                .metrics
                .iter()
                .map(|m| {
                    (
                        m.signals.iter().map(|r| layout.slot[r]).collect(),
                        m.reference.map(|r| layout.slot[&r]),
                    )
                })
                .collect(),
            channels: Vec::with_capacity(8),
            rows: 0,
        })
    }

    /// Samples communication point `tick` from the store.
    #[inline]
    pub fn sample(&mut self, tick: u64, store: &[f64]) -> Result<(), RunError> {
        let sys = self.sys;
        let t = time_of(sys.start, sys.step, tick);
        let row = tick.is_multiple_of(sys.record_every) || tick == sys.n_stop;
        self.sample_time(t, store, row)
    }

    /// Samples time `t` (off the grid: the last successful time of a step that ended with
    /// fmi2Discard) and records it as a row.
    pub fn sample_at(&mut self, t: f64, store: &[f64]) -> Result<(), RunError> {
        self.sample_time(t, store, true)
    }

    #[inline]
    fn sample_time(&mut self, t: f64, store: &[f64], row: bool) -> Result<(), RunError> {
        let sys = self.sys;
        for (k, m) in sys.metrics.iter().enumerate() {
            if t >= m.from && t <= m.to {
                let (s, r) = &self.metric_slots[k];
                let rv = r.map_or(0.0, |r| store[r] * m.scale);
                if let [s] = s[..] {
                    self.accs[k].add_channels(t, &[store[s] * m.scale], rv);
                } else {
                    self.channels.clear();
                    self.channels.extend(s.iter().map(|&s| store[s] * m.scale));
                    self.accs[k].add_channels(t, &self.channels, rv);
                }
            }
        }
        if row {
            for (v, &s) in self.row.iter_mut().zip(&self.record_slots) {
                *v = store[s];
            }
            if let Some(r) = self.recorders.as_mut() {
                r.row(t, &self.row)?;
            }
            self.rows += 1;
        }
        Ok(())
    }

    /// Flushes and closes the recorders (so that a partial result stays readable); the
    /// first failure, if any.
    pub fn close(&mut self) -> Result<(), RecordError> {
        self.recorders.take().map_or(Ok(()), RecordThread::finish)
    }

    /// The metrics' keys and values for summary.json.
    pub fn metric_values(&self) -> Vec<(String, serde_json::Value)> {
        self.sys
            .metrics
            .iter()
            .zip(&self.accs)
            .flat_map(|(m, a): (&Metric, _)| a.values(&m.name))
            .collect()
    }
}

/// The MCAP channels: per instance its name, model name and recorded variables (name,
/// unit, index into the row of recorded values).
fn channel_groups(sys: &System) -> Vec<ChannelGroup> {
    sys.instances
        .iter()
        .enumerate()
        .map(|(i, def)| {
            let vars: Vec<_> = sys
                .record
                .iter()
                .enumerate()
                .filter(|(_, r)| r.inst == i)
                .map(|(k, &r)| (sys.var(r).name.clone(), sys.var(r).unit.clone(), k))
                .collect();
            (def.name.clone(), def.fmu.model.model_name.clone(), vars)
        })
        .collect()
}
