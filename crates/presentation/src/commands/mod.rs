//! One module per subcommand.

pub mod bench;
pub mod bench_latency;
pub mod bench_planning;
pub mod bench_planning_any;
#[cfg(feature = "transport")]
pub mod bench_transport;
pub mod depth_image;
pub mod inspect;
pub mod plan;
pub mod process;
pub mod render;
pub mod renderer;
#[cfg(feature = "transport")]
pub mod replay;
pub mod run;
#[cfg(feature = "transport")]
pub mod serve;
#[cfg(feature = "transport")]
pub mod sim;
pub mod sweep;
#[cfg(feature = "transport")]
pub mod task;
#[cfg(feature = "viewer")]
pub mod view;

use crate::error::CliError;

/// Parses `NAME=VALUE,NAME=VALUE` lists (from one or more `--joints` flags).
pub fn parse_joint_values(lists: &[String]) -> Result<Vec<(String, f64)>, CliError> {
    let mut out = Vec::new();
    for list in lists {
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (name, value) = item.split_once('=').ok_or_else(|| {
                CliError::Input(format!(
                    "--joints: '{item}' is not NAME=VALUE (example: --joints joint_1=0.5,joint_2=-1.2)"
                ))
            })?;
            let name = name.trim();
            let value: f64 = value.trim().parse().map_err(|_| {
                CliError::Input(format!(
                    "--joints: value '{}' of joint '{name}' is not a number",
                    value.trim()
                ))
            })?;
            if out.iter().any(|(n, _): &(String, f64)| n == name) {
                return Err(CliError::Input(format!(
                    "--joints: joint '{name}' is given twice"
                )));
            }
            out.push((name.to_string(), value));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_lists_parse_and_bad_items_are_named() {
        let v = parse_joint_values(&["a=1.5, b=-2".into(), "c=3e-1".into()]).unwrap();
        assert_eq!(
            v,
            vec![("a".into(), 1.5), ("b".into(), -2.0), ("c".into(), 0.3)]
        );
        let e = parse_joint_values(&["a=x".into()]).unwrap_err().to_string();
        assert!(e.contains("'x'") && e.contains("'a'"), "{e}");
        assert!(parse_joint_values(&["a".into()]).is_err());
        assert!(parse_joint_values(&["a=1,a=2".into()]).is_err());
    }
}
