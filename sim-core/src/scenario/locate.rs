//! Turning parse and validation failures into `file:line:column: field` errors.

use super::ScenarioError;
use std::ops::Range;
use std::path::Path;
use toml_edit::{Item, Value};

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    (line, column)
}

pub(super) fn from_toml_error(text: &str, path: &Path, err: &toml::de::Error) -> ScenarioError {
    let span = err.span().unwrap_or(0..0);
    let (line, column) = line_col(text, span.start);
    let message = err.message().trim().to_owned();
    let field = if let Some(missing) = missing_field_name(&message) {
        // The span covers the table that lacks the field: name the table too.
        let table = path_at(text, span.start).filter(|_| span.start > 0);
        Some(table.map_or(missing.clone(), |t| format!("{t}.{missing}")))
    } else if message.starts_with("duplicate key") {
        // toml names no key: the span starts at the second one.
        let key = key_at(text, span.start);
        let full = match table_above(text, span.start) {
            Some(t) if t != key => format!("{t}.{key}"),
            _ => key,
        };
        return ScenarioError::Invalid {
            path: path.to_owned(),
            line,
            column,
            field: Some(full.clone()),
            message: format!("`{full}` is given twice (TOML allows a key once per table)"),
        };
    } else if let Some(name) = unknown_field_name(&message) {
        // Name the unknown field by its full path when we can find it.
        let field = Some(path_at(text, span.start).unwrap_or(name.clone()));
        let message = match closest(&name, &expected_fields(&message)) {
            Some(guess) => format!("{message} (did you mean `{guess}`?)"),
            None => message,
        };
        return ScenarioError::Invalid { path: path.to_owned(), line, column, field, message };
    } else {
        path_at(text, span.start)
    };
    ScenarioError::Invalid { path: path.to_owned(), line, column, field, message }
}

pub(crate) fn from_field(text: &str, path: &Path, field: &str, message: String) -> ScenarioError {
    let span = span_of(text, field).unwrap_or(0..0);
    let (line, column) = line_col(text, span.start);
    ScenarioError::Invalid { path: path.to_owned(), line, column, field: Some(field.to_owned()), message }
}

/// The key (or `[table]` name) written at byte `start`.
fn key_at(text: &str, start: usize) -> String {
    let line = text.get(start..).and_then(|r| r.lines().next()).unwrap_or("");
    let line = line.trim().trim_start_matches('[').trim_end_matches(']');
    line.split('=').next().unwrap_or("").trim().trim_matches('"').to_owned()
}

/// The `[table]` header last opened before byte `start`, if any.
fn table_above(text: &str, start: usize) -> Option<String> {
    let before = text.get(..start)?;
    // Up to the start of the line holding `start`: its own line is not above it.
    let before = &before[..before.rfind('\n').map_or(0, |i| i + 1)];
    let header = before.lines().rev().map(str::trim).find(|l| l.starts_with('['))?;
    Some(header.trim_start_matches('[').split(']').next()?.trim().to_owned())
}

fn unknown_field_name(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    Some(rest[..rest.find('`')?].to_owned())
}

/// The field names serde lists after "expected one of" (or "expected").
fn expected_fields(message: &str) -> Vec<String> {
    let Some((_, list)) = message.split_once("expected") else { return Vec::new() };
    list.split('`').skip(1).step_by(2).map(str::to_owned).collect()
}

/// The candidate a typo most likely meant: within a third of its length in
/// edits (at least one), else none.
fn closest(name: &str, candidates: &[String]) -> Option<String> {
    let limit = (name.chars().count() / 3).max(1);
    candidates.iter().map(|c| (edit_distance(name, c), c)).filter(|(d, _)| *d <= limit).min().map(|(_, c)| c.clone())
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (row[j + 1] + 1).min(row[j] + 1).min(diag + usize::from(ca != *cb));
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

fn missing_field_name(message: &str) -> Option<String> {
    let rest = message.strip_prefix("missing field `")?;
    Some(rest[..rest.find('`')?].to_owned())
}

enum Seg {
    Key(String),
    Index(usize),
}

fn parse_path(field: &str) -> Vec<Seg> {
    let mut segs = Vec::new();
    for part in field.split('.') {
        let (key, mut rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if !key.is_empty() {
            segs.push(Seg::Key(key.to_owned()));
        }
        while let Some((index, after)) = rest.split_once(']') {
            if let Ok(i) = index.parse() {
                segs.push(Seg::Index(i));
            }
            rest = after.strip_prefix('[').unwrap_or("");
        }
    }
    segs
}

/// The span of the deepest part of `field` present in the document (the key
/// itself if it is there, else the table that should hold it).
fn span_of(text: &str, field: &str) -> Option<Range<usize>> {
    let doc = toml_edit::Document::parse(text).ok()?;
    let segs = parse_path(field);
    let refs: Vec<&Seg> = segs.iter().collect();
    deeper(doc.as_table(), &refs)
}

fn deeper(table: &toml_edit::Table, segs: &[&Seg]) -> Option<Range<usize>> {
    let mut best = table.span();
    let mut item: &dyn toml_edit::TableLike = table;
    for (n, seg) in segs.iter().enumerate() {
        match seg {
            Seg::Key(key) => {
                let Some((k, v)) = item.get_key_value(key) else {
                    break;
                };
                best = k.span().or_else(|| v.span()).or(best);
                if let Some(aot) = v.as_array_of_tables()
                    && let Some(Seg::Index(i)) = segs.get(n + 1)
                {
                    let Some(t) = aot.get(*i) else { break };
                    return deeper(t, &segs[n + 2..]).or(best);
                }
                match v.as_table_like() {
                    Some(t) => item = t,
                    None => break,
                }
            }
            Seg::Index(_) => break,
        }
    }
    best
}

/// The dotted path (`intruder[0].encounter.speed_mps`) of the key whose key or
/// value covers `offset`.
fn path_at(text: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::Document::parse(text).ok()?;
    let mut path = String::new();
    walk(doc.as_table(), offset, &mut path).then_some(path)
}

fn contains(span: Option<Range<usize>>, offset: usize) -> bool {
    span.is_some_and(|s| s.start <= offset && offset < s.end.max(s.start + 1))
}

fn walk(table: &dyn toml_edit::TableLike, offset: usize, path: &mut String) -> bool {
    for (key, item) in table.iter() {
        let k = table.key(key).and_then(|k| k.span());
        let here = if path.is_empty() { key.to_owned() } else { format!("{path}.{key}") };
        match item {
            Item::ArrayOfTables(aot) => {
                for (i, t) in aot.iter().enumerate() {
                    let mut p = format!("{here}[{i}]");
                    if walk(t, offset, &mut p) || contains(t.span(), offset) {
                        *path = p;
                        return true;
                    }
                }
            }
            Item::Table(t) => {
                let mut p = here.clone();
                if walk(t, offset, &mut p) {
                    *path = p;
                    return true;
                }
                if contains(k, offset) || contains(t.span(), offset) {
                    *path = here;
                    return true;
                }
            }
            Item::Value(Value::InlineTable(t)) => {
                let mut p = here.clone();
                if walk(t, offset, &mut p) {
                    *path = p;
                    return true;
                }
                if contains(k, offset) || contains(item.span(), offset) {
                    *path = here;
                    return true;
                }
            }
            _ => {
                if contains(k, offset) || contains(item.span(), offset) {
                    *path = here;
                    return true;
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_typo_gets_the_nearest_field_and_a_stranger_gets_none() {
        let m = "unknown field `airspeed_mpss`, expected one of `model`, `alt_m`, `airspeed_mps`, `trim`";
        let expected = expected_fields(m);
        assert_eq!(expected, ["model", "alt_m", "airspeed_mps", "trim"]);
        assert_eq!(closest("airspeed_mpss", &expected).as_deref(), Some("airspeed_mps"));
        assert_eq!(closest("altm", &expected).as_deref(), Some("alt_m"));
        assert_eq!(closest("wingspan", &expected), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }

    #[test]
    fn spans_of_nested_fields() {
        let text = "name = \"x\"\n[own]\nairspeed_mps = 3\n\n[[intruder]]\nwingspan_m = 1\n[intruder.encounter]\nspeed_mps = -1\n";
        let s = span_of(text, "intruder[0].encounter.speed_mps").unwrap();
        assert_eq!(line_col(text, s.start).0, 8);
        let s = span_of(text, "own.airspeed_mps").unwrap();
        assert_eq!(line_col(text, s.start).0, 3);
        assert_eq!(path_at(text, text.find("-1").unwrap()).as_deref(), Some("intruder[0].encounter.speed_mps"));
    }
}
