//! The layout of a serialised FMU state, derived from the state's type.
//!
//! fmi2SerializeFMUstate writes a model's state with postcard, which is not self-describing:
//! the bytes are the fields' values in declaration order, with no names and no types. Bytes
//! written by a binary whose state type had other fields, in another order or of other types
//! (the adapter's struct, or any type nested in it from `control` or `dynamics`) can decode
//! without an error into a different state, or fail deep inside postcard with a message that
//! names nothing useful. The GUID does not help: it is derived from the variable table, and
//! a state's layout can change while the table stays the same.
//!
//! So the serialised header carries a **layout tag**: a hash of the *shape* of the state type
//! (the layer's [`crate::instance::Snapshot`] with the model in it), and
//! fmi2DeSerializeFMUstate refuses bytes whose tag is not this binary's.
//!
//! Why a tag derived from the type, rather than a version number each model declares: a
//! number is correct only while every author of every type nested in a state remembers to
//! bump it, including the authors of `control` and `dynamics` types who need not know that
//! their type is part of an FMU's state; a field dropped without a bump is exactly what it
//! would miss. The shape is traced from the type's serde `Deserialize` implementation, the
//! same code that decodes the bytes, by a deserializer that records what it is asked for
//! instead of reading anything ([`describe`]): every struct with its field names in order,
//! every enum with all its variants, every sequence, map, option, tuple length and
//! primitive type. What postcard would read differently changes the tag, with no one having
//! to remember anything; there is no second list of fields to keep in step.
//!
//! What it does not see: a field whose meaning or unit changes while its name and type stay
//! the same (rename the field with it); fields marked `#[serde(skip)]` (they are not in the
//! state either). It is conservative the other way: renaming a field or a type refuses older
//! states although postcard's bytes would be the same.
//!
//! A state type must be traceable: no `deserialize_any` (postcard cannot decode it either:
//! no `#[serde(flatten)]` or untagged enums), no recursion but through an enum with a
//! variant that ends it (an `Option` is always traced as `Some`, a sequence with one
//! element, so a type that contains itself through them has no end), and a conversion
//! (`#[serde(from = ...)]`) must not panic on zeros, empty strings and one-element
//! sequences. The test `export_fmu!` adds to every FMU crate checks that its state traces.
//!
//! Why not the `serde-reflection` crate (0.6), which traces serde types into a registry of
//! formats: it scans the variants of the traced type itself only when that type is an enum.
//! A state is a struct ([`crate::instance::Snapshot`]) whose enums sit inside it, so
//! `trace_type::<Snapshot<M>>()` leaves its `registry()` at `MissingVariants` for every FMU
//! (the layer's `State` and e.g. the safety filter's `Mode`, `Status`, `StepRule`, ...).
//! The crate's remedy is tracing each enum type on its own, which means a hand-kept list of
//! the enums in each state, `control` and `dynamics` types among them: the second list this
//! module exists to avoid. Driving its passes from outside (`trace_type_once` again while
//! `check_incomplete_enum` reports an enum) does not help: it explores the content of an
//! `Option` or a sequence once, so an enum reached only through one (the reference model's
//! `Integrator`, the policy's `Activation`) keeps its first variant alone, the registry
//! reports no error, and a changed later variant leaves the tag as it was.
//! It also keys structs by their bare name, so two different types of one name (a `Config`
//! in two crates) fail the trace until one of them is renamed. The test
//! `every_variant_of_an_enum_behind_an_option_or_a_sequence_is_in_the_tag` holds this tracer
//! to what that one misses.
//!
//! Cost: one pass over the type per variant of its largest enum (the layer's `State` has
//! 8), each running the type's conversions; the layer traces each model once per process,
//! at its first serialisation (for the reference FMU, whose conversion recomputes its
//! outputs, about 1 ms in a release build; for the others under 0.1 ms).

use serde::de::{
    self, DeserializeOwned, DeserializeSeed, EnumAccess, IntoDeserializer, MapAccess, SeqAccess,
    VariantAccess, Visitor,
};
use std::collections::BTreeMap;
use std::fmt;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// How deep a shape may nest before the type is taken to contain itself.
const MAX_DEPTH: usize = 128;

/// How many passes the tracer makes at the most (one per variant still to be seen).
const MAX_PASSES: usize = 10_000;

/// Names the UUID namespace of layout tags; changing it changes every tag.
const TAG_NAMESPACE_URL: &str = "urn:yawguard:fmu-export:state-layout:v1";

/// The shape of one value, as the type's `Deserialize` asks for it.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Prim(&'static str),
    Option(Box<Node>),
    UnitStruct(&'static str),
    Newtype(&'static str, Box<Node>),
    Seq(Box<Node>),
    Tuple(Vec<Node>),
    TupleStruct(&'static str, Vec<Node>),
    Map(Box<Node>, Box<Node>),
    Struct(&'static str, Vec<(&'static str, Node)>),
    /// An enum, by name: its variants are rendered once, from [`Enum`].
    Enum(&'static str),
}

/// What the passes have learnt about one enum.
struct Enum {
    variants: &'static [&'static str],
    /// The shape of each variant's content once traced: unit, newtype, tuple or struct.
    shapes: Vec<Option<Node>>,
    /// Variants being traced right now (further up the stack).
    pending: Vec<bool>,
}

#[derive(Default)]
struct Ctx {
    /// The shapes of the values traced so far, innermost last: each `deserialize_*` pushes
    /// exactly one.
    nodes: Vec<Node>,
    enums: BTreeMap<&'static str, Enum>,
    depth: usize,
    /// A variant was traced for the first time in this pass.
    progress: bool,
}

impl Ctx {
    /// Whether `name`'s variants, or those of an enum one of them contains, are not all
    /// traced yet (`seen`: the enums already looked at).
    fn leads_to_unseen(&self, name: &str, seen: &mut Vec<String>) -> bool {
        let Some(e) = self.enums.get(name) else {
            return false;
        };
        if seen.iter().any(|s| s == name) {
            return false;
        }
        seen.push(name.to_string());
        e.shapes.iter().any(|s| match s {
            None => true,
            Some(n) => self.node_leads_to_unseen(n, seen),
        })
    }

    fn node_leads_to_unseen(&self, n: &Node, seen: &mut Vec<String>) -> bool {
        match n {
            Node::Prim(_) | Node::UnitStruct(_) => false,
            Node::Option(x) | Node::Newtype(_, x) | Node::Seq(x) => {
                self.node_leads_to_unseen(x, seen)
            }
            Node::Map(k, v) => {
                self.node_leads_to_unseen(k, seen) || self.node_leads_to_unseen(v, seen)
            }
            Node::Tuple(xs) | Node::TupleStruct(_, xs) => {
                xs.iter().any(|x| self.node_leads_to_unseen(x, seen))
            }
            Node::Struct(_, fs) => fs.iter().any(|(_, x)| self.node_leads_to_unseen(x, seen)),
            Node::Enum(name) => self.leads_to_unseen(name, seen),
        }
    }

    /// The variant to trace at this visit of enum `name`: one never traced (and not being
    /// traced further up), else one that leads to an enum with variants not traced yet,
    /// else the first traced one.
    fn pick(
        &mut self,
        name: &'static str,
        variants: &'static [&'static str],
    ) -> Result<u32, Error> {
        if variants.is_empty() {
            return Err(Error(format!(
                "enum {name} has no variants: no value of it can be in a state"
            )));
        }
        let e = self.enums.entry(name).or_insert_with(|| Enum {
            variants,
            shapes: vec![None; variants.len()],
            pending: vec![false; variants.len()],
        });
        if e.variants != variants {
            return Err(Error(format!(
                "two enums named {name} with different variants ({} and {}): give them \
                 distinct names",
                e.variants.join("|"),
                variants.join("|")
            )));
        }
        if let Some(i) = (0..variants.len()).find(|&i| e.shapes[i].is_none() && !e.pending[i]) {
            return Ok(i as u32);
        }
        let e = &self.enums[name];
        let done: Vec<(usize, &Node)> = e
            .shapes
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.as_ref().map(|n| (i, n)))
            .collect();
        let Some(&(first, _)) = done.first() else {
            return Err(Error(format!(
                "enum {name} contains itself in every variant: the type cannot be traced"
            )));
        };
        let lead = done.iter().find_map(|&(i, n)| {
            let mut seen = vec![name.to_string()];
            self.node_leads_to_unseen(n, &mut seen).then_some(i)
        });
        Ok(lead.unwrap_or(first) as u32)
    }
}

/// Why a type cannot be traced.
#[derive(Debug)]
struct Error(String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl de::Error for Error {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Error(msg.to_string())
    }
}

/// The deserializer that records instead of reading.
struct Tracer<'a> {
    ctx: &'a mut Ctx,
}

impl Tracer<'_> {
    fn enter(&mut self) -> Result<usize, Error> {
        self.ctx.depth += 1;
        if self.ctx.depth > MAX_DEPTH {
            return Err(Error(format!(
                "the shape nests deeper than {MAX_DEPTH} levels: the type contains itself"
            )));
        }
        Ok(self.ctx.nodes.len())
    }

    /// The nodes pushed since `base`, taken off the stack.
    fn leave(&mut self, base: usize) -> Vec<Node> {
        self.ctx.depth -= 1;
        self.ctx.nodes.split_off(base)
    }

    fn one(&mut self, base: usize, what: &str) -> Result<Node, Error> {
        let mut v = self.leave(base);
        match (v.pop(), v.is_empty()) {
            (Some(n), true) => Ok(n),
            _ => Err(Error(format!(
                "{what}: the type's Deserialize did not read exactly one value"
            ))),
        }
    }

    fn prim(self, name: &'static str) {
        self.ctx.nodes.push(Node::Prim(name));
    }
}

/// Gives `len` elements (or fewer, if the visitor stops), each traced.
struct Seq<'a> {
    ctx: &'a mut Ctx,
    left: usize,
}

impl<'de> SeqAccess<'de> for Seq<'_> {
    type Error = Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Error> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(Tracer { ctx: self.ctx }).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

/// Gives one entry, key and value traced.
struct Map<'a> {
    ctx: &'a mut Ctx,
    left: bool,
}

impl<'de> MapAccess<'de> for Map<'_> {
    type Error = Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Error> {
        if !self.left {
            return Ok(None);
        }
        self.left = false;
        seed.deserialize(Tracer { ctx: self.ctx }).map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        seed.deserialize(Tracer { ctx: self.ctx })
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left as usize)
    }
}

/// The variant chosen by [`Ctx::pick`]; its content pushes one node.
struct Variant<'a> {
    ctx: &'a mut Ctx,
    index: u32,
}

impl<'de, 'a> EnumAccess<'de> for Variant<'a> {
    type Error = Error;
    type Variant = Variant<'a>;
    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, Self), Error> {
        let d: de::value::U32Deserializer<Error> = self.index.into_deserializer();
        Ok((seed.deserialize(d)?, self))
    }
}

impl<'de> VariantAccess<'de> for Variant<'_> {
    type Error = Error;
    fn unit_variant(self) -> Result<(), Error> {
        self.ctx.nodes.push(Node::Prim("unit"));
        Ok(())
    }
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, Error> {
        let mut t = Tracer { ctx: self.ctx };
        let base = t.enter()?;
        let v = seed.deserialize(Tracer { ctx: t.ctx })?;
        let n = t.one(base, "newtype variant")?;
        t.ctx.nodes.push(Node::Newtype("", Box::new(n)));
        Ok(v)
    }
    fn tuple_variant<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, Error> {
        let mut t = Tracer { ctx: self.ctx };
        let base = t.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: t.ctx,
            left: len,
        })?;
        let xs = t.leave(base);
        t.ctx.nodes.push(Node::Tuple(xs));
        Ok(v)
    }
    fn struct_variant<V: Visitor<'de>>(
        self,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Error> {
        let mut t = Tracer { ctx: self.ctx };
        let base = t.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: t.ctx,
            left: fields.len(),
        })?;
        let xs = t.leave(base);
        t.ctx
            .nodes
            .push(Node::Struct("", fields.iter().copied().zip(xs).collect()));
        Ok(v)
    }
}

macro_rules! primitives {
    ($($method:ident $visit:ident $value:expr, $name:literal;)*) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
                let v = visitor.$visit($value)?;
                self.prim($name);
                Ok(v)
            }
        )*
    };
}

impl<'de> de::Deserializer<'de> for Tracer<'_> {
    type Error = Error;

    /// As postcard: types that read differently for humans take their compact form.
    fn is_human_readable(&self) -> bool {
        false
    }

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, Error> {
        Err(Error(
            "the type asks a self-describing format what comes next (deserialize_any: \
             #[serde(flatten)], an untagged enum, ...), which postcard cannot decode either"
                .into(),
        ))
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        self.deserialize_any(visitor)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        self.deserialize_any(visitor)
    }

    primitives! {
        deserialize_bool visit_bool false, "bool";
        deserialize_i8 visit_i8 0, "i8";
        deserialize_i16 visit_i16 0, "i16";
        deserialize_i32 visit_i32 0, "i32";
        deserialize_i64 visit_i64 0, "i64";
        deserialize_i128 visit_i128 0, "i128";
        deserialize_u8 visit_u8 0, "u8";
        deserialize_u16 visit_u16 0, "u16";
        deserialize_u32 visit_u32 0, "u32";
        deserialize_u64 visit_u64 0, "u64";
        deserialize_u128 visit_u128 0, "u128";
        deserialize_f32 visit_f32 0.0, "f32";
        deserialize_f64 visit_f64 0.0, "f64";
        deserialize_char visit_char '0', "char";
        deserialize_str visit_str "", "str";
        deserialize_string visit_str "", "str";
        deserialize_bytes visit_bytes &[], "bytes";
        deserialize_byte_buf visit_bytes &[], "bytes";
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        let v = visitor.visit_unit()?;
        self.prim("unit");
        Ok(v)
    }

    fn deserialize_option<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_some(Tracer { ctx: self.ctx })?;
        let n = self.one(base, "option")?;
        self.ctx.nodes.push(Node::Option(Box::new(n)));
        Ok(v)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Error> {
        let v = visitor.visit_unit()?;
        self.ctx.nodes.push(Node::UnitStruct(name));
        Ok(v)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_newtype_struct(Tracer { ctx: self.ctx })?;
        let n = self.one(base, name)?;
        self.ctx.nodes.push(Node::Newtype(name, Box::new(n)));
        Ok(v)
    }

    fn deserialize_seq<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: self.ctx,
            left: 1,
        })?;
        let n = self.one(base, "sequence")?;
        self.ctx.nodes.push(Node::Seq(Box::new(n)));
        Ok(v)
    }

    fn deserialize_tuple<V: Visitor<'de>>(
        mut self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: self.ctx,
            left: len,
        })?;
        let xs = self.leave(base);
        self.ctx.nodes.push(Node::Tuple(xs));
        Ok(v)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: self.ctx,
            left: len,
        })?;
        let xs = self.leave(base);
        self.ctx.nodes.push(Node::TupleStruct(name, xs));
        Ok(v)
    }

    fn deserialize_map<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_map(Map {
            ctx: self.ctx,
            left: true,
        })?;
        let mut kv = self.leave(base);
        match (kv.pop(), kv.pop(), kv.is_empty()) {
            (Some(v_), Some(k), true) => {
                self.ctx.nodes.push(Node::Map(Box::new(k), Box::new(v_)));
                Ok(v)
            }
            _ => Err(Error(
                "map: the type's Deserialize did not read one key and one value".into(),
            )),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Error> {
        let base = self.enter()?;
        let v = visitor.visit_seq(Seq {
            ctx: self.ctx,
            left: fields.len(),
        })?;
        let xs = self.leave(base);
        if xs.len() != fields.len() {
            return Err(Error(format!(
                "struct {name}: {} fields declared, {} read",
                fields.len(),
                xs.len()
            )));
        }
        self.ctx
            .nodes
            .push(Node::Struct(name, fields.iter().copied().zip(xs).collect()));
        Ok(v)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Error> {
        let index = self.ctx.pick(name, variants)?;
        let i = index as usize;
        let base = self.enter()?;
        self.ctx.enums.get_mut(name).expect("picked").pending[i] = true;
        let r = visitor.visit_enum(Variant {
            ctx: self.ctx,
            index,
        });
        self.ctx.enums.get_mut(name).expect("picked").pending[i] = false;
        let v = r?;
        let n = self.one(base, name)?;
        let e = self.ctx.enums.get_mut(name).expect("picked");
        match &e.shapes[i] {
            None => {
                e.shapes[i] = Some(n);
                self.ctx.progress = true;
            }
            Some(was) if *was != n => {
                return Err(Error(format!(
                    "two enums named {name} whose variant {} holds different types: give them \
                     distinct names",
                    variants[i]
                )))
            }
            Some(_) => {}
        }
        self.ctx.nodes.push(Node::Enum(name));
        Ok(v)
    }
}

fn render(n: &Node, out: &mut String) {
    // equal elements (an array; `[T; N]` and `(T, T)` read alike) as array(x;n)
    let list = |xs: &[Node], out: &mut String| {
        if xs.len() > 1 && xs.iter().all(|x| x == &xs[0]) {
            out.push_str("array(");
            render(&xs[0], out);
            out.push_str(&format!(";{})", xs.len()));
        } else {
            out.push_str("tuple(");
            for (k, x) in xs.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                render(x, out);
            }
            out.push(')');
        }
    };
    match n {
        Node::Prim(p) => out.push_str(p),
        Node::Option(x) => {
            out.push_str("option(");
            render(x, out);
            out.push(')');
        }
        Node::UnitStruct(name) => out.push_str(&format!("unit_struct {name}")),
        Node::Newtype(name, x) => {
            out.push_str(&format!("newtype {name}("));
            render(x, out);
            out.push(')');
        }
        Node::Seq(x) => {
            out.push_str("seq(");
            render(x, out);
            out.push(')');
        }
        Node::Tuple(xs) => list(xs, out),
        Node::TupleStruct(name, xs) => {
            out.push_str(&format!("tuple_struct {name} "));
            list(xs, out);
        }
        Node::Map(k, v) => {
            out.push_str("map(");
            render(k, out);
            out.push(',');
            render(v, out);
            out.push(')');
        }
        Node::Struct(name, fields) => {
            out.push_str(&format!("struct {name}{{"));
            for (k, (f, x)) in fields.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                out.push_str(f);
                out.push(':');
                render(x, out);
            }
            out.push('}');
        }
        Node::Enum(name) => out.push_str(&format!("enum {name}")),
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// The shape of `T` as its serde `Deserialize` reads it, as canonical text: the top-level
/// shape on the first line, then one line per enum (`enum Name{Variant:content,...}`, by
/// name). Equal text means postcard reads the same sequence of fields and types; the error
/// says why a type cannot be traced.
pub fn describe<T: DeserializeOwned>() -> Result<String, String> {
    let mut ctx = Ctx::default();
    let mut passes = 0;
    let root = loop {
        passes += 1;
        ctx.nodes.clear();
        ctx.depth = 0;
        ctx.progress = false;
        let r = catch_unwind(AssertUnwindSafe(|| {
            T::deserialize(Tracer { ctx: &mut ctx })
        }));
        match r {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(format!("the state type cannot be traced: {e}")),
            Err(p) => {
                return Err(format!(
                    "the state type's Deserialize panicked on traced values: {}",
                    panic_text(&*p)
                ))
            }
        }
        let root = match (ctx.nodes.pop(), ctx.nodes.is_empty()) {
            (Some(n), true) => n,
            _ => return Err("the state type did not read exactly one value".into()),
        };
        let complete = ctx
            .enums
            .values()
            .all(|e| e.shapes.iter().all(Option::is_some));
        if complete {
            break root;
        }
        if !ctx.progress || passes >= MAX_PASSES {
            let open: Vec<&str> = ctx
                .enums
                .iter()
                .filter(|(_, e)| e.shapes.iter().any(Option::is_none))
                .map(|(n, _)| *n)
                .collect();
            return Err(format!(
                "the variants of enum {} cannot all be reached",
                open.join(", ")
            ));
        }
    };
    let mut text = String::new();
    render(&root, &mut text);
    for (name, e) in &ctx.enums {
        text.push_str(&format!("\nenum {name}{{"));
        for (k, (v, shape)) in e.variants.iter().zip(&e.shapes).enumerate() {
            if k > 0 {
                text.push(',');
            }
            text.push_str(v);
            text.push(':');
            render(shape.as_ref().expect("complete"), &mut text);
        }
        text.push('}');
    }
    Ok(text)
}

/// The layout tag of `T`: a name-based UUID (SHA-1, version 5) of [`describe`]'s text, so
/// that it is the same for the same shape in every build, on every Rust version.
pub fn tag<T: DeserializeOwned>() -> Result<[u8; 16], String> {
    let text = describe::<T>()?;
    let ns = uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_URL, TAG_NAMESPACE_URL.as_bytes());
    Ok(*uuid::Uuid::new_v5(&ns, text.as_bytes()).as_bytes())
}

/// A tag as text, for messages.
pub fn tag_hex(tag: &[u8; 16]) -> String {
    uuid::Uuid::from_bytes(*tag).hyphenated().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use std::collections::HashMap;

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct A {
        x: f64,
        n: Vec<u32>,
        o: Option<String>,
        t: [f64; 3],
        p: (u8, f32),
        m: HashMap<String, i32>,
        e: E,
        #[serde(skip)]
        skipped: Vec<Vec<u8>>,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    enum E {
        Off,
        Lag(f64),
        Line { dead: u32, lag: f64 },
        Nested(Inner),
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    enum Inner {
        One(bool),
        Two(i8, i8),
    }

    #[test]
    fn every_field_and_every_variant_nested_or_not_is_described() {
        let text = describe::<A>().unwrap();
        assert_eq!(
            text,
            "struct A{x:f64,n:seq(u32),o:option(str),t:array(f64;3),p:tuple(u8,f32),m:map(str,i32),e:enum E}\n\
             enum E{Off:unit,Lag:newtype (f64),Line:struct {dead:u32,lag:f64},Nested:newtype \
             (enum Inner)}\n\
             enum Inner{One:newtype (bool),Two:array(i8;2)}"
        );
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct Swapped {
        b: f64,
        a: f64,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct Ordered {
        a: f64,
        b: f64,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct Recursive {
        next: Option<Box<Recursive>>,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct Flat {
        #[serde(flatten)]
        inner: Ordered,
    }

    /// Two versions of a type from another crate nested in a state, and of an enum in it.
    mod v1 {
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Outer {
            pub inner: Inner,
            pub mode: Mode,
        }
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Inner {
            pub a: f64,
        }
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub enum Mode {
            A,
            B,
        }
    }

    mod v2_field {
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Outer {
            pub inner: Inner,
            pub mode: super::v1::Mode,
        }
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Inner {
            pub a: f64,
            pub b: f64,
        }
    }

    mod v2_variant {
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Outer {
            pub inner: super::v1::Inner,
            pub mode: Mode,
        }
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub enum Mode {
            A,
            B,
            C,
        }
    }

    mod v2_skipped {
        #[allow(dead_code)]
        #[derive(serde::Deserialize)]
        pub struct Outer {
            pub inner: super::v1::Inner,
            pub mode: super::v1::Mode,
            #[serde(skip)]
            pub cache: Vec<f64>,
        }
    }

    #[test]
    fn a_change_deep_inside_changes_the_tag_and_a_skipped_field_does_not() {
        let t = tag::<v1::Outer>().unwrap();
        assert_ne!(tag::<v2_field::Outer>().unwrap(), t);
        assert_ne!(tag::<v2_variant::Outer>().unwrap(), t);
        assert_eq!(tag::<v2_skipped::Outer>().unwrap(), t);
    }

    /// Two builds of a state whose enums are reached only through an `Option` and a
    /// sequence (as the reference model's integrator is, inside `Option<SavedReference>`),
    /// differing only in the last variant of one of them.
    mod behind {
        pub mod old {
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub struct Outer {
                pub kept: Option<Saved>,
                pub list: Vec<Act>,
            }
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub struct Saved {
                pub scheme: Scheme,
            }
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub enum Scheme {
                Ab2,
                Heun,
                Rk4,
            }
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub enum Act {
                Tanh,
                Relu,
            }
        }
        pub mod new {
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub struct Outer {
                pub kept: Option<Saved>,
                pub list: Vec<super::old::Act>,
            }
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub struct Saved {
                pub scheme: Scheme,
            }
            #[allow(dead_code)]
            #[derive(serde::Deserialize)]
            pub enum Scheme {
                Ab2,
                Heun,
                Rk4(u8),
            }
        }
    }

    #[test]
    fn every_variant_of_an_enum_behind_an_option_or_a_sequence_is_in_the_tag() {
        assert_eq!(
            describe::<behind::old::Outer>().unwrap(),
            "struct Outer{kept:option(struct Saved{scheme:enum Scheme}),list:seq(enum Act)}\n\
             enum Act{Tanh:unit,Relu:unit}\n\
             enum Scheme{Ab2:unit,Heun:unit,Rk4:unit}"
        );
        assert_ne!(
            tag::<behind::old::Outer>().unwrap(),
            tag::<behind::new::Outer>().unwrap()
        );
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    enum Expr {
        Lit(f64),
        Neg(Box<Expr>),
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(from = "Raw")]
    struct Checked(f64);

    #[derive(Deserialize)]
    struct Raw {
        x: f64,
    }

    impl From<Raw> for Checked {
        fn from(r: Raw) -> Self {
            assert!(r.x != 0.0, "x must not be zero");
            Checked(r.x)
        }
    }

    #[test]
    fn an_enum_that_contains_itself_in_one_variant_is_traced_a_panic_is_an_error() {
        assert_eq!(
            describe::<Expr>().unwrap(),
            "enum Expr\nenum Expr{Lit:newtype (f64),Neg:newtype (enum Expr)}"
        );
        let e = describe::<Checked>().unwrap_err();
        assert!(
            e.contains("panicked") && e.contains("x must not be zero"),
            "{e}"
        );
    }

    #[test]
    fn reordered_fields_change_the_tag_and_untraceable_types_are_named() {
        assert_ne!(tag::<Swapped>().unwrap(), tag::<Ordered>().unwrap());
        assert_eq!(tag::<Ordered>().unwrap(), tag::<Ordered>().unwrap());
        let e = describe::<Recursive>().unwrap_err();
        assert!(e.contains("contains itself"), "{e}");
        let e = describe::<Flat>().unwrap_err();
        assert!(e.contains("deserialize_any"), "{e}");
    }
}
