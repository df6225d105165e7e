//! The one text syntax of every description (RON, serde): parsing with errors that give file,
//! line, column, field and a hint, and the path search for files a description names.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::error::{AppError, Result};

/// Where a description came from: its name in messages and the folder its paths resolve
/// against.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Source {
    /// Name of the source in messages (the path, or `<string>`).
    pub origin: String,
    /// The folder paths resolve against (`None`: the current directory only).
    pub base_dir: Option<PathBuf>,
}

impl Source {
    /// A description given as text: `origin` names it, paths resolve against `base_dir`.
    pub fn text(origin: &str, base_dir: Option<&Path>) -> Self {
        Self {
            origin: origin.to_string(),
            base_dir: base_dir.map(Path::to_path_buf),
        }
    }

    /// A description read from `path`: paths resolve against its folder.
    pub fn file(path: &Path) -> Self {
        let base_dir = path
            .parent()
            .map(|p| {
                if p.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    p
                }
            })
            .map(Path::to_path_buf);
        Self {
            origin: path.display().to_string(),
            base_dir,
        }
    }

    /// Resolves a path this source names (see [`resolve_path`]).
    pub fn resolve(&self, given: &str, field: &str) -> Result<PathBuf> {
        resolve_path(given, self.base_dir.as_deref(), &self.origin, field)
    }

    /// An [`AppError::Invalid`] at `path` of this source.
    pub fn invalid(&self, path: impl Into<String>, message: impl Into<String>) -> AppError {
        AppError::Invalid {
            file: self.origin.clone(),
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Reads a text file (`what` names it in the error, e.g. "scenario").
pub fn read_text(path: &Path, action: &'static str) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| AppError::Io {
        action,
        path: path.to_path_buf(),
        source,
    })
}

/// Parses RON text into `T`; optional fields take a bare value or `Some(value)`.
pub fn parse_ron<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T> {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|e| syntax_error(text, origin, e))
}

/// Resolves a path named in a description: the description's folder, then each parent folder, then the
/// current directory. Absolute paths are taken as they are.
pub fn resolve_path(
    given: &str,
    base_dir: Option<&Path>,
    origin: &str,
    field: &str,
) -> Result<PathBuf> {
    let p = Path::new(given);
    let mut searched = Vec::new();
    if p.is_absolute() {
        if p.exists() {
            return Ok(p.to_path_buf());
        }
        searched.push(p.to_path_buf());
    } else {
        if let Some(base) = base_dir {
            for dir in base.ancestors() {
                if dir.as_os_str().is_empty() {
                    continue;
                }
                let candidate = dir.join(p);
                if candidate.exists() {
                    return Ok(candidate);
                }
                searched.push(candidate);
            }
        }
        if p.exists() {
            return Ok(p.to_path_buf());
        }
        searched.push(p.to_path_buf());
    }
    Err(AppError::NotFound {
        file: origin.to_string(),
        field: field.to_string(),
        given: given.to_string(),
        searched,
    })
}

/// A ron error as an [`AppError::Syntax`]: position, the field, a message and a hint.
fn syntax_error(text: &str, origin: &str, e: ron::error::SpannedError) -> AppError {
    use ron::error::Error as E;
    let pos = e.span.start;
    let list = |names: &[&str]| {
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let in_outer = |outer: &Option<String>| match outer {
        Some(o) => format!(" of {o}"),
        None => String::new(),
    };
    let (field, message, hint) = match &e.code {
        E::NoSuchStructField {
            expected,
            found,
            outer,
        } => (
            Some(found.clone()),
            format!("unknown field `{found}`{}", in_outer(outer)),
            format!(
                "the fields here are {}; unknown fields are errors, not ignored",
                list(expected)
            ),
        ),
        E::MissingStructField { field, outer } => (
            Some(field.to_string()),
            format!("missing field `{field}`{}", in_outer(outer)),
            format!("add `{field}: ...` to this struct (see scenarios/bin_picking.ron for a complete example)"),
        ),
        E::DuplicateStructField { field, outer } => (
            Some(field.to_string()),
            format!("field `{field}` given twice{}", in_outer(outer)),
            "give each field once".to_string(),
        ),
        E::NoSuchEnumVariant {
            expected,
            found,
            outer,
        } => (
            field_before(text, pos.line, pos.col),
            format!("unknown variant `{found}`{}", in_outer(outer)),
            format!("use one of {}", list(expected)),
        ),
        E::ExpectedOption => (
            field_before(text, pos.line, pos.col),
            "expected an optional value".to_string(),
            "write `Some(value)` or `None`".to_string(),
        ),
        E::ExpectedDifferentLength { expected, found } => (
            field_before(text, pos.line, pos.col),
            format!("expected {expected}, found {found} elements"),
            "give the number of values the field takes (xyz: (x, y, z), a 4x4 matrix: 16)"
                .to_string(),
        ),
        E::InvalidValueForType { expected, found } => (
            field_before(text, pos.line, pos.col),
            format!("expected {expected}, found {found}"),
            format!("give {expected} here"),
        ),
        code => (
            field_before(text, pos.line, pos.col),
            code.to_string(),
            "check the RON syntax here: structs are `(field: value, ...)`, lists `[a, b]`, \
             tuples `(x, y, z)`, strings in double quotes, enum variants like `Box(size: (1, 1, 1))`"
                .to_string(),
        ),
    };
    AppError::Syntax {
        file: origin.to_string(),
        line: pos.line,
        column: pos.col,
        field,
        message,
        hint,
    }
}

/// The name of the nearest `field:` before a position (1-based line and column), skipping
/// strings and comments: the field whose value ron was reading.
fn field_before(text: &str, line: usize, col: usize) -> Option<String> {
    let mut end = 0usize;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            end += l
                .char_indices()
                .nth(col.saturating_sub(1))
                .map(|(b, _)| b)
                .unwrap_or(l.len());
            break;
        }
        end += l.len();
    }
    let prefix = &text[..end.min(text.len())];
    let bytes = prefix.as_bytes();
    let mut last = None;
    let (mut i, mut in_string, mut in_comment) = (0, false, false);
    while i < bytes.len() {
        let c = bytes[i];
        if in_comment {
            in_comment = c != b'\n';
        } else if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
        } else if c == b'"' {
            in_string = true;
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            in_comment = true;
        } else if c == b':' {
            let mut j = i;
            while j > 0 && bytes[j - 1].is_ascii_whitespace() {
                j -= 1;
            }
            let stop = j;
            while j > 0 && (bytes[j - 1].is_ascii_alphanumeric() || bytes[j - 1] == b'_') {
                j -= 1;
            }
            if j < stop {
                last = Some(prefix[j..stop].to_string());
            }
        }
        i += 1;
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_before_skips_strings_and_comments() {
        let text = "(\n  name: \"a: b\", // c: d\n  speed: \"x\",\n)";
        assert_eq!(field_before(text, 3, 10).as_deref(), Some("speed"));
        assert_eq!(field_before(text, 2, 12).as_deref(), Some("name"));
    }
}
