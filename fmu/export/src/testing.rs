//! Helpers for the adapters' own tests (each adapter crate's unit tests drive its model
//! through [`Instance`], as an importer does): the value reference of a variable by name, an
//! instance made as fmi2Instantiate makes it, its serialised FMU state.

use std::path::PathBuf;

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
