//! Values made from files, kept with the bytes they were made from. An adapter that reads a
//! file a parameter names keeps the parsed value in a [`FileCache`] across its
//! initialisations and across fmi2Reset ([`crate::FmuModel::reinstantiate`]), and uses it
//! again only while every file it was made from still reads the same, byte for byte: a kept
//! value is always the one a fresh read would give, whatever happened to the file (rewritten
//! within the file system's timestamp granularity, replaced, removed) in between.
//!
//! The check reads each file again and compares its bytes: for the small files of our FMUs
//! (tens of kB) that costs far less than parsing them, and unlike a modification time it
//! cannot be fooled.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What reading one file gave: its bytes, or the text of the error.
type Outcome = Result<Vec<u8>, String>;

fn read_file(path: &Path) -> (io::Result<Vec<u8>>, Outcome) {
    let r = std::fs::read(path);
    let outcome = match &r {
        Ok(b) => Ok(b.clone()),
        Err(e) => Err(e.to_string()),
    };
    (r, outcome)
}

/// The files a load read, each with what reading it gave, in order. A load reads its files
/// only through [`Reads::read`] or [`Reads::read_to_string`], so that what it made can be
/// checked against them later.
#[derive(Default)]
pub struct Reads {
    files: Vec<(PathBuf, Outcome)>,
}

impl Reads {
    /// Reads a whole file, as `std::fs::read`, and records what it gave.
    pub fn read(&mut self, path: &Path) -> io::Result<Vec<u8>> {
        let (r, outcome) = read_file(path);
        self.files.push((path.to_path_buf(), outcome));
        r
    }

    /// Reads a whole file as UTF-8 text, as `std::fs::read_to_string` (same error for text
    /// that is not UTF-8), and records what it gave.
    pub fn read_to_string(&mut self, path: &Path) -> io::Result<String> {
        String::from_utf8(self.read(path)?).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                "stream did not contain valid UTF-8",
            )
        })
    }
}

/// The kept value, the key it was made for and the files it was made from.
struct Kept<K, T> {
    key: K,
    files: Vec<(PathBuf, Outcome)>,
    value: T,
}

/// One value made from files, kept for the key and the file contents it was made from.
///
/// Cloning shares the kept value (fmi2GetFMUstate clones the model); a model keeps its cache
/// out of its serialised state (`#[serde(skip)]`: a deserialised state starts with an empty
/// one).
pub struct FileCache<K, T> {
    kept: Option<Arc<Kept<K, T>>>,
    /// How many times a value was made (not taken from the cache), for tests.
    loads: u32,
}

impl<K, T> Default for FileCache<K, T> {
    fn default() -> Self {
        FileCache {
            kept: None,
            loads: 0,
        }
    }
}

impl<K, T> Clone for FileCache<K, T> {
    fn clone(&self) -> Self {
        FileCache {
            kept: self.kept.clone(),
            loads: self.loads,
        }
    }
}

impl<K: fmt::Debug, T> fmt::Debug for FileCache<K, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut d = f.debug_struct("FileCache");
        match &self.kept {
            Some(k) => d
                .field("key", &k.key)
                .field("files", &k.files.iter().map(|(p, _)| p).collect::<Vec<_>>()),
            None => d.field("key", &None::<K>),
        };
        d.field("loads", &self.loads).finish()
    }
}

impl<K: PartialEq, T> FileCache<K, T> {
    /// The value for `key`: the kept one when it was made for an equal key and every file
    /// its load read reads the same now (same bytes, or the same error); otherwise what
    /// `load` makes from the files it reads through its [`Reads`], kept if it succeeds (a
    /// failed load leaves the cache as it was). The flag is true when `load` ran.
    ///
    /// `load` must be a function of `key` and the files it reads only: then the value is the
    /// one a fresh load would make.
    pub fn get<E>(
        &mut self,
        key: K,
        load: impl FnOnce(&mut Reads) -> Result<T, E>,
    ) -> Result<(&T, bool), E> {
        let valid = self.kept.as_ref().is_some_and(|k| {
            k.key == key && k.files.iter().all(|(path, was)| read_file(path).1 == *was)
        });
        if !valid {
            let mut reads = Reads::default();
            let value = load(&mut reads)?;
            self.loads += 1;
            self.kept = Some(Arc::new(Kept {
                key,
                files: reads.files,
                value,
            }));
        }
        let kept = self.kept.as_ref().map(|k| &k.value);
        // `kept` is Some here: set just above when it was not valid
        Ok((kept.expect("a value is kept"), !valid))
    }

    /// How many times [`FileCache::get`] made a value instead of taking the kept one.
    pub fn loads(&self) -> u32 {
        self.loads
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("yawguard-kept-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A load that parses a number from `path` and the file `path` + ".extra" names.
    fn load(path: &Path, r: &mut Reads) -> Result<f64, String> {
        let a: f64 = r
            .read_to_string(path)
            .map_err(|e| e.to_string())?
            .trim()
            .parse()
            .map_err(|e| format!("{e}"))?;
        let extra = PathBuf::from(format!("{}.extra", path.display()));
        let b = match r.read_to_string(&extra) {
            Ok(t) => t.trim().parse().map_err(|e| format!("{e}"))?,
            Err(_) => 0.0,
        };
        Ok(a + b)
    }

    #[test]
    fn kept_while_key_and_every_file_read_are_unchanged() {
        let d = temp_dir("cache");
        let (p, q) = (d.join("a"), d.join("b"));
        std::fs::write(&p, "1").unwrap();
        std::fs::write(&q, "10").unwrap();
        let mut c = FileCache::<PathBuf, f64>::default();
        let get = |c: &mut FileCache<PathBuf, f64>, path: &Path| {
            c.get(path.to_path_buf(), |r| load(path, r))
                .map(|(v, loaded)| (*v, loaded))
        };
        assert_eq!(get(&mut c, &p), Ok((1.0, true)));
        assert_eq!(get(&mut c, &p), Ok((1.0, false)));
        // the same bytes written again: kept
        std::fs::write(&p, "1").unwrap();
        assert_eq!(get(&mut c, &p), Ok((1.0, false)));
        // same length, other bytes, at once (no timestamp could tell): loaded again
        std::fs::write(&p, "2").unwrap();
        assert_eq!(get(&mut c, &p), Ok((2.0, true)));
        // a file the load found missing appears: loaded again
        std::fs::write(d.join("a.extra"), "0.5").unwrap();
        assert_eq!(get(&mut c, &p), Ok((2.5, true)));
        assert_eq!(get(&mut c, &p), Ok((2.5, false)));
        // another key: loaded
        assert_eq!(get(&mut c, &q), Ok((10.0, true)));
        // a failed load leaves the kept value, which is checked as before
        std::fs::write(&q, "x").unwrap();
        assert!(get(&mut c, &q).is_err());
        std::fs::write(&q, "10").unwrap();
        assert_eq!(get(&mut c, &q), Ok((10.0, false)));
        // a clone shares what is kept and checks it the same way
        let mut c2 = c.clone();
        assert_eq!(get(&mut c2, &q), Ok((10.0, false)));
        std::fs::remove_file(&q).unwrap();
        assert!(get(&mut c2, &q).is_err());
        assert_eq!(c.loads(), 4);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn read_to_string_refuses_what_is_not_utf8_as_std_does() {
        let d = temp_dir("utf8");
        let p = d.join("bad");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        let ours = Reads::default().read_to_string(&p).unwrap_err();
        let std = std::fs::read_to_string(&p).unwrap_err();
        assert_eq!(
            (ours.kind(), ours.to_string()),
            (std.kind(), std.to_string())
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
