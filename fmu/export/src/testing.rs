//! Helpers for the adapters' own tests (each adapter crate's unit tests drive its model
//! through [`Instance`], as an importer does): the value reference of a variable by name, an
//! instance made as fmi2Instantiate makes it, its serialised FMU state, a scratch directory,
//! and the reset test of a model that keeps a file across fmi2Reset.

use std::path::{Path, PathBuf};

use crate::instance::{describe, Instance};
use crate::log::Log;
use crate::model::{Context, FmuModel};

/// The value reference of `M`'s variable `name` (panics if there is none: a test's typo).
pub fn value_reference<M: FmuModel>(name: &str) -> u32 {
    M::variables()
        .iter()
        .find(|v| v.desc.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .desc
        .value_reference
}

/// A fresh instance of `M` named `name`, with the resources directory `resources`, a silent
/// log and `M`'s own GUID.
pub fn instance<M: FmuModel>(name: &str, resources: Option<PathBuf>) -> Instance<M> {
    let guid = describe::<M>().expect("model description").1.guid;
    let ctx = Context {
        instance_name: name.into(),
        resources,
    };
    Instance::new(&guid, ctx, Log::silent()).expect("instantiate")
}

/// The serialised FMU state of `i` (what fmi2SerializeFMUstate writes), to compare two
/// instances' whole state.
pub fn serialised<M: FmuModel>(i: &Instance<M>) -> Vec<u8> {
    i.serialize(&i.snapshot().expect("snapshot"))
        .expect("serialize")
}

/// A directory of its own under the system's temporary directory for one test, made empty
/// and removed again when dropped (also when the test fails).
pub struct ScratchDir(PathBuf);

impl ScratchDir {
    /// `yawguard-<name>-<process id>`, emptied if it exists.
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("yawguard-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("make the scratch directory");
        ScratchDir(dir)
    }

    /// The path of `name` in the directory.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The reset test of a model that keeps what it made from a file across fmi2Reset
/// ([`crate::kept::FileCache`], [`FmuModel::reinstantiate`]), given
/// - `fresh`: a new instance;
/// - `file`: the file, as the model should read it first;
/// - `run`: a run of an instance on `file` (setting the parameter that names it), the bits
///   of what it outputs;
/// - `loads`: how many times the model made its value from the file ([`FileCache::loads`]);
/// - `rewrite`: rewrites `file` in place with contents that run differently.
///
/// It asserts that the first run reads the file once; that after fmi2Reset the instance is a
/// fresh one (the same serialised state) and reruns bit for bit without reading the file
/// again; and that after another reset and `rewrite` it reads the file again, runs
/// differently, and as a fresh instance does on the rewritten file. Returns the first run
/// and the run after the rewrite.
///
/// [`FileCache::loads`]: crate::kept::FileCache::loads
pub fn check_reset_keeps_file<M: FmuModel>(
    fresh: impl Fn() -> Instance<M>,
    file: &Path,
    run: impl Fn(&mut Instance<M>, &Path) -> Vec<u64>,
    loads: impl Fn(&M) -> u32,
    rewrite: impl FnOnce(&Path),
) -> (Vec<u64>, Vec<u64>) {
    let mut i = fresh();
    let first = run(&mut i, file);
    assert_eq!(loads(i.model()), 1);
    i.reset().expect("fmi2Reset");
    assert_eq!(serialised(&i), serialised(&fresh()));
    assert_eq!(run(&mut i, file), first);
    assert_eq!(loads(i.model()), 1, "parsed again though unchanged");

    i.reset().expect("fmi2Reset");
    rewrite(file);
    let other = run(&mut i, file);
    assert_eq!(loads(i.model()), 2);
    assert_ne!(other, first);
    assert_eq!(other, run(&mut fresh(), file));
    (first, other)
}
