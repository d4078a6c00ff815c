//! The fixed-step loop: Gauss-Seidel, and Jacobi serially or on a pool of threads.
//!
//! Jacobi on threads: the instances are split into groups; the calling thread steps the
//! first group, one scoped worker thread each of the others. Per tick the calling thread
//! advances the external inputs and sends the tick to every worker; each group sets its
//! inputs from the store (the values at t_n, shared read-only behind an `RwLock`), steps,
//! and reads its outputs into its instances' own scratch blocks (each instance behind its
//! own `Mutex`); when every group has answered (a channel), the calling thread copies the
//! scratch blocks into the store and samples. Nothing but ownership, locks and channels
//! crosses threads; the results are those of the serial Jacobi scheme to the bit.
//!
//! By default ([`Threads::Auto`]) the scheme steps serially and decides from measured
//! times whether threads pay; see [`Auto`].

use std::sync::mpsc;
use std::sync::{Mutex, PoisonError, RwLock};

use super::instance::Rt;
use super::plan::External;
use super::sample::Sampler;
use super::{time_of, RunError};
use crate::system::System;
use crate::util::{ticks, TickClock};

/// The loop's moving parts: the tick, the value store, the external inputs.
pub(super) struct State {
    /// The communication point reached.
    pub tick: u64,
    /// The outputs read (see [`super::plan::Layout`]).
    pub store: Vec<f64>,
    /// The external inputs.
    pub ext: External,
    /// Base steps taken on the thread pool.
    pub parallel_steps: u64,
    /// The time of the last row when it is off the grid (fmi2Discard, see [`discarded`]).
    pub final_time: Option<f64>,
}

/// fmi2Discard from `rt`'s step from `t` to `t_end`. As FMPy does, when the FMU says it
/// terminated and gives its last successful time, its outputs are read there and recorded
/// as the last row (the Reference-FMUs' Stair: counter 10 at 9 s).
fn discarded(rt: &mut Rt, t: f64, t_end: f64, st: &mut State, sampler: &mut Sampler) -> Stepped {
    let mut msg = rt.discard_message(t);
    if let Some(lst) = rt.discard_sample_time(t, t_end) {
        rt.read_outputs(&mut st.store)
            .map_err(|f| rt.make_error(f, t, t_end))?;
        sampler.sample_at(lst, &st.store)?;
        st.final_time = Some(lst);
        msg = format!(
            "{msg}; its outputs at its last successful time t = {lst} are the last row (as FMPy records them)"
        );
    }
    Ok(Some(msg))
}

/// How the Jacobi scheme may use threads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Threads {
    /// One thread.
    Serial,
    /// Always this many (at least 2, at most one per instance).
    Fixed(usize),
    /// Serial unless measured doStep times make up to this many threads pay.
    Auto(usize),
}

/// `Ok(Some(message))` when an instance returned fmi2Discard.
type Stepped = Result<Option<String>, RunError>;

/// The end of the step of `rt` that starts at `tick` (cut at the stop tick).
#[inline]
fn step_end(sys: &System, rt: &Rt, tick: u64) -> f64 {
    time_of(sys.start, sys.step, (tick + rt.every).min(sys.n_stop))
}

/// Gauss-Seidel until the stop tick: the instances step in `order`, each from the latest
/// values, so it sees what its predecessors produced for t_{n+1}.
pub(super) fn gauss_seidel(
    sys: &System,
    rts: &mut [Rt],
    st: &mut State,
    sampler: &mut Sampler,
) -> Stepped {
    while st.tick < sys.n_stop {
        let tick = st.tick;
        let t = time_of(sys.start, sys.step, tick);
        if !st.ext.is_empty() {
            st.ext.advance(t);
        }
        for &i in &sys.order {
            let rt = &mut rts[i];
            if !rt.steps_at(tick) {
                continue;
            }
            let t_end = step_end(sys, rt, tick);
            let stepped = rt
                .set_inputs(&st.store, &st.ext.values)
                .and_then(|()| rt.step(t, t_end - t))
                .and_then(|discard| {
                    if !discard {
                        rt.read_outputs(&mut st.store)?;
                    }
                    Ok(discard)
                });
            match stepped {
                Ok(true) => return discarded(rt, t, t_end, st, sampler),
                Ok(false) => {}
                Err(f) => return Err(rt.make_error(f, t, t_end)),
            }
        }
        st.tick += 1;
        sampler.sample(st.tick, &st.store)?;
    }
    Ok(None)
}

/// One Jacobi tick on the calling thread: every input from the values at t_n, then every
/// step, then every output.
fn jacobi_tick(sys: &System, rts: &mut [Rt], st: &mut State) -> Stepped {
    let tick = st.tick;
    let t = time_of(sys.start, sys.step, tick);
    if !st.ext.is_empty() {
        st.ext.advance(t);
    }
    for rt in rts.iter_mut().filter(|rt| rt.steps_at(tick)) {
        rt.set_inputs(&st.store, &st.ext.values)
            .map_err(|f| rt.make_error(f, t, step_end(sys, rt, tick)))?;
    }
    for rt in rts.iter_mut().filter(|rt| rt.steps_at(tick)) {
        let t_end = step_end(sys, rt, tick);
        match rt.step(t, t_end - t) {
            Ok(true) => return Ok(Some(rt.discard_message(t))),
            Ok(false) => {}
            Err(f) => return Err(rt.make_error(f, t, t_end)),
        }
    }
    for rt in rts.iter_mut().filter(|rt| rt.steps_at(tick)) {
        rt.read_outputs(&mut st.store)
            .map_err(|f| rt.make_error(f, t, step_end(sys, rt, tick)))?;
    }
    Ok(None)
}

/// Jacobi until the stop tick: all inputs are set from the values at t_n, then the
/// instances step (serially or on threads, as `threads` says), then all outputs are read.
pub(super) fn jacobi(
    sys: &System,
    rts: &mut Vec<Rt>,
    st: &mut State,
    sampler: &mut Sampler,
    threads: Threads,
    clock: &TickClock,
) -> Stepped {
    let mut auto = None;
    match threads {
        Threads::Serial => {}
        Threads::Fixed(n) => {
            let per = rts.len().div_ceil(n.max(1));
            let groups: Vec<Vec<usize>> = (0..rts.len())
                .collect::<Vec<_>>()
                .chunks(per.max(1))
                .map(<[usize]>::to_vec)
                .collect();
            // Without `Auto` the pool only ends with the run.
            if let Pool::Ended(r) = on_threads(sys, rts, st, sampler, &groups, None)? {
                return Ok(r);
            }
        }
        Threads::Auto(n) => auto = Some(Auto::new(n, clock)),
    }
    while st.tick < sys.n_stop {
        if let Some(a) = auto.as_mut().filter(|a| st.tick >= a.next_review) {
            if let Some(trial) = a.review_serial(st.tick, rts) {
                if let Pool::Ended(r) = on_threads(
                    sys,
                    rts,
                    st,
                    sampler,
                    &trial.groups,
                    Some((a, trial.serial, trial.most)),
                )? {
                    return Ok(r);
                }
                continue;
            }
        }
        if let Some(m) = jacobi_tick(sys, rts, st)? {
            return Ok(Some(m));
        }
        st.tick += 1;
        sampler.sample(st.tick, &st.store)?;
    }
    Ok(None)
}

/// Base ticks between reviews of the automatic choice.
const REVIEW_EVERY: u64 = 1024;
/// The first review, after this many serial ticks.
const FIRST_REVIEW: u64 = 64;
/// Threads are taken only when they are predicted to save this share of a serial tick
/// (the reviews on threads catch a wrong prediction).
const GAIN: f64 = 0.1;
/// Round trips of the pool timed when it starts (the median is its overhead).
const PROBES: usize = 15;
/// The pool's overhead assumed before it was ever measured (ns).
const OVERHEAD_GUESS_NS: f64 = 2000.0;

/// The automatic thread choice of the Jacobi scheme, decided from measured times (TSC
/// ticks of [`crate::util::ticks`]):
///
/// - serially, every [`REVIEW_EVERY`] ticks (first after [`FIRST_REVIEW`]), the doStep
///   time per base tick of each instance since the last review gives the serial tick S
///   (their sum) and, split into groups longest first onto the least loaded one, the
///   parallel tick M (the most loaded group). When `M + O < (1 - GAIN) S`, with O the
///   pool's overhead, the pool starts ([`OVERHEAD_GUESS_NS`] until it was measured);
/// - O is measured when the pool starts: the median of [`PROBES`] round trips of an
///   empty tick to every worker and back (waking a thread costs 5-50 us on a shared
///   machine, more than our own FMUs' whole step). If `M + O` still misses the gain, the
///   pool stops at once and O is kept, so that later reviews need that much more gain
///   before they try again;
/// - on threads, every review compares the measured parallel tick (from sending the tick
///   to the last answer) with S from the workers' doStep times: as soon as threads are
///   no faster, the scheme goes back to serial stepping and keeps the overhead it saw.
///
/// Switching at a communication point changes nothing in the results: both ways set the
/// same inputs from the same values.
pub(super) struct Auto<'c> {
    /// The run's clock (for the overhead guess in ticks).
    clock: &'c TickClock,
    max_threads: usize,
    next_review: u64,
    last_review: u64,
    /// The pool's overhead per tick (ticks), once measured.
    overhead: Option<f64>,
}

/// What a serial review found worth trying on threads.
struct Trial {
    groups: Vec<Vec<usize>>,
    /// Predicted serial tick S (ticks).
    serial: f64,
    /// Predicted busiest group M (ticks).
    most: f64,
}

/// The doStep ticks per base tick of each instance over the last `span` ticks (their
/// windows are reset).
fn window_costs<'a>(rts: impl Iterator<Item = &'a mut Rt>, span: u64) -> Vec<f64> {
    let span = span.max(1) as f64;
    rts.map(|rt| rt.take_window().0 as f64 / span).collect()
}

/// The busiest group's cost.
fn most_loaded(groups: &[Vec<usize>], costs: &[f64]) -> f64 {
    groups
        .iter()
        .map(|g| g.iter().map(|&i| costs[i]).sum::<f64>())
        .fold(0.0, f64::max)
}

impl<'c> Auto<'c> {
    fn new(max_threads: usize, clock: &'c TickClock) -> Auto<'c> {
        Auto {
            clock,
            max_threads,
            next_review: FIRST_REVIEW,
            last_review: 0,
            overhead: None,
        }
    }

    /// Closes the review window at `tick`: the costs since the last review.
    fn close_window<'a>(&mut self, tick: u64, rts: impl Iterator<Item = &'a mut Rt>) -> Vec<f64> {
        let costs = window_costs(rts, tick - self.last_review);
        self.last_review = tick;
        self.next_review = tick + REVIEW_EVERY;
        costs
    }

    /// A serial review at `tick`: the groups to try threads with, if they may pay.
    fn review_serial(&mut self, tick: u64, rts: &mut [Rt]) -> Option<Trial> {
        let costs = self.close_window(tick, rts.iter_mut());
        // The guess in ticks at the run's TSC rate so far.
        let overhead = *self
            .overhead
            .get_or_insert_with(|| OVERHEAD_GUESS_NS / self.clock.estimate().max(1e-6));
        decide(&costs, self.max_threads, overhead)
    }
}

/// The groups for instances of `costs` per tick on up to `max_threads` threads, if they
/// are predicted to save the share [`GAIN`] of the serial tick despite `overhead`.
fn decide(costs: &[f64], max_threads: usize, overhead: f64) -> Option<Trial> {
    let serial: f64 = costs.iter().sum();
    let groups = split(costs, max_threads.min(costs.len()));
    let most = most_loaded(&groups, costs);
    (groups.len() > 1 && most + overhead < (1.0 - GAIN) * serial).then_some(Trial {
        groups,
        serial,
        most,
    })
}

/// Splits instances with `costs` into at most `k` groups: longest first, each onto the
/// least loaded group (groups in order of their first instance; no empty group).
fn split(costs: &[f64], k: usize) -> Vec<Vec<usize>> {
    let k = k.max(1);
    let mut idx: Vec<usize> = (0..costs.len()).collect();
    idx.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let mut groups: Vec<(f64, Vec<usize>)> = vec![(0.0, Vec::new()); k];
    for i in idx {
        let g = (0..k)
            .min_by(|&a, &b| groups[a].0.total_cmp(&groups[b].0).then(a.cmp(&b)))
            .unwrap_or(0);
        groups[g].0 += costs[i];
        groups[g].1.push(i);
    }
    let mut out: Vec<Vec<usize>> = groups
        .into_iter()
        .map(|(_, mut g)| {
            g.sort_unstable();
            g
        })
        .filter(|g| !g.is_empty())
        .collect();
    out.sort_by_key(|g| g[0]);
    out
}

/// How a stretch on the pool ended.
enum Pool {
    /// The run ended (stop tick, discard).
    Ended(Option<String>),
    /// The probe found threads not worth it: back to serial at once.
    Rejected,
    /// A review found threads no faster: back to serial.
    Leave,
}

/// What a worker is asked to do.
#[derive(Clone, Copy)]
enum Job {
    /// Step the group at this tick.
    Tick(u64),
    /// Answer at once (measures the round trip).
    Probe,
}

/// Sets the inputs of a group's instances that step at `tick` from the store, steps them,
/// and reads their outputs into their scratch blocks. On a failure the error of the first
/// failing instance; else the first discard message, if any.
fn step_group(
    sys: &System,
    cells: &[Mutex<Rt>],
    group: &[usize],
    tick: u64,
    store: &RwLock<Vec<f64>>,
    ext: &RwLock<External>,
) -> Stepped {
    let t = time_of(sys.start, sys.step, tick);
    {
        let store = store.read().unwrap_or_else(PoisonError::into_inner);
        let ext = ext.read().unwrap_or_else(PoisonError::into_inner);
        for &i in group {
            let mut rt = cells[i].lock().unwrap_or_else(PoisonError::into_inner);
            if rt.steps_at(tick) {
                let t_end = step_end(sys, &rt, tick);
                rt.set_inputs(&store, &ext.values)
                    .map_err(|f| rt.make_error(f, t, t_end))?;
            }
        }
    }
    let mut discard = None;
    for &i in group {
        let mut rt = cells[i].lock().unwrap_or_else(PoisonError::into_inner);
        if !rt.steps_at(tick) {
            continue;
        }
        let t_end = step_end(sys, &rt, tick);
        match rt.step(t, t_end - t) {
            Ok(true) => {
                if discard.is_none() {
                    discard = Some(rt.discard_message(t));
                }
            }
            Ok(false) => rt
                .read_outputs_to_scratch()
                .map_err(|f| rt.make_error(f, t, t_end))?,
            Err(f) => return Err(rt.make_error(f, t, t_end)),
        }
    }
    Ok(discard)
}

/// Runs Jacobi ticks with `groups` on threads until the run ends, or (with `auto`: the
/// choice, the predicted serial tick and busiest group) until the probe or a review sends
/// the scheme back to serial stepping.
fn on_threads(
    sys: &System,
    rts: &mut Vec<Rt>,
    st: &mut State,
    sampler: &mut Sampler,
    groups: &[Vec<usize>],
    mut auto: Option<(&mut Auto<'_>, f64, f64)>,
) -> Result<Pool, RunError> {
    let cells: Vec<Mutex<Rt>> = std::mem::take(rts).into_iter().map(Mutex::new).collect();
    let store = RwLock::new(std::mem::take(&mut st.store));
    let ext = RwLock::new(std::mem::replace(&mut st.ext, External::empty()));
    let result = std::thread::scope(|scope| {
        // Bounded channels: one job per worker and tick, no allocation per message.
        let (reply_tx, reply_rx) = mpsc::sync_channel::<(usize, Stepped)>(groups.len());
        let mut jobs = Vec::new();
        for (g, group) in groups.iter().enumerate().skip(1) {
            let (tx, rx) = mpsc::sync_channel::<Job>(1);
            jobs.push(tx);
            let reply_tx = reply_tx.clone();
            let (cells, store, ext) = (&cells, &store, &ext);
            scope.spawn(move || {
                while let Ok(job) = rx.recv() {
                    let r = match job {
                        Job::Tick(tick) => step_group(sys, cells, group, tick, store, ext),
                        Job::Probe => Ok(None),
                    };
                    if reply_tx.send((g, r)).is_err() {
                        break;
                    }
                }
            });
        }
        // Only the workers answer: if they all end, `recv` fails instead of waiting (a
        // worker ends early only by a panic, which the scope passes on).
        drop(reply_tx);
        let mut answers: Vec<Option<Stepped>> = (0..groups.len()).map(|_| None).collect();
        // Sends `job` to every worker, runs `mine` for group 0, collects the answers: the
        // first failure in group order, else the first discard, else nothing.
        let mut round = |job: Job, mine: &dyn Fn() -> Stepped| -> Stepped {
            for tx in &jobs {
                // Fails only if the worker is gone (see above).
                let _ = tx.send(job);
            }
            answers[0] = Some(mine());
            for _ in 1..groups.len() {
                match reply_rx.recv() {
                    Ok((g, r)) => answers[g] = Some(r),
                    Err(_) => break,
                }
            }
            let mut discard = None;
            let mut failure = None;
            for a in answers.iter_mut().filter_map(Option::take) {
                match a {
                    Err(e) => {
                        failure.get_or_insert(e);
                    }
                    Ok(Some(m)) => {
                        discard.get_or_insert(m);
                    }
                    Ok(None) => {}
                }
            }
            match failure {
                Some(e) => Err(e),
                None => Ok(discard),
            }
        };

        if let Some((a, serial, most)) = auto.as_mut() {
            let mut trips: Vec<u64> = (0..PROBES)
                .map(|_| {
                    let k0 = ticks();
                    let _ = round(Job::Probe, &|| Ok(None));
                    ticks().wrapping_sub(k0)
                })
                .collect();
            trips.sort_unstable();
            let overhead = trips[PROBES / 2] as f64;
            a.overhead = Some(overhead);
            if *most + overhead >= (1.0 - GAIN) * *serial {
                return Ok(Pool::Rejected);
            }
        }

        let mut phase: u64 = 0;
        let mut phase_ticks: u64 = 0;
        while st.tick < sys.n_stop {
            let tick = st.tick;
            ext.write()
                .unwrap_or_else(PoisonError::into_inner)
                .advance(time_of(sys.start, sys.step, tick));
            let k0 = ticks();
            let stepped = round(Job::Tick(tick), &|| {
                step_group(sys, &cells, &groups[0], tick, &store, &ext)
            });
            phase += ticks().wrapping_sub(k0);
            phase_ticks += 1;
            if let Some(m) = stepped? {
                return Ok(Pool::Ended(Some(m)));
            }
            let mut s = store.write().unwrap_or_else(PoisonError::into_inner);
            for c in &cells {
                let rt = c.lock().unwrap_or_else(PoisonError::into_inner);
                if rt.steps_at(tick) {
                    s[rt.block.clone()].copy_from_slice(&rt.scratch);
                }
            }
            st.tick += 1;
            st.parallel_steps += 1;
            sampler.sample(st.tick, &s)?;
            drop(s);
            if let Some((a, _, _)) = auto.as_mut() {
                if st.tick >= a.next_review && st.tick < sys.n_stop {
                    let mut locked: Vec<_> = cells
                        .iter()
                        .map(|c| c.lock().unwrap_or_else(PoisonError::into_inner))
                        .collect();
                    let costs = a.close_window(st.tick, locked.iter_mut().map(|g| &mut **g));
                    drop(locked);
                    let serial: f64 = costs.iter().sum();
                    let parallel = phase as f64 / phase_ticks.max(1) as f64;
                    (phase, phase_ticks) = (0, 0);
                    if parallel >= serial {
                        a.overhead = Some((parallel - most_loaded(groups, &costs)).max(0.0));
                        return Ok(Pool::Leave);
                    }
                }
            }
        }
        Ok(Pool::Ended(None))
    });
    *rts = cells
        .into_iter()
        .map(|c| c.into_inner().unwrap_or_else(PoisonError::into_inner))
        .collect();
    st.store = store.into_inner().unwrap_or_else(PoisonError::into_inner);
    st.ext = ext.into_inner().unwrap_or_else(PoisonError::into_inner);
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_only_when_the_busiest_group_and_the_overhead_beat_serial() {
        // Two plants of 100 us with a 70 us round trip: 170 < 0.9 * 200.
        let t = decide(&[100.0, 100.0], 2, 70.0).expect("threads pay");
        assert_eq!(t.groups, [vec![0], vec![1]]);
        assert_eq!((t.serial, t.most), (200.0, 100.0));
        // The same with a 90 us round trip: 190 > 180.
        assert!(decide(&[100.0, 100.0], 2, 90.0).is_none());
        // Our own FMUs: one plant of 1.2 us and two small ones, a 2 us round trip.
        assert!(decide(&[1.2, 0.06, 0.04], 2, 2.0).is_none());
        // One slow instance among fast ones gains nothing from threads.
        assert!(decide(&[300.0, 1.0, 1.0], 2, 0.0).is_none());
        // One thread: never.
        assert!(decide(&[100.0, 100.0], 1, 0.0).is_none());
    }

    #[test]
    fn split_puts_the_longest_first_onto_the_least_loaded_group() {
        assert_eq!(
            split(&[1.0, 100.0, 1.0, 100.0], 2),
            [vec![0, 1], vec![2, 3]]
        );
        assert_eq!(split(&[5.0, 1.0, 1.0, 1.0], 2), [vec![0], vec![1, 2, 3]]);
        assert_eq!(split(&[1.0, 1.0], 4), [vec![0], vec![1]]);
        assert_eq!(split(&[3.0, 2.0, 2.0], 1), [vec![0, 1, 2]]);
    }
}
