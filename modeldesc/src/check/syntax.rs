//! Syntax of names and strings: XML 1.0 characters, C identifiers (model identifiers) and
//! flat variable names.

/// XML 1.0 `Char`: tab, LF, CR, and everything from U+0020 except U+FFFE and U+FFFF
/// (surrogates cannot occur in a Rust `str`).
pub(super) fn is_xml_char(ch: char) -> bool {
    matches!(ch, '\t' | '\n' | '\r') || (ch >= '\u{20}' && ch != '\u{FFFE}' && ch != '\u{FFFF}')
}

/// `[A-Za-z_][A-Za-z0-9_]*`.
pub fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    match chars.next() {
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Whether `s` is a legal flat variable name (FMI 2.0 section 2.2.9: any string without
/// control characters); `Err` says why not.
pub fn name_syntax(s: &str) -> Result<(), String> {
    if let Some(ch) = s.chars().find(|c| c.is_control()) {
        Err(format!(
            "a flat name must not contain control characters (found U+{:04X})",
            ch as u32
        ))
    } else {
        Ok(())
    }
}
