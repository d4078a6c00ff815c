//! `cargo run --release -p packaging [-- --out DIR] [--only ID]...`: builds every FMU crate
//! (the cdylib crates under fmu/) in release mode and writes `DIR/<modelIdentifier>.fmu`
//! (default DIR = dist/) with modelDescription.xml and documentation/index.html taken from
//! the binary itself, `binaries/linux64/<modelIdentifier>.so`, and resources/: the crate's
//! resources/ folder if it has one, plus the files the binary generates
//! (`FmuModel::generated_resources`, e.g. the safety filter's parameter file). Archives are deterministic: fixed timestamps, sorted entries, so
//! building twice gives byte-identical files.

use anyhow::{anyhow, bail, Context, Result};
use std::ffi::{c_char, CStr};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use zip::write::SimpleFileOptions;

/// One FMU crate found in the workspace.
struct FmuCrate {
    package: String,
    lib_name: String,
    dir: PathBuf,
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

/// The cdylib crates under `<workspace>/fmu/` and the target directory, from cargo metadata.
fn discover(workspace: &Path) -> Result<(Vec<FmuCrate>, PathBuf)> {
    let out = Command::new(cargo())
        .args(["metadata", "--format-version", "1", "--no-deps"])
        .current_dir(workspace)
        .output()
        .context("running cargo metadata")?;
    if !out.status.success() {
        bail!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let target_dir = PathBuf::from(
        meta["target_directory"]
            .as_str()
            .ok_or_else(|| anyhow!("cargo metadata has no target_directory"))?,
    );
    let fmu_root = workspace.join("fmu");
    let mut crates = Vec::new();
    for p in meta["packages"].as_array().into_iter().flatten() {
        let manifest = PathBuf::from(p["manifest_path"].as_str().unwrap_or_default());
        let dir = manifest.parent().map(Path::to_path_buf).unwrap_or_default();
        if !dir.starts_with(&fmu_root) {
            continue;
        }
        for t in p["targets"].as_array().into_iter().flatten() {
            let is_cdylib = t["crate_types"]
                .as_array()
                .is_some_and(|a| a.iter().any(|k| k == "cdylib"));
            if is_cdylib {
                crates.push(FmuCrate {
                    package: p["name"].as_str().unwrap_or_default().to_string(),
                    lib_name: t["name"].as_str().unwrap_or_default().replace('-', "_"),
                    dir: dir.clone(),
                });
            }
        }
    }
    crates.sort_by(|a, b| a.lib_name.cmp(&b.lib_name));
    Ok((crates, target_dir))
}

/// Calls one of the binary's `yawguard_*` text functions.
fn call_text(lib: &libloading::Library, symbol: &[u8], so: &Path) -> Result<String> {
    // SAFETY: the symbol is one export_fmu! defines, `extern "C" fn() -> *const c_char`
    // returning a NUL-terminated string that lives as long as the library.
    let text = unsafe {
        let f: libloading::Symbol<unsafe extern "C" fn() -> *const c_char> =
            lib.get(symbol).with_context(|| {
                format!(
                    "{} does not export {} (is it built with fmu_export::export_fmu!?)",
                    so.display(),
                    String::from_utf8_lossy(symbol)
                )
            })?;
        let p = f();
        if p.is_null() {
            bail!("{} returned NULL", String::from_utf8_lossy(symbol));
        }
        CStr::from_ptr(p).to_string_lossy().into_owned()
    };
    if let Some(m) = text.strip_prefix("error: ") {
        bail!("{}: {m}", so.display());
    }
    Ok(text)
}

/// Files of `resources/` below `dir`, sorted, as (path in archive, path on disk).
fn resource_files(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    let root = dir.join("resources");
    if !root.is_dir() {
        return Ok(out);
    }
    let mut stack = vec![root.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(&root)?.to_string_lossy().replace('\\', "/");
                out.push((format!("resources/{rel}"), p));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The generated resources (`yawguard_generated_resources`: JSON `[[path, contents], ...]`)
/// as (path in archive, contents); a path must be relative and stay inside resources/.
fn generated_resources(json: &str, package: &str) -> Result<Vec<(String, String)>> {
    let files: Vec<(String, String)> = serde_json::from_str(json)
        .with_context(|| format!("crate {package}: generated resources are not valid JSON"))?;
    let mut out = Vec::new();
    for (path, text) in files {
        let bad = path.is_empty()
            || path.starts_with('/')
            || path.contains('\\')
            || path
                .split('/')
                .any(|c| c.is_empty() || c == "." || c == "..");
        if bad {
            bail!("crate {package}: generated resource path '{path}' must be relative, inside resources/");
        }
        out.push((format!("resources/{path}"), text));
    }
    Ok(out)
}

/// Writes one archive deterministically (fixed timestamps and permissions, given order).
fn write_fmu(path: &Path, entries: &[(String, Vec<u8>, u32)]) -> Result<()> {
    let tmp = path.with_extension("fmu.tmp");
    {
        let file =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        for (name, data, mode) in entries {
            let opts = SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated)
                .last_modified_time(zip::DateTime::default())
                .unix_permissions(*mode);
            zip.start_file(name.as_str(), opts)?;
            zip.write_all(data)?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn package(c: &FmuCrate, target_dir: &Path, out_dir: &Path) -> Result<PathBuf> {
    let so = target_dir
        .join("release")
        .join(format!("lib{}.so", c.lib_name));
    // SAFETY: loading our own freshly built FMU library; it runs no initialisers beyond Rust's.
    let lib = unsafe { libloading::Library::new(&so) }
        .with_context(|| format!("loading {}", so.display()))?;
    let xml = call_text(&lib, b"yawguard_model_description_xml", &so)?;
    let html = call_text(&lib, b"yawguard_documentation_html", &so)?;
    let generated = call_text(&lib, b"yawguard_generated_resources", &so)?;
    drop(lib);
    let needle = format!("modelIdentifier=\"{}\"", c.lib_name);
    if !xml.contains(&needle) {
        bail!(
            "crate {}: its library is lib{}.so but its modelDescription declares another \
             modelIdentifier; they must agree (name the [lib] after the model identifier)",
            c.package,
            c.lib_name
        );
    }
    let binary = std::fs::read(&so).with_context(|| format!("reading {}", so.display()))?;
    let mut entries = vec![
        ("modelDescription.xml".to_string(), xml.into_bytes(), 0o644),
        (format!("binaries/linux64/{}.so", c.lib_name), binary, 0o755),
        (
            "documentation/index.html".to_string(),
            html.into_bytes(),
            0o644,
        ),
    ];
    for (name, p) in resource_files(&c.dir)? {
        let data = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
        entries.push((name, data, 0o644));
    }
    for (name, text) in generated_resources(&generated, &c.package)? {
        if entries.iter().any(|(n, _, _)| *n == name) {
            bail!(
                "crate {}: {name} is both a file in its resources/ folder and a generated \
                 resource; keep one",
                c.package
            );
        }
        entries.push((name, text.into_bytes(), 0o644));
    }
    entries[3..].sort_by(|a, b| a.0.cmp(&b.0));
    let path = out_dir.join(format!("{}.fmu", c.lib_name));
    write_fmu(&path, &entries)?;
    Ok(path)
}

fn main() -> Result<()> {
    let mut out_dir: Option<PathBuf> = None;
    let mut only: Vec<String> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => {
                out_dir = Some(
                    args.next()
                        .ok_or_else(|| anyhow!("--out needs a directory"))?
                        .into(),
                )
            }
            "--only" => only.push(
                args.next()
                    .ok_or_else(|| anyhow!("--only needs a model identifier"))?,
            ),
            "-h" | "--help" => {
                println!("usage: cargo run --release -p packaging [-- --out DIR] [--only MODEL_IDENTIFIER]...");
                return Ok(());
            }
            other => bail!("unknown argument '{other}' (try --help)"),
        }
    }
    let workspace = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .ok_or_else(|| anyhow!("packaging crate has no parent directory"))?
        .to_path_buf();
    let out_dir = out_dir.unwrap_or_else(|| workspace.join("dist"));
    let (mut crates, target_dir) = discover(&workspace)?;
    if !only.is_empty() {
        for o in &only {
            if !crates.iter().any(|c| &c.lib_name == o) {
                bail!(
                    "--only {o}: no FMU crate with that model identifier (have: {})",
                    crates
                        .iter()
                        .map(|c| c.lib_name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        crates.retain(|c| only.contains(&c.lib_name));
    }
    if crates.is_empty() {
        bail!(
            "no FMU crates (cdylib) found under {}",
            workspace.join("fmu").display()
        );
    }
    let mut cmd = Command::new(cargo());
    cmd.args(["build", "--release"]).current_dir(&workspace);
    for c in &crates {
        cmd.args(["-p", &c.package]);
    }
    let status = cmd.status().context("running cargo build")?;
    if !status.success() {
        bail!("cargo build of the FMU crates failed");
    }
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    for c in &crates {
        let p = package(c, &target_dir, &out_dir)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
