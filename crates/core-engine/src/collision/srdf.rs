//! The SRDF: its `<disable_collisions>` pairs (link pairs never checked for self-collision)
//! and its named joint states (`<group_state>`, a start for robots given none).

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

/// A named joint state of an SRDF (`<group_state name=... group=...>`), e.g. MoveIt's
/// "ready" or "home".
#[derive(Debug, Clone, PartialEq)]
pub struct NamedState {
    /// The state's name.
    pub name: String,
    /// The planning group it is given for.
    pub group: String,
    /// Joint values by joint name (radians or metres).
    pub joints: Vec<(String, f64)>,
}

impl NamedState {
    /// The named states of an SRDF file, in file order; every joint they name must be a
    /// joint of `model`, every value finite.
    pub fn from_srdf_file(path: &Path, model: &RobotModel) -> Result<Vec<NamedState>> {
        let text = std::fs::read_to_string(path).map_err(|source| CoreError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_srdf_str(&text, &path.display().to_string(), model)
    }

    /// [`NamedState::from_srdf_file`] on SRDF text; `origin` names it in errors.
    pub fn from_srdf_str(text: &str, origin: &str, model: &RobotModel) -> Result<Vec<NamedState>> {
        let bad = |message: String| CoreError::Srdf {
            origin: origin.to_string(),
            message,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("invalid XML: {e}")))?;
        let mut out = Vec::new();
        for state in doc.descendants().filter(|n| n.has_tag_name("group_state")) {
            let line = doc.text_pos_at(state.range().start).row;
            let name = state.attribute("name").unwrap_or("").to_string();
            let group = state.attribute("group").unwrap_or("").to_string();
            let mut joints = Vec::new();
            for joint in state.children().filter(|n| n.has_tag_name("joint")) {
                let line = doc.text_pos_at(joint.range().start).row;
                let joint_name = joint.attribute("name").ok_or_else(|| {
                    bad(format!(
                        "line {line}: <joint> of group_state '{name}' has no name"
                    ))
                })?;
                if model.joint_index(joint_name).is_none() {
                    return Err(bad(format!(
                        "line {line}: group_state '{name}' names joint '{joint_name}', which robot '{}' lacks (is this the SRDF of another model?)",
                        model.name()
                    )));
                }
                let value = joint
                    .attribute("value")
                    .and_then(|v| v.trim().parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        bad(format!(
                            "line {line}: joint '{joint_name}' of group_state '{name}' needs a finite value=\"...\""
                        ))
                    })?;
                joints.push((joint_name.to_string(), value));
            }
            if joints.is_empty() {
                return Err(bad(format!(
                    "line {line}: group_state '{name}' names no joint"
                )));
            }
            out.push(NamedState {
                name,
                group,
                joints,
            });
        }
        Ok(out)
    }

    /// The state a robot starts from when none is given: the one named `home`, else
    /// `ready`, else `default`, else the first.
    pub fn start_state(states: &[NamedState]) -> Option<&NamedState> {
        ["home", "ready", "default"]
            .iter()
            .find_map(|n| states.iter().find(|s| s.name == *n))
            .or_else(|| states.first())
    }
}

#[cfg(test)]
mod named_state_tests {
    use super::*;
    use crate::robot::LoadOptions;

    fn arm() -> RobotModel {
        RobotModel::from_urdf_str(
            include_str!("../../../../assets/robots/reflex_arm6.urdf"),
            None,
            &LoadOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn named_states_are_read_and_the_start_is_chosen_by_name() {
        let model = arm();
        let j = &model.independent_joints().next().unwrap().name.clone();
        let srdf = format!(
            r#"<robot name="x">
  <group_state name="stow" group="arm"><joint name="{j}" value="0.5"/></group_state>
  <group_state name="ready" group="arm"><joint name="{j}" value="-0.25"/></group_state>
</robot>"#
        );
        let states = NamedState::from_srdf_str(&srdf, "test", &model).unwrap();
        assert_eq!(states.len(), 2);
        assert_eq!(states[0].joints, vec![(j.clone(), 0.5)]);
        let start = NamedState::start_state(&states).unwrap();
        assert_eq!(start.name, "ready");
        assert_eq!(start.joints[0].1, -0.25);
        // Without a preferred name: the first.
        assert_eq!(NamedState::start_state(&states[..1]).unwrap().name, "stow");
        assert!(NamedState::start_state(&[]).is_none());
    }

    #[test]
    fn bad_named_states_are_errors_naming_the_line() {
        let model = arm();
        for (srdf, expect) in [
            (
                r#"<robot><group_state name="s" group="g"><joint name="nope" value="1"/></group_state></robot>"#,
                "names joint 'nope'",
            ),
            (
                r#"<robot><group_state name="s" group="g"><joint name="nope"/></group_state></robot>"#,
                "names joint 'nope'",
            ),
            (
                r#"<robot><group_state name="s" group="g"></group_state></robot>"#,
                "names no joint",
            ),
            (r#"<robot><group_state"#, "invalid XML"),
        ] {
            let e = NamedState::from_srdf_str(srdf, "cell.srdf", &model)
                .unwrap_err()
                .to_string();
            assert!(e.contains(expect) && e.contains("cell.srdf"), "{e}");
        }
        let j = &model.independent_joints().next().unwrap().name;
        let srdf = format!(
            r#"<robot><group_state name="s" group="g"><joint name="{j}" value="inf"/></group_state></robot>"#
        );
        let e = NamedState::from_srdf_str(&srdf, "cell.srdf", &model)
            .unwrap_err()
            .to_string();
        assert!(e.contains("finite value") && e.contains("line 1"), "{e}");
    }
}
