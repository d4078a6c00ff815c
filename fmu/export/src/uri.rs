//! Decoding of fmuResourceLocation: a `file:` URI (RFC 8089 forms `file:///p`, `file:/p`,
//! `file://localhost/p`), percent-encoded.

use std::path::{Path, PathBuf};

/// The local directory a resource-location URI names, or why it names none.
pub fn resource_dir(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file:")
        .ok_or_else(|| format!("resource location '{uri}' is not a file: URI"))?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        // An authority follows: empty or localhost is this machine.
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "resource location '{uri}' names the remote host '{host}'"
            ));
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!(
            "resource location '{uri}' does not hold an absolute path"
        ));
    }
    let decoded = percent_encoding::percent_decode_str(path)
        .decode_utf8()
        .map_err(|e| format!("resource location '{uri}' is not valid UTF-8 after decoding: {e}"))?;
    Ok(PathBuf::from(decoded.as_ref()))
}

/// The file a string parameter names: an absolute path as given, a relative one inside the
/// FMU's resources directory (`resources`, from [`crate::Context`]). `parameter` names the
/// parameter in the error when a relative path has no resources directory to resolve in.
pub fn resource_file(
    resources: Option<&Path>,
    parameter: &str,
    file: &str,
) -> Result<PathBuf, String> {
    let p = Path::new(file);
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    resources.map(|r| r.join(p)).ok_or_else(|| {
        format!(
            "parameter '{parameter}' is the relative path '{file}' but the FMU has no resources \
             directory; give an absolute path"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_files_resolve_in_resources_or_as_given() {
        let r = Path::new("/fmu/resources");
        assert_eq!(
            resource_file(Some(r), "f", "a/b.csv").unwrap(),
            PathBuf::from("/fmu/resources/a/b.csv")
        );
        assert_eq!(
            resource_file(Some(r), "f", "/data/b.csv").unwrap(),
            PathBuf::from("/data/b.csv")
        );
        assert_eq!(
            resource_file(None, "f", "/data/b.csv").unwrap(),
            PathBuf::from("/data/b.csv")
        );
        let e = resource_file(None, "replay_file", "b.csv").unwrap_err();
        assert!(e.contains("'replay_file'") && e.contains("'b.csv'"), "{e}");
    }

    #[test]
    fn forms() {
        assert_eq!(
            resource_dir("file:///tmp/a%20b/resources/").unwrap(),
            PathBuf::from("/tmp/a b/resources/")
        );
        assert_eq!(
            resource_dir("file:/tmp/x").unwrap(),
            PathBuf::from("/tmp/x")
        );
        assert_eq!(
            resource_dir("file://localhost/tmp/%C3%A4").unwrap(),
            PathBuf::from("/tmp/ä")
        );
    }

    #[test]
    fn refused() {
        assert!(resource_dir("http://x/y").is_err());
        assert!(resource_dir("file://server/share")
            .unwrap_err()
            .contains("remote host"));
        assert!(resource_dir("file:relative").is_err());
        assert!(resource_dir("file:///%FF").is_err());
    }
}
