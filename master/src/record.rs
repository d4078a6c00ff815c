//! Recorders: CSV in the cross-check format (header row, `time` first) and
//! MCAP with one channel per instance (JSON schema + JSON messages, which
//! Foxglove plots and the `mcap` Python reader reads).
//!
//! Both buffer in memory and write in large blocks. A row's numbers are formatted once
//! ([`Cells`]: the shortest text that reads back to the same f64, kept per channel and
//! reused while a channel's bits stay the same) and copied into the CSV line and the
//! JSON messages; [`Recorders`] writes both from one formatting.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;

use thiserror::Error;

/// A recorder failure.
#[derive(Debug, Error)]
pub enum RecordError {
    /// I/O on the output file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: MCAP: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What the writer said.
        message: String,
    },
    /// The recording thread ended without an answer.
    #[error("the recording thread stopped: {message}")]
    Thread {
        /// What is known.
        message: String,
    },
}

const FLUSH_AT: usize = 1 << 20;

/// Longest text of an f64 (`-1.2345678901234567e-308` has 24 bytes), rounded up so that
/// a cell is copied as one fixed-size block.
const CELL: usize = 32;

/// One row of numbers as text: the time and every channel, formatted once for all
/// recorders. A channel whose bits did not change since the last row keeps its text.
pub struct Cells {
    time: [u8; CELL],
    time_len: usize,
    text: Vec<[u8; CELL]>,
    len: Vec<u8>,
    bits: Vec<u64>,
    /// No row yet: every channel must be formatted.
    fresh: bool,
    /// Per channel, what it holds (empty: every channel Real).
    kinds: Vec<Kind>,
}

/// What a recorded channel holds, for its text: Integer and Boolean values are written as
/// integers (`97`, not `97.0`), as FMPy writes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// fmi2Real.
    Real,
    /// fmi2Integer or Enumeration.
    Integer,
    /// fmi2Boolean (0 or 1).
    Boolean,
}

/// Formats an integral value (an Integer or Boolean channel) into `cell`.
#[inline]
fn format_integer_cell(cell: &mut [u8; CELL], v: f64) -> usize {
    if !v.is_finite() {
        return format_cell(cell, v);
    }
    let text = (v as i64).to_string();
    copy_short(cell, text.as_bytes());
    text.len()
}

/// Formats `v` into `cell` (shortest round trip; `nan`, `inf`, `-inf` when not finite);
/// returns its length.
#[inline]
fn format_cell(cell: &mut [u8; CELL], v: f64) -> usize {
    let mut b = zmij::Buffer::new();
    let text: &[u8] = if v.is_finite() {
        b.format_finite(v).as_bytes()
    } else if v.is_nan() {
        b"nan"
    } else if v > 0.0 {
        b"inf"
    } else {
        b"-inf"
    };
    copy_short(cell, text);
    text.len()
}

/// Copies `src` (at most [`CELL`] bytes) to the start of `dst` by two overlapping copies
/// of a fixed size (which compile to a few moves instead of a call to memcpy).
#[inline(always)]
fn copy_short(dst: &mut [u8; CELL], src: &[u8]) {
    let n = src.len().min(CELL);
    if n >= 16 {
        dst[..16].copy_from_slice(&src[..16]);
        dst[n - 16..n].copy_from_slice(&src[n - 16..n]);
    } else if n >= 8 {
        dst[..8].copy_from_slice(&src[..8]);
        dst[n - 8..n].copy_from_slice(&src[n - 8..n]);
    } else if n >= 4 {
        dst[..4].copy_from_slice(&src[..4]);
        dst[n - 4..n].copy_from_slice(&src[n - 4..n]);
    } else if n >= 2 {
        dst[..2].copy_from_slice(&src[..2]);
        dst[n - 2..n].copy_from_slice(&src[n - 2..n]);
    } else if n == 1 {
        dst[0] = src[0];
    }
}

/// Appends the first `len` bytes of `cell` by copying all of it (one fixed-size copy, no
/// call to memcpy) and cutting the rest off again.
#[inline(always)]
fn push_cell(out: &mut Vec<u8>, cell: &[u8; CELL], len: usize) {
    out.extend_from_slice(cell);
    out.truncate(out.len() - (CELL - len));
}

impl Cells {
    /// Cells for `n` channels.
    pub fn new(n: usize) -> Cells {
        Cells {
            time: [0; CELL],
            time_len: 0,
            text: vec![[0; CELL]; n],
            len: vec![0; n],
            bits: vec![0; n],
            fresh: true,
            kinds: Vec::new(),
        }
    }

    /// Sets what each channel holds (default: Real).
    pub fn set_kinds(&mut self, kinds: Vec<Kind>) {
        self.kinds = kinds;
        self.fresh = true;
    }

    /// Formats the row `values` at `time` (only the channels that changed).
    #[inline]
    pub fn update(&mut self, time: f64, values: &[f64]) {
        self.time_len = format_cell(&mut self.time, time);
        let fresh = std::mem::take(&mut self.fresh);
        for (k, &v) in values.iter().enumerate().take(self.text.len()) {
            let bits = v.to_bits();
            if fresh || bits != self.bits[k] {
                self.bits[k] = bits;
                self.len[k] = match self.kinds.get(k) {
                    Some(Kind::Integer | Kind::Boolean) => {
                        format_integer_cell(&mut self.text[k], v) as u8
                    }
                    _ => format_cell(&mut self.text[k], v) as u8,
                };
            }
        }
    }

    /// Appends the time's text.
    #[inline]
    fn push_time(&self, out: &mut Vec<u8>) {
        push_cell(out, &self.time, self.time_len);
    }

    /// Appends channel `k`'s text as CSV writes it.
    #[inline]
    fn push_csv(&self, out: &mut Vec<u8>, k: usize) {
        push_cell(out, &self.text[k], usize::from(self.len[k]));
    }

    /// Appends channel `k`'s value as JSON writes it (`null` when not finite).
    #[inline]
    fn push_json(&self, out: &mut Vec<u8>, k: usize) {
        if f64::from_bits(self.bits[k]).is_finite() {
            self.push_csv(out, k);
        } else {
            out.extend_from_slice(b"null");
        }
    }
}

/// Writes rows of `time, values...` as CSV.
pub struct CsvRecorder {
    path: PathBuf,
    file: File,
    buf: Vec<u8>,
    /// The cells of [`CsvRecorder::row`] (a [`Recorders`] brings its own).
    cells: Cells,
    /// Write Boolean channels as `True`/`False` (FMPy's CSV, for `simulate`).
    bool_words: bool,
}

impl CsvRecorder {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, names: &[String]) -> Result<CsvRecorder, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut buf = Vec::with_capacity(FLUSH_AT + 4096);
        buf.extend_from_slice(b"time");
        for n in names {
            buf.push(b',');
            buf.extend_from_slice(n.as_bytes());
        }
        buf.push(b'\n');
        Ok(CsvRecorder {
            path: path.to_path_buf(),
            file,
            buf,
            cells: Cells::new(names.len()),
            bool_words: false,
        })
    }

    /// Writes Boolean channels (see [`Cells::set_kinds`]) as `True`/`False`, as FMPy's
    /// `write_csv` does.
    pub fn with_bool_words(mut self, on: bool) -> CsvRecorder {
        self.bool_words = on;
        self
    }

    /// Appends one row.
    #[inline]
    pub fn row(&mut self, time: f64, values: &[f64]) -> Result<(), RecordError> {
        let mut cells = std::mem::replace(&mut self.cells, Cells::new(0));
        cells.update(time, values);
        let r = self.write(&cells);
        self.cells = cells;
        r
    }

    /// Appends the row that `cells` holds.
    #[inline]
    pub fn write(&mut self, cells: &Cells) -> Result<(), RecordError> {
        self.buf.reserve(CELL * (cells.text.len() + 1) + 1);
        cells.push_time(&mut self.buf);
        for k in 0..cells.text.len() {
            self.buf.push(b',');
            if self.bool_words && cells.kinds.get(k) == Some(&Kind::Boolean) {
                let on = f64::from_bits(cells.bits[k]) != 0.0;
                self.buf
                    .extend_from_slice(if on { b"True" } else { b"False" });
            } else {
                cells.push_csv(&mut self.buf, k);
            }
        }
        self.buf.push(b'\n');
        if self.buf.len() >= FLUSH_AT {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the buffer out.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.file
            .write_all(&self.buf)
            .map_err(|source| RecordError::Io {
                path: self.path.clone(),
                source,
            })?;
        self.buf.clear();
        Ok(())
    }

    /// Flushes and closes.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.flush()?;
        self.file.sync_all().ok();
        Ok(())
    }
}

/// CSV and MCAP from one formatting of each row.
pub struct Recorders {
    /// result.csv, if written.
    pub csv: Option<CsvRecorder>,
    /// result.mcap, if written.
    pub mcap: Option<McapRecorder>,
    cells: Cells,
}

impl Recorders {
    /// Both (or either) recorders for rows of `n` values.
    pub fn new(csv: Option<CsvRecorder>, mcap: Option<McapRecorder>, n: usize) -> Recorders {
        Recorders {
            csv,
            mcap,
            cells: Cells::new(n),
        }
    }

    /// Sets what each channel holds (Integer and Boolean values written as integers).
    pub fn with_kinds(mut self, kinds: Vec<Kind>) -> Recorders {
        self.cells.set_kinds(kinds);
        self
    }

    /// Writes the row `values` at `time` to each recorder.
    #[inline]
    pub fn row(&mut self, time: f64, values: &[f64]) -> Result<(), RecordError> {
        if self.csv.is_none() && self.mcap.is_none() {
            return Ok(());
        }
        self.cells.update(time, values);
        if let Some(c) = self.csv.as_mut() {
            c.write(&self.cells)?;
        }
        if let Some(m) = self.mcap.as_mut() {
            m.write(time, &self.cells)?;
        }
        Ok(())
    }

    /// Flushes and closes both; the first failure, if any.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        let mut first = Ok(());
        if let Some(c) = self.csv.take() {
            first = c.finish();
        }
        if let Some(m) = self.mcap.take() {
            let r = m.finish();
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// Values per block handed to the recording thread (about 64 KiB).
const BLOCK_VALUES: usize = 8192;
/// Blocks that may wait for the recording thread before the stepping loop waits for it.
const BLOCKS_IN_FLIGHT: usize = 2;

/// [`Recorders`] on a thread of their own: the stepping loop hands over rows of raw values
/// (time first) in blocks of about 64 KiB; the thread formats and writes them. The loop's
/// cost per row is a copy of its values; blocks are reused (at most four exist), and when
/// the thread falls behind by [`BLOCKS_IN_FLIGHT`] blocks the loop waits for it.
pub struct RecordThread {
    /// Values per row: the time and the channels.
    width: usize,
    /// Rows waiting to be handed over.
    block: Vec<f64>,
    /// Handed-over blocks (None once closed).
    full: Option<SyncSender<Vec<f64>>>,
    /// Blocks the thread has finished with.
    empty: Receiver<Vec<f64>>,
    handle: Option<JoinHandle<Result<(), RecordError>>>,
}

impl RecordThread {
    /// Starts the thread for rows of `n` values.
    pub fn spawn(mut recorders: Recorders, n: usize) -> Result<RecordThread, RecordError> {
        let width = n + 1;
        let (full, full_rx) = mpsc::sync_channel::<Vec<f64>>(BLOCKS_IN_FLIGHT);
        let (empty_tx, empty) = mpsc::channel::<Vec<f64>>();
        let handle = std::thread::Builder::new()
            .name("yawguard-record".into())
            .spawn(move || {
                let mut result = Ok(());
                for block in full_rx {
                    for row in block.chunks_exact(width) {
                        result = recorders.row(row[0], &row[1..]);
                        if result.is_err() {
                            break;
                        }
                    }
                    if result.is_err() {
                        // Stops taking blocks: the loop's next hand-over fails.
                        break;
                    }
                    let _ = empty_tx.send(block);
                }
                let closed = recorders.finish();
                result.and(closed)
            })
            .map_err(|e| RecordError::Thread {
                message: format!("cannot start it: {e}"),
            })?;
        Ok(RecordThread {
            width,
            block: Vec::with_capacity(Self::block_len(width)),
            full: Some(full),
            empty,
            handle: Some(handle),
        })
    }

    /// Values per block: whole rows, at least 16 of them.
    fn block_len(width: usize) -> usize {
        (BLOCK_VALUES / width).max(16) * width
    }

    /// Hands over the row `values` at `time`.
    #[inline]
    pub fn row(&mut self, time: f64, values: &[f64]) -> Result<(), RecordError> {
        debug_assert_eq!(values.len() + 1, self.width);
        self.block.push(time);
        self.block.extend_from_slice(values);
        if self.block.len() + self.width > self.block.capacity() {
            self.hand_over()?;
        }
        Ok(())
    }

    /// Sends the rows collected so far and takes an empty block.
    fn hand_over(&mut self) -> Result<(), RecordError> {
        let cap = Self::block_len(self.width);
        let next = self
            .empty
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(cap));
        let block = std::mem::replace(&mut self.block, next);
        self.block.clear();
        let sent = self.full.as_ref().map(|f| f.send(block));
        match sent {
            Some(Ok(())) => Ok(()),
            // The thread stopped taking blocks: its result says why.
            _ => self.join(),
        }
    }

    /// Waits for a thread that stopped taking blocks (after a failure) and returns why.
    fn join(&mut self) -> Result<(), RecordError> {
        self.full = None;
        let result = match self.handle.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RecordError::Thread {
                message: "it panicked".into(),
            }),
            None => Ok(()),
        };
        result.and(Err(RecordError::Thread {
            message: "it ended before the run".into(),
        }))
    }

    /// Hands over the last rows, lets the thread write and close the files, and returns
    /// its result (the first failure).
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.close()
    }

    /// [`RecordThread::finish`] by reference (once; later calls return `Ok`).
    fn close(&mut self) -> Result<(), RecordError> {
        if let Some(f) = self.full.take() {
            if !self.block.is_empty() {
                // A failed send means the thread stopped early; its result says why.
                let _ = f.send(std::mem::take(&mut self.block));
            }
        }
        match self.handle.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RecordError::Thread {
                message: "it panicked".into(),
            }),
            None => Ok(()),
        }
    }
}

impl Drop for RecordThread {
    /// Dropped without [`RecordThread::finish`] (a panic unwinding): the rows still get
    /// written and the files closed before the thread is gone.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// Bytes of a padded JSON key (`,"wheel_speed_fl":` has 18).
const KEY: usize = 48;

/// A JSON key copied as one fixed-size block when it fits in [`KEY`] bytes.
enum Key {
    Padded([u8; KEY], usize),
    Long(Vec<u8>),
}

impl Key {
    fn new(bytes: Vec<u8>) -> Key {
        if bytes.len() <= KEY {
            let mut b = [0; KEY];
            b[..bytes.len()].copy_from_slice(&bytes);
            Key::Padded(b, bytes.len())
        } else {
            Key::Long(bytes)
        }
    }

    #[inline(always)]
    fn push(&self, out: &mut Vec<u8>) {
        match self {
            Key::Padded(b, len) => {
                out.extend_from_slice(b);
                out.truncate(out.len() - (KEY - len));
            }
            Key::Long(v) => out.extend_from_slice(v),
        }
    }
}

/// One MCAP channel: an instance and the indices of its recorded values.
struct Channel {
    id: u16,
    /// Per variable `,"name":` as JSON writes it, padded to [`KEY`] bytes (with its
    /// length), or as it is when longer.
    keys: Vec<Key>,
    /// The longest message (reserved once per message).
    max_len: usize,
    /// Indices into the row of recorded values.
    columns: Vec<usize>,
    sequence: u32,
}

/// Per instance: its name, its model name, and its recorded variables as
/// (name, unit, index into the row of recorded values).
pub type ChannelGroup = (String, String, Vec<(String, Option<String>, usize)>);

/// Writes one JSON message per instance per recorded time.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: Vec<Channel>,
    msg: Vec<u8>,
    /// The cells of [`McapRecorder::row`] (a [`Recorders`] brings its own).
    cells: Cells,
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"?\"".into())
}

impl McapRecorder {
    /// Creates the file. `groups` lists, per instance, its name, model name,
    /// and (variable name, unit, index into the row of recorded values).
    pub fn create(path: &Path, groups: &[ChannelGroup]) -> Result<McapRecorder, RecordError> {
        let err = |e: mcap::McapError| RecordError::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        // No CRC of each chunk and of the data section (0: "not computed", as the spec
        // allows; the summary keeps its CRC): they were 40 % of the writer's work per
        // message (callgrind: 2430 -> 1470 instructions for a 300-byte message).
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .calculate_chunk_crcs(false)
            .calculate_data_section_crc(false)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(err)?;
        let mut channels = Vec::new();
        for (instance, model, vars) in groups {
            if vars.is_empty() {
                continue;
            }
            let mut props = serde_json::Map::new();
            props.insert(
                "time".into(),
                serde_json::json!({"type": "number", "description": "simulation time", "unit": "s"}),
            );
            for (name, unit, _) in vars {
                let mut p = serde_json::json!({"type": "number"});
                if let Some(u) = unit {
                    p["unit"] = serde_json::Value::String(u.clone());
                }
                props.insert(name.clone(), p);
            }
            let schema = serde_json::json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "title": format!("{instance} ({model})"),
                "type": "object",
                "properties": props,
            });
            let schema_bytes = serde_json::to_vec(&schema).unwrap_or_default();
            let sid = writer
                .add_schema(&format!("yawguard.{instance}"), "jsonschema", &schema_bytes)
                .map_err(err)?;
            let mut meta = BTreeMap::new();
            meta.insert("fmu_model_name".to_string(), model.clone());
            let id = writer
                .add_channel(sid, &format!("/{instance}"), "json", &meta)
                .map_err(err)?;
            channels.push(Channel {
                id,
                keys: vars
                    .iter()
                    .map(|(n, _, _)| Key::new(format!(",{}:", json_string(n)).into_bytes()))
                    .collect(),
                max_len: 16
                    + CELL
                    + vars
                        .iter()
                        .map(|(n, _, _)| json_string(n).len() + 2 + CELL)
                        .sum::<usize>()
                    + KEY,
                columns: vars.iter().map(|(_, _, c)| *c).collect(),
                sequence: 0,
            });
        }
        let n = groups
            .iter()
            .flat_map(|(_, _, v)| v.iter().map(|(_, _, c)| c + 1))
            .max()
            .unwrap_or(0);
        Ok(McapRecorder {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels,
            msg: Vec::with_capacity(4096),
            cells: Cells::new(n),
        })
    }

    /// Writes one message per channel for the row `values` at `time`.
    pub fn row(&mut self, time: f64, values: &[f64]) -> Result<(), RecordError> {
        let mut cells = std::mem::replace(&mut self.cells, Cells::new(0));
        cells.update(time, values);
        let r = self.write(time, &cells);
        self.cells = cells;
        r
    }

    /// Writes one message per channel for the row that `cells` holds (at `time`).
    pub fn write(&mut self, time: f64, cells: &Cells) -> Result<(), RecordError> {
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        let ns = if time > 0.0 {
            (time * 1e9).round() as u64
        } else {
            0
        };
        for ch in &mut self.channels {
            self.msg.clear();
            self.msg.reserve(ch.max_len);
            self.msg.extend_from_slice(b"{\"time\":");
            if time.is_finite() {
                cells.push_time(&mut self.msg);
            } else {
                self.msg.extend_from_slice(b"null");
            }
            for (key, &c) in ch.keys.iter().zip(&ch.columns) {
                key.push(&mut self.msg);
                cells.push_json(&mut self.msg, c);
            }
            self.msg.push(b'}');
            let header = mcap::records::MessageHeader {
                channel_id: ch.id,
                sequence: ch.sequence,
                log_time: ns,
                publish_time: ns,
            };
            ch.sequence = ch.sequence.wrapping_add(1);
            writer
                .write_to_known_channel(&header, &self.msg)
                .map_err(|e| RecordError::Mcap {
                    path: self.path.clone(),
                    message: e.to_string(),
                })?;
        }
        Ok(())
    }

    /// Writes the summary section and closes the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| RecordError::Mcap {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv_of(cells: &Cells) -> String {
        let mut out = Vec::new();
        cells.push_time(&mut out);
        for k in 0..cells.text.len() {
            out.push(b',');
            cells.push_csv(&mut out, k);
        }
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn cells_format_once_and_follow_every_bit_change() {
        let mut c = Cells::new(4);
        c.update(0.0, &[0.1, 1.0, f64::NAN, -0.0]);
        assert_eq!(csv_of(&c), "0.0,0.1,1.0,nan,-0.0");
        // Unchanged bits keep their text; changed ones (0.0 after -0.0 included) are
        // formatted again.
        c.update(0.001, &[0.1, f64::INFINITY, f64::NEG_INFINITY, 0.0]);
        assert_eq!(csv_of(&c), "0.001,0.1,inf,-inf,0.0");
        let mut json = Vec::new();
        for k in 0..4 {
            c.push_json(&mut json, k);
            json.push(b' ');
        }
        assert_eq!(String::from_utf8(json).unwrap(), "0.1 null null 0.0 ");
    }

    #[test]
    fn cells_read_back_to_the_same_bits() {
        // Values of every magnitude, the longest texts among them.
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = vec![
            f64::MIN_POSITIVE,
            -f64::MAX,
            5e-324,
            -1.2345678901234567e-308,
        ];
        for _ in 0..2000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if v.is_finite() {
                values.push(v);
            }
        }
        let mut c = Cells::new(1);
        for &v in &values {
            c.update(1.0, &[v]);
            let text = csv_of(&c);
            let back: f64 = text.split(',').nth(1).unwrap().parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{text}");
        }
    }

    #[test]
    fn recorders_write_the_same_row_to_csv_and_mcap() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["a.x".to_string(), "b.y".to_string(), "a.z".to_string()];
        let csv = CsvRecorder::create(&dir.path().join("r.csv"), &names).unwrap();
        let groups: Vec<ChannelGroup> = vec![
            (
                "a".into(),
                "ma".into(),
                vec![("x".into(), Some("m".into()), 0), ("z".into(), None, 2)],
            ),
            ("b".into(), "mb".into(), vec![("y".into(), None, 1)]),
        ];
        let mcap = McapRecorder::create(&dir.path().join("r.mcap"), &groups).unwrap();
        let mut r = Recorders::new(Some(csv), Some(mcap), 3);
        r.row(0.0, &[1.5, -2.0, 3.0]).unwrap();
        r.row(0.001, &[1.5, 0.25, 1e-20]).unwrap();
        r.finish().unwrap();
        let text = std::fs::read_to_string(dir.path().join("r.csv")).unwrap();
        assert_eq!(
            text,
            "time,a.x,b.y,a.z\n0.0,1.5,-2.0,3.0\n0.001,1.5,0.25,1e-20\n"
        );
        let bytes = std::fs::read(dir.path().join("r.mcap")).unwrap();
        let msgs: Vec<(String, u64, u32, String)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (
                    m.channel.topic.clone(),
                    m.log_time,
                    m.sequence,
                    String::from_utf8(m.data.to_vec()).unwrap(),
                )
            })
            .collect();
        assert_eq!(
            msgs,
            [
                ("/a".into(), 0, 0, r#"{"time":0.0,"x":1.5,"z":3.0}"#.into()),
                ("/b".into(), 0, 0, r#"{"time":0.0,"y":-2.0}"#.into()),
                (
                    "/a".into(),
                    1_000_000,
                    1,
                    r#"{"time":0.001,"x":1.5,"z":1e-20}"#.into()
                ),
                (
                    "/b".into(),
                    1_000_000,
                    1,
                    r#"{"time":0.001,"y":0.25}"#.into()
                ),
            ]
        );
    }

    /// The recorders `n` channels wide on files in `dir` (with `tag` in their names).
    fn recorders(dir: &Path, tag: &str, n: usize) -> Recorders {
        let names: Vec<String> = (0..n).map(|k| format!("i.v{k}")).collect();
        let vars = (0..n).map(|k| (format!("v{k}"), None, k)).collect();
        let csv = CsvRecorder::create(&dir.join(format!("{tag}.csv")), &names).unwrap();
        let groups = vec![("i".to_string(), "m".to_string(), vars)];
        let mcap = McapRecorder::create(&dir.join(format!("{tag}.mcap")), &groups).unwrap();
        Recorders::new(Some(csv), Some(mcap), n)
    }

    #[test]
    fn the_recording_thread_writes_what_the_recorders_write() {
        let dir = tempfile::tempdir().unwrap();
        for n in [3, 700] {
            let mut inline = recorders(dir.path(), &format!("inline{n}"), n);
            let mut thread =
                RecordThread::spawn(recorders(dir.path(), &format!("thread{n}"), n), n).unwrap();
            // Several blocks and a partial last one.
            for r in 0..5000 {
                let row: Vec<f64> = (0..n).map(|k| (r * n + k) as f64 * 0.37).collect();
                inline.row(r as f64 * 1e-3, &row).unwrap();
                thread.row(r as f64 * 1e-3, &row).unwrap();
            }
            inline.finish().unwrap();
            thread.finish().unwrap();
            for ext in ["csv", "mcap"] {
                let a = std::fs::read(dir.path().join(format!("inline{n}.{ext}"))).unwrap();
                let b = std::fs::read(dir.path().join(format!("thread{n}.{ext}"))).unwrap();
                assert!(a == b, "{n} channels: the {ext} files differ");
            }
        }
    }

    #[test]
    fn a_failing_write_on_the_recording_thread_stops_the_loop_with_its_error() {
        // /dev/full takes the file's creation and refuses every write.
        let csv = CsvRecorder::create(Path::new("/dev/full"), &["a.x".to_string()]).unwrap();
        let mut thread = RecordThread::spawn(Recorders::new(Some(csv), None, 1), 1).unwrap();
        let mut failed = None;
        for r in 0..10_000_000u64 {
            if let Err(e) = thread.row(r as f64, &[1.0]) {
                failed = Some(e);
                break;
            }
        }
        let e = failed.expect("the loop hears of the failure");
        assert!(
            matches!(&e, RecordError::Io { source, .. } if source.raw_os_error() == Some(28)),
            "{e}"
        );
        assert!(e.to_string().starts_with("/dev/full: "), "{e}");
    }
}
