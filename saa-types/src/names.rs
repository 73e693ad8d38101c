//! Names that become file and folder names (`out/<scenario>`,
//! `frames/<camera>/`, `out/suite-<suite>`): a name from an input file must
//! not reach outside the folder it belongs to.

/// Why `name` cannot be a file name of ours, or None when it can: ASCII
/// letters, digits, `-`, `_`, `.`, `+`; no leading dot; at most 100 bytes.
pub fn file_name_error(name: &str) -> Option<String> {
    if name.is_empty() {
        return Some("must not be empty".into());
    }
    if name.len() > 100 {
        return Some(format!("{} characters is too long (at most 100)", name.len()));
    }
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || "-_.+".contains(*c))) {
        return Some(format!("`{name}`: {c:?} is not allowed (letters, digits, - _ . + only: it names a folder)"));
    }
    if name.starts_with('.') {
        return Some(format!("`{name}`: a name may not start with a dot"));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_stay_inside_their_folder() {
        for ok in ["head-on", "enc-crossing-135", "fast-UAV", "C172", "sweep_1.5+2"] {
            assert_eq!(file_name_error(ok), None, "{ok}");
        }
        for bad in ["", "../../escape", "a/b", "..", ".hidden", "a\\b", "tab\there", "é", &"x".repeat(101)] {
            assert!(file_name_error(bad).is_some(), "{bad:?}");
        }
    }
}
