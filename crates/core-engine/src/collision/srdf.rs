//! The SRDF's `<disable_collisions>` pairs: link pairs never checked for self-collision.

use std::collections::BTreeSet;
use std::path::Path;

use crate::error::{CoreError, Result};
use crate::robot::RobotModel;

/// Unordered pairs of link indices whose collisions are ignored.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DisabledPairs {
    pairs: BTreeSet<(usize, usize)>,
}

impl DisabledPairs {
    /// No pair disabled.
    pub fn none() -> Self {
        Self::default()
    }

    /// Reads an SRDF file; every link it names must exist in `model`.
    pub fn from_srdf_file(path: &Path, model: &RobotModel) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| CoreError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_srdf_str(&text, &path.display().to_string(), model)
    }

    /// Reads SRDF text; `origin` names it in errors.
    pub fn from_srdf_str(text: &str, origin: &str, model: &RobotModel) -> Result<Self> {
        let bad = |message: String| CoreError::Srdf {
            origin: origin.to_string(),
            message,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("invalid XML: {e}")))?;
        let mut out = Self::default();
        for node in doc
            .descendants()
            .filter(|n| n.has_tag_name("disable_collisions"))
        {
            let line = doc.text_pos_at(node.range().start).row;
            let link = |attr: &str| -> Result<usize> {
                let name = node.attribute(attr).ok_or_else(|| {
                    bad(format!("line {line}: <disable_collisions> has no {attr}"))
                })?;
                model.link_index(name).ok_or_else(|| {
                    bad(format!(
                        "line {line}: link '{name}' is not in robot '{}' (is this the SRDF of another model?)",
                        model.name()
                    ))
                })
            };
            let (a, b) = (link("link1")?, link("link2")?);
            out.insert(a, b);
        }
        Ok(out)
    }

    /// Disables one more pair.
    pub fn insert(&mut self, a: usize, b: usize) {
        self.pairs.insert((a.min(b), a.max(b)));
    }

    /// Whether the pair is disabled (in either order).
    pub fn contains(&self, a: usize, b: usize) -> bool {
        self.pairs.contains(&(a.min(b), a.max(b)))
    }

    /// The pairs, each `(a, b)` with `a < b`, in increasing order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (usize, usize)> + '_ {
        self.pairs.iter().copied()
    }

    /// Number of disabled pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether no pair is disabled.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}
