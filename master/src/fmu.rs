//! FMU import: safe extraction of the archive, the modelDescription (read with
//! `fmi-rs`), and instantiation of the Co-Simulation binary.

use std::collections::HashMap;
use std::fs;
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};

use fmi_rs::model_description::fmi2 as md;
use thiserror::Error;

use crate::fmi2::{Binary, Instance, LoadError};
use crate::map::VarMap;
use crate::units::{Affine, UnitDef};

/// Default cap on the total uncompressed size of an FMU archive (1 GiB).
pub const DEFAULT_MAX_UNCOMPRESSED: u64 = 1 << 30;

/// Default cap on an entry's compression ratio (uncompressed / compressed size): zip
/// bombs reach 1000 (200 MiB of zeros in 240 KB); binaries and data compress 2 to 20.
pub const DEFAULT_MAX_RATIO: f64 = 100.0;

/// Entries (and archives) smaller than this are not held to the ratio: a ratio means
/// nothing for a few kilobytes of XML.
pub const RATIO_FLOOR: u64 = 1 << 20;

/// The platform folder whose binary this master loads.
pub const PLATFORM: &str = "linux64";

/// Why an FMU could not be imported. Each failure has its own variant.
#[derive(Debug, Error)]
pub enum ImportError {
    /// The .fmu file cannot be read.
    #[error("{path}: cannot open the FMU: {source}")]
    Open {
        /// The FMU file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a readable zip archive.
    #[error("{path}: not a valid zip archive: {message}")]
    NotZip {
        /// The FMU file.
        path: PathBuf,
        /// What the zip reader said.
        message: String,
    },
    /// An entry name contains `..` and would land outside the extraction directory.
    #[error("{path}: refused entry '{entry}': it contains '..' and would be extracted outside the FMU directory")]
    ParentDir {
        /// The FMU file.
        path: PathBuf,
        /// The entry name.
        entry: String,
    },
    /// An entry name is an absolute path.
    #[error("{path}: refused entry '{entry}': absolute paths are not allowed in an FMU")]
    AbsolutePath {
        /// The FMU file.
        path: PathBuf,
        /// The entry name.
        entry: String,
    },
    /// An entry is a symbolic link.
    #[error("{path}: refused entry '{entry}': symbolic links are not allowed in an FMU")]
    Symlink {
        /// The FMU file.
        path: PathBuf,
        /// The entry name.
        entry: String,
    },
    /// An entry name is not usable (NUL byte, not UTF-8, empty).
    #[error("{path}: refused entry {entry:?}: not a valid file name")]
    BadName {
        /// The FMU file.
        path: PathBuf,
        /// The entry name as far as it can be shown.
        entry: String,
    },
    /// An entry is encrypted.
    #[error("{path}: refused entry '{entry}': encrypted entries are not supported")]
    Encrypted {
        /// The FMU file.
        path: PathBuf,
        /// The entry name.
        entry: String,
    },
    /// The archive would unpack to more than the cap.
    #[error("{path}: the archive unpacks to more than {cap} bytes (at least {total}); refused")]
    TooLarge {
        /// The FMU file.
        path: PathBuf,
        /// Bytes seen so far.
        total: u64,
        /// The cap.
        cap: u64,
    },
    /// An entry (or the whole archive) inflates far beyond its compressed size: a zip bomb.
    #[error("{path}: refused {what}: {size} bytes from {compressed} compressed (ratio {ratio:.0}, the limit is {limit:.0}); this looks like a compression bomb")]
    CompressionRatio {
        /// The FMU file.
        path: PathBuf,
        /// `entry 'name'` or `archive`.
        what: String,
        /// Uncompressed bytes (declared or inflated so far).
        size: u64,
        /// Compressed bytes.
        compressed: u64,
        /// size / compressed.
        ratio: f64,
        /// The limit.
        limit: f64,
    },
    /// The modelDescription says another FMI version.
    #[error("{path}: FMI {version} is not supported by this master (FMI 2.0)")]
    UnsupportedVersion {
        /// The FMU file.
        path: PathBuf,
        /// The fmiVersion attribute.
        version: String,
    },
    /// Writing the extracted files failed.
    #[error("{path}: cannot extract into {dir}: {source}")]
    Write {
        /// The FMU file.
        path: PathBuf,
        /// The extraction directory.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// No modelDescription.xml at the archive root.
    #[error("{path}: no modelDescription.xml at the root of the archive")]
    NoModelDescription {
        /// The FMU file.
        path: PathBuf,
    },
    /// modelDescription.xml cannot be parsed.
    #[error("{path}: modelDescription.xml is malformed: {message}")]
    ModelDescription {
        /// The FMU file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The FMU has no Co-Simulation interface.
    #[error("{path}: the FMU has no <CoSimulation> element; this master runs FMI 2.0 Co-Simulation FMUs only")]
    NoCoSimulation {
        /// The FMU file.
        path: PathBuf,
    },
    /// `binaries/linux64/<modelIdentifier>.so` is missing.
    #[error("{path}: missing binary {expected} (the archive has {})", if .present.is_empty() { "no binaries at all".to_string() } else { .present.join(", ") })]
    MissingBinary {
        /// The FMU file.
        path: PathBuf,
        /// The expected entry.
        expected: String,
        /// The binaries that are there.
        present: Vec<String>,
    },
    /// The binary could not be loaded or instantiated.
    #[error("{path}: {source}")]
    Load {
        /// The FMU file.
        path: PathBuf,
        /// What went wrong.
        source: LoadError,
    },
}

/// The value type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum VarType {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
    /// fmi2String.
    String,
    /// Enumeration (accessed as fmi2Integer).
    Enumeration,
}

impl VarType {
    /// The FMI name of the type.
    pub fn name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
        }
    }
}

/// Causality, as in FMI 2.0.
pub use md::Causality;
/// Initial, as in FMI 2.0.
pub use md::Initial;
/// Variability, as in FMI 2.0.
pub use md::Variability;

/// The lower-camel-case FMI spelling of a causality.
pub fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

/// The lower-case FMI spelling of a variability.
pub fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// One scalar variable of an FMU.
#[derive(Debug, Clone)]
pub struct Variable {
    /// Name.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Value type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Initial, if given.
    pub initial: Option<Initial>,
    /// Start value as written in the XML.
    pub start: Option<String>,
    /// Unit (directly or through its declared type).
    pub unit: Option<String>,
    /// Description.
    pub description: Option<String>,
    /// The definition of `unit` from the modelDescription's `UnitDefinitions`, if any.
    pub unit_def: Option<UnitDef>,
    /// The name in the FMU's modelDescription (differs from `name` when a `--map` renamed
    /// the variable; FMI calls use the value reference, messages both names).
    pub fmu_name: String,
    /// The master's view of the variable differs from the FMU's by this map:
    /// `seen = conv(fmu value)` (outputs on reading, inverted for inputs and start values).
    /// Set when a replacement FMU declares other units than the one its system file names,
    /// or a map gives a gain/offset.
    pub conv: Option<Affine>,
}

impl Variable {
    /// Whether the master may set this variable before initialisation
    /// (parameters and start values).
    pub fn settable_before_init(&self) -> bool {
        if self.variability == Variability::Constant {
            return false;
        }
        match self.causality {
            Causality::Input | Causality::Parameter => true,
            Causality::CalculatedParameter | Causality::Independent => false,
            Causality::Output | Causality::Local => {
                matches!(self.initial, Some(Initial::Exact) | Some(Initial::Approx))
            }
        }
    }
}

/// The facts of a modelDescription.xml the master uses.
pub struct Model {
    /// The full description as read by fmi-rs (for validation and `info`).
    pub raw: md::ModelDescription,
    /// Model name.
    pub model_name: String,
    /// GUID.
    pub guid: String,
    /// The Co-Simulation model identifier.
    pub model_identifier: String,
    /// Variables in XML order.
    pub variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
}

/// Why a modelDescription.xml text is not an FMI 2.0 model.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// `fmiVersion` is not 2.0 (the attribute's value).
    Version(String),
    /// Not well-formed XML (with line and column), or not a valid FMI 2.0 description.
    Malformed(String),
}

/// Checks that `text` is well-formed XML whose root says `fmiVersion="2.0"`; a syntax
/// error is reported with its line and column.
fn check_xml(text: &str) -> Result<Vec<UnitDef>, ModelError> {
    let opt = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, opt).map_err(|e| {
        let pos = e.pos();
        let msg = e.to_string();
        let suffix = format!(" at {}:{}", pos.row, pos.col);
        let msg = msg.strip_suffix(&suffix).unwrap_or(&msg).to_string();
        ModelError::Malformed(format!("line {}, column {}: {msg}", pos.row, pos.col))
    })?;
    match doc.root_element().attribute("fmiVersion") {
        Some("2.0") | None => Ok(UnitDef::from_tree(&doc)),
        Some(v) => Err(ModelError::Version(v.to_string())),
    }
}

impl Model {
    /// Parses a modelDescription.xml text (see [`Model::parse_fmi2`]; the error as text).
    pub fn parse(text: &str) -> Result<Model, String> {
        Self::parse_fmi2(text).map_err(|e| match e {
            ModelError::Version(v) => {
                format!("FMI {v} is not supported by this master (FMI 2.0)")
            }
            ModelError::Malformed(m) => m,
        })
    }

    /// Parses a modelDescription.xml text: well-formed XML (else the line and column of
    /// the error), `fmiVersion="2.0"` (else [`ModelError::Version`]), read by fmi-rs.
    pub fn parse_fmi2(text: &str) -> Result<Model, ModelError> {
        let unit_defs = check_xml(text)?;
        let raw = md::ModelDescription::from_string(text)
            .map_err(|e| ModelError::Malformed(e.to_string()))?;
        let model_identifier = raw
            .coSimulation
            .as_ref()
            .map(|cs| cs.modelIdentifier.clone())
            .unwrap_or_default();
        let units: HashMap<String, UnitDef> = raw
            .unitDefintions
            .iter()
            .filter_map(UnitDef::from_fmi)
            .chain(unit_defs)
            .map(|d| (d.name.clone(), d))
            .collect();
        let mut variables = Vec::with_capacity(raw.modelVariables.len());
        for v in &raw.modelVariables {
            let unit = raw.get_unit(v).map(str::to_string);
            let ty = match &v.variableType {
                md::VariableType::Real { .. } => VarType::Real,
                md::VariableType::Integer { .. } => VarType::Integer,
                md::VariableType::Boolean { .. } => VarType::Boolean,
                md::VariableType::String { .. } => VarType::String,
                md::VariableType::Enumeration { .. } => VarType::Enumeration,
            };
            variables.push(Variable {
                name: v.name.clone(),
                vr: v.valueReference,
                ty,
                causality: v.causality,
                variability: v.variability,
                initial: v.initial,
                start: v.variableType.start().clone(),
                unit_def: unit.as_ref().and_then(|u| units.get(u).cloned()),
                unit,
                description: v.description.clone(),
                fmu_name: v.name.clone(),
                conv: None,
            });
        }
        let by_name = variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Model {
            model_name: raw.modelName.clone(),
            guid: raw.guid.clone(),
            model_identifier,
            variables,
            by_name,
            raw,
        })
    }

    /// Renames the variables a map names to the system file's names. Returns a warning for
    /// each map entry naming a variable the FMU lacks (with a did-you-mean; what the system
    /// file names by it is then dropped); refused: a new name that another, unmapped
    /// variable of the FMU already has.
    pub fn apply_map(&mut self, map: &VarMap) -> Result<Vec<String>, Vec<String>> {
        let mut warnings = Vec::new();
        let mut problems = Vec::new();
        for e in &map.entries {
            if !self.by_name.contains_key(&e.fmu) {
                warnings.push(format!(
                    "{}: variables.{}: the FMU has no variable '{}'{}",
                    map.file.display(),
                    e.system,
                    e.fmu,
                    crate::util::suggestion(&e.fmu, self.names())
                ));
            }
        }
        for v in &mut self.variables {
            if let Some(e) = map.by_fmu_name(&v.name) {
                v.name = e.system.clone();
                v.conv = e.explicit;
            }
        }
        let mut by_name: HashMap<String, usize> = HashMap::new();
        for (i, v) in self.variables.iter().enumerate() {
            if let Some(&j) = by_name.get(&v.name) {
                problems.push(format!(
                    "{}: variables.{}: the FMU already has a variable of that name ('{}' would be renamed onto '{}')",
                    map.file.display(),
                    v.name,
                    if v.fmu_name != v.name { &v.fmu_name } else { &self.variables[j].fmu_name },
                    v.name
                ));
            }
            by_name.insert(v.name.clone(), i);
        }
        self.by_name = by_name;
        if problems.is_empty() {
            Ok(warnings)
        } else {
            Err(problems)
        }
    }

    /// Looks a variable up by name.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// The names of all variables (for did-you-mean).
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.variables.iter().map(|v| v.name.as_str())
    }

    /// The FMU's own version string, if any.
    pub fn version(&self) -> Option<&str> {
        self.raw.version.as_deref()
    }

    /// The tool that generated the FMU, if stated.
    pub fn generation_tool(&self) -> Option<&str> {
        self.raw.generationTool.as_deref()
    }

    /// The default experiment as (start, stop, step), each optional.
    pub fn default_experiment(&self) -> (Option<f64>, Option<f64>, Option<f64>) {
        match &self.raw.defaultExperiment {
            None => (None, None, None),
            Some(de) => {
                let p = |s: &Option<String>| s.as_deref().and_then(|s| s.trim().parse().ok());
                (p(&de.startTime), p(&de.stopTime), p(&de.stepSize))
            }
        }
    }
}

/// An extracted FMU: its directory, its model description, its binary path.
pub struct Fmu {
    /// The .fmu file.
    pub path: PathBuf,
    /// The directory it was extracted to.
    pub dir: PathBuf,
    /// The model description.
    pub model: Model,
    /// `binaries/linux64/<modelIdentifier>.so` inside `dir`.
    pub binary: PathBuf,
    _temp: Option<tempfile::TempDir>,
}

/// Options for extraction.
#[derive(Debug, Clone, Copy)]
pub struct ExtractOptions {
    /// Cap on the total uncompressed size.
    pub max_uncompressed: u64,
    /// Cap on the compression ratio of an entry and of the archive (above
    /// [`RATIO_FLOOR`] bytes).
    pub max_ratio: f64,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            max_uncompressed: DEFAULT_MAX_UNCOMPRESSED,
            max_ratio: DEFAULT_MAX_RATIO,
        }
    }
}

/// The ratio check: `Err` when `size` bytes from `compressed` exceed `limit`.
fn check_ratio(
    fmu: &Path,
    what: impl FnOnce() -> String,
    size: u64,
    compressed: u64,
    limit: f64,
) -> Result<(), ImportError> {
    let ratio = size as f64 / compressed.max(1) as f64;
    if size > RATIO_FLOOR && ratio > limit {
        return Err(ImportError::CompressionRatio {
            path: fmu.to_path_buf(),
            what: what(),
            size,
            compressed,
            ratio,
            limit,
        });
    }
    Ok(())
}

fn has_windows_drive(name: &str) -> bool {
    let b = name.as_bytes();
    b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':'
}

/// Checks an entry name; returns the relative path it may be extracted to.
fn check_entry_name(fmu: &Path, name: &str) -> Result<PathBuf, ImportError> {
    if name.is_empty() || name.contains('\0') {
        return Err(ImportError::BadName {
            path: fmu.to_path_buf(),
            entry: name.to_string(),
        });
    }
    let normalized = name.replace('\\', "/");
    if normalized.starts_with('/') || has_windows_drive(&normalized) {
        return Err(ImportError::AbsolutePath {
            path: fmu.to_path_buf(),
            entry: name.to_string(),
        });
    }
    let mut rel = PathBuf::new();
    for part in normalized.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                return Err(ImportError::ParentDir {
                    path: fmu.to_path_buf(),
                    entry: name.to_string(),
                })
            }
            p => rel.push(p),
        }
    }
    // Belt and braces: the result must be purely relative and normal.
    if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(ImportError::BadName {
            path: fmu.to_path_buf(),
            entry: name.to_string(),
        });
    }
    Ok(rel)
}

/// Safely extracts `fmu` into `dir` (which must exist and should be empty).
///
/// Every entry is checked before anything is written: an archive with one bad
/// entry writes nothing.
pub fn extract(fmu: &Path, dir: &Path, opts: ExtractOptions) -> Result<(), ImportError> {
    let (mut zip, plan) = check_archive(fmu, opts)?;
    let not_zip = |e: zip::result::ZipError| ImportError::NotZip {
        path: fmu.to_path_buf(),
        message: e.to_string(),
    };
    // Pass 2: extract, counting the real bytes (a header may lie).
    let write_err = |source| ImportError::Write {
        path: fmu.to_path_buf(),
        dir: dir.to_path_buf(),
        source,
    };
    let mut written: u64 = 0;
    let mut buf = vec![0u8; 64 * 1024];
    for Planned {
        index: i,
        rel,
        is_dir,
        compressed,
    } in plan
    {
        let target = dir.join(&rel);
        if is_dir {
            fs::create_dir_all(&target).map_err(write_err)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::create_dir_all(parent).map_err(write_err)?;
        }
        let mut entry = zip.by_index(i).map_err(not_zip)?;
        let mut out = fs::File::create(&target).map_err(write_err)?;
        let mut entry_written: u64 = 0;
        loop {
            let n = entry.read(&mut buf).map_err(|e| ImportError::NotZip {
                path: fmu.to_path_buf(),
                message: format!("{}: {e}", rel.display()),
            })?;
            if n == 0 {
                break;
            }
            written += n as u64;
            entry_written += n as u64;
            if let Err(e) = check_ratio(
                fmu,
                || format!("entry '{}'", rel.display()),
                entry_written,
                compressed,
                opts.max_ratio,
            ) {
                drop(out);
                let _ = fs::remove_file(&target);
                return Err(e);
            }
            if written > opts.max_uncompressed {
                drop(out);
                let _ = fs::remove_file(&target);
                return Err(ImportError::TooLarge {
                    path: fmu.to_path_buf(),
                    total: written,
                    cap: opts.max_uncompressed,
                });
            }
            out.write_all(&buf[..n]).map_err(write_err)?;
        }
    }
    Ok(())
}

/// One entry that [`check_archive`] accepted.
pub struct Planned {
    /// Index in the archive.
    pub index: usize,
    /// The relative path it extracts to.
    pub rel: PathBuf,
    /// A directory entry.
    pub is_dir: bool,
    /// Its compressed size.
    pub compressed: u64,
}

/// The open archive of an FMU.
pub type Archive = zip::ZipArchive<std::io::BufReader<fs::File>>;

/// Checks every entry of an archive without inflating anything: names (no `..`, no
/// absolute paths, valid), no links, no encryption, the declared sizes against the cap and
/// the compression ratios of entries and archive against the limit.
pub fn check_archive(
    fmu: &Path,
    opts: ExtractOptions,
) -> Result<(Archive, Vec<Planned>), ImportError> {
    let file = fs::File::open(fmu).map_err(|source| ImportError::Open {
        path: fmu.to_path_buf(),
        source,
    })?;
    let mut zip =
        zip::ZipArchive::new(std::io::BufReader::new(file)).map_err(|e| ImportError::NotZip {
            path: fmu.to_path_buf(),
            message: e.to_string(),
        })?;
    let not_zip = |e: zip::result::ZipError| ImportError::NotZip {
        path: fmu.to_path_buf(),
        message: e.to_string(),
    };
    let mut plan: Vec<Planned> = Vec::with_capacity(zip.len());
    let mut declared: u64 = 0;
    let mut compressed: u64 = 0;
    for i in 0..zip.len() {
        let entry = zip.by_index_raw(i).map_err(not_zip)?;
        let name = match entry.name() {
            Ok(n) => n.into_owned(),
            Err(_) => {
                return Err(ImportError::BadName {
                    path: fmu.to_path_buf(),
                    entry: String::from_utf8_lossy(entry.name_raw()).into_owned(),
                })
            }
        };
        let rel = check_entry_name(fmu, &name)?;
        if entry.is_symlink() {
            return Err(ImportError::Symlink {
                path: fmu.to_path_buf(),
                entry: name,
            });
        }
        if entry.encrypted() {
            return Err(ImportError::Encrypted {
                path: fmu.to_path_buf(),
                entry: name,
            });
        }
        declared = declared.saturating_add(entry.size());
        compressed = compressed.saturating_add(entry.compressed_size());
        if declared > opts.max_uncompressed {
            return Err(ImportError::TooLarge {
                path: fmu.to_path_buf(),
                total: declared,
                cap: opts.max_uncompressed,
            });
        }
        check_ratio(
            fmu,
            || format!("entry '{name}'"),
            entry.size(),
            entry.compressed_size(),
            opts.max_ratio,
        )?;
        plan.push(Planned {
            index: i,
            rel,
            is_dir: entry.is_dir(),
            compressed: entry.compressed_size(),
        });
    }
    check_ratio(
        fmu,
        || "archive".to_string(),
        declared,
        compressed,
        opts.max_ratio,
    )?;
    Ok((zip, plan))
}

/// Largest modelDescription.xml read (64 MiB): the XML of a model with a million
/// variables; anything bigger is refused before it is inflated.
pub const MAX_MODEL_DESCRIPTION: u64 = 64 << 20;

/// Reads `modelDescription.xml` straight from the archive (nothing is written to disk)
/// after [`check_archive`] accepted every entry (names, links, sizes, compression ratios):
/// the entry present, at most [`MAX_MODEL_DESCRIPTION`] bytes inflated, UTF-8,
/// well-formed FMI 2.0.
pub fn read_model(path: &Path) -> Result<Model, ImportError> {
    let (mut zip, _) = check_archive(path, ExtractOptions::default())?;
    let index = (0..zip.len()).find(|&i| {
        zip.by_index_raw(i).ok().is_some_and(|e| {
            e.name()
                .ok()
                .is_some_and(|n| n.trim_start_matches("./") == "modelDescription.xml")
        })
    });
    let Some(index) = index else {
        return Err(ImportError::NoModelDescription {
            path: path.to_path_buf(),
        });
    };
    let entry = zip.by_index(index).map_err(|e| ImportError::NotZip {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut bytes = Vec::new();
    entry
        .take(MAX_MODEL_DESCRIPTION + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| ImportError::NotZip {
            path: path.to_path_buf(),
            message: format!("modelDescription.xml: {e}"),
        })?;
    if bytes.len() as u64 > MAX_MODEL_DESCRIPTION {
        return Err(ImportError::TooLarge {
            path: path.to_path_buf(),
            total: bytes.len() as u64,
            cap: MAX_MODEL_DESCRIPTION,
        });
    }
    parse_model_bytes(path, bytes)
}

/// The model of a modelDescription.xml's bytes, with the import errors of `path`.
fn parse_model_bytes(path: &Path, bytes: Vec<u8>) -> Result<Model, ImportError> {
    let text = String::from_utf8(bytes).map_err(|_| ImportError::ModelDescription {
        path: path.to_path_buf(),
        message: "not UTF-8 text".into(),
    })?;
    Model::parse_fmi2(&text).map_err(|e| match e {
        ModelError::Version(version) => ImportError::UnsupportedVersion {
            path: path.to_path_buf(),
            version,
        },
        ModelError::Malformed(message) => ImportError::ModelDescription {
            path: path.to_path_buf(),
            message,
        },
    })
}

impl Fmu {
    /// Extracts `path` into a fresh directory inside `parent` (created if
    /// needed), reads the model description and checks the binary.
    pub fn open_in(path: &Path, parent: &Path, opts: ExtractOptions) -> Result<Fmu, ImportError> {
        // Open the archive first so that a missing file creates no directory.
        fs::metadata(path).map_err(|source| ImportError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        fs::create_dir_all(parent).map_err(|source| ImportError::Write {
            path: path.to_path_buf(),
            dir: parent.to_path_buf(),
            source,
        })?;
        let temp = tempfile::Builder::new()
            .prefix(".fmu-")
            .tempdir_in(parent)
            .map_err(|source| ImportError::Write {
                path: path.to_path_buf(),
                dir: parent.to_path_buf(),
                source,
            })?;
        let dir = temp.path().to_path_buf();
        Self::load(path, dir, Some(temp), opts)
    }

    /// Extracts `path` into a temporary directory of the system.
    pub fn open(path: &Path) -> Result<Fmu, ImportError> {
        fs::metadata(path).map_err(|source| ImportError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let temp = tempfile::Builder::new()
            .prefix("yawguard-fmu-")
            .tempdir()
            .map_err(|source| ImportError::Write {
                path: path.to_path_buf(),
                dir: std::env::temp_dir(),
                source,
            })?;
        let dir = temp.path().to_path_buf();
        Self::load(path, dir, Some(temp), ExtractOptions::default())
    }

    fn load(
        path: &Path,
        dir: PathBuf,
        temp: Option<tempfile::TempDir>,
        opts: ExtractOptions,
    ) -> Result<Fmu, ImportError> {
        extract(path, &dir, opts)?;
        let md_path = dir.join("modelDescription.xml");
        let model = match fs::read(&md_path) {
            Ok(bytes) => parse_model_bytes(path, bytes)?,
            Err(_) => {
                return Err(ImportError::NoModelDescription {
                    path: path.to_path_buf(),
                })
            }
        };
        if model.raw.coSimulation.is_none() {
            return Err(ImportError::NoCoSimulation {
                path: path.to_path_buf(),
            });
        }
        let rel = format!("binaries/{PLATFORM}/{}.so", model.model_identifier);
        let binary = dir.join(&rel);
        if !binary.is_file() {
            let mut present = Vec::new();
            if let Ok(rd) = fs::read_dir(dir.join("binaries")) {
                for platform in rd.flatten() {
                    if let Ok(files) = fs::read_dir(platform.path()) {
                        for f in files.flatten() {
                            present.push(format!(
                                "binaries/{}/{}",
                                platform.file_name().to_string_lossy(),
                                f.file_name().to_string_lossy()
                            ));
                        }
                    }
                }
            }
            present.sort();
            return Err(ImportError::MissingBinary {
                path: path.to_path_buf(),
                expected: rel,
                present,
            });
        }
        Ok(Fmu {
            path: path.to_path_buf(),
            dir,
            model,
            binary,
            _temp: temp,
        })
    }

    /// The file: URI of the resources directory, when the FMU has one.
    pub fn resource_uri(&self) -> Option<String> {
        let res = self.dir.join("resources");
        if !res.is_dir() {
            return None;
        }
        let abs = fs::canonicalize(&res).ok()?;
        let mut uri = String::from("file://");
        for b in abs.to_string_lossy().bytes() {
            if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
                uri.push(b as char);
            } else {
                uri.push_str(&format!("%{b:02X}"));
            }
        }
        uri.push('/');
        Some(uri)
    }

    /// Loads the binary and calls fmi2Instantiate.
    pub fn instantiate(
        &self,
        instance_name: &str,
        debug_logging: bool,
    ) -> Result<Instance, ImportError> {
        let load = |source| ImportError::Load {
            path: self.path.clone(),
            source,
        };
        let bin = Binary::open(&self.binary).map_err(load)?;
        bin.instantiate(
            instance_name,
            &self.model.guid,
            self.resource_uri().as_deref(),
            debug_logging,
        )
        .map_err(load)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_names() {
        let p = Path::new("x.fmu");
        assert!(check_entry_name(p, "binaries/linux64/a.so").is_ok());
        assert!(check_entry_name(p, "./modelDescription.xml").is_ok());
        assert!(matches!(
            check_entry_name(p, "../evil"),
            Err(ImportError::ParentDir { .. })
        ));
        assert!(matches!(
            check_entry_name(p, "a/../../evil"),
            Err(ImportError::ParentDir { .. })
        ));
        assert!(matches!(
            check_entry_name(p, "a\\..\\evil"),
            Err(ImportError::ParentDir { .. })
        ));
        assert!(matches!(
            check_entry_name(p, "/etc/passwd"),
            Err(ImportError::AbsolutePath { .. })
        ));
        assert!(matches!(
            check_entry_name(p, "C:/x"),
            Err(ImportError::AbsolutePath { .. })
        ));
    }
}
