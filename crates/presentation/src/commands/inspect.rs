//! `reflex inspect`: a robot model as tables or one JSON object.

use std::io::Write;
use std::path::{Path, PathBuf};

use reflex_core::collision::{DisabledPairs, PairReason, PairSampling, RobotCollider};
use reflex_core::math::rotation_row_major;
use reflex_core::robot::{JointKind, LoadOptions, PackageRoots, RobotModel, ShapeKind};
use serde::Serialize;

use crate::cli::{InspectArgs, PairFormat};
use crate::commands::parse_joint_values;
use crate::error::CliError;
use crate::report::schema::{self, Document};

pub fn run(args: &InspectArgs) -> Result<(), CliError> {
    let options = LoadOptions {
        package_roots: PackageRoots::with_environment(args.package_paths.iter().cloned()),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(&args.urdf, &options)?;
    let named = parse_joint_values(&args.joints)?;
    // Within the limits: named values are checked, the others take their home value.
    let q = model.positions_from_named(&named)?;
    let mut poses = model.pose_buffer();
    model.forward_kinematics(&q, &mut poses)?;
    let pairs = PairList::new(&model, args.srdf.as_deref())?;

    let mut out = std::io::stdout().lock();
    if args.json {
        let doc = to_json(&model, &poses, pairs.to_json(&model));
        Document::new(schema::INSPECT, &doc).write_pretty(&mut out)?;
    } else if args.disabled_pairs {
        match args.format.unwrap_or(PairFormat::Text) {
            PairFormat::Text => pairs.print(&mut out, &model)?,
            PairFormat::Srdf => pairs.print_srdf(&mut out, &model)?,
        }
    } else {
        print_tables(&mut out, &model, &q, &poses)?;
        writeln!(out, "\nself-collision: {}", pairs.summary())?;
    }
    Ok(())
}

/// Where the disabled pairs came from.
enum PairOrigin {
    Srdf(PathBuf),
    Computed(PairSampling),
}

/// A model's disabled self-collision pairs with their reasons, and how many pairs stay checked.
struct PairList {
    origin: PairOrigin,
    /// `(link_a, link_b, reason)`, `link_a < link_b`, sorted.
    pairs: Vec<(usize, usize, PairReason)>,
    checked: usize,
}

impl PairList {
    /// The SRDF's pairs, else the pairs computed from the model.
    fn new(model: &RobotModel, srdf: Option<&Path>) -> Result<Self, CliError> {
        let (origin, disabled, pairs) = match srdf {
            Some(path) => {
                let disabled = DisabledPairs::from_srdf_file(path, model)?;
                let pairs = disabled
                    .iter()
                    .map(|(a, b)| (a, b, PairReason::Srdf))
                    .collect();
                (PairOrigin::Srdf(path.to_path_buf()), disabled, pairs)
            }
            None => {
                let started = std::time::Instant::now();
                let (disabled, report) = DisabledPairs::compute(model, &PairSampling::default())?;
                tracing::info!(
                    ms = started.elapsed().as_secs_f64() * 1e3,
                    samples = report.sampling.samples,
                    "computed the disabled pairs"
                );
                let pairs = report
                    .disabled
                    .iter()
                    .map(|p| (p.link_a, p.link_b, p.reason))
                    .collect();
                (PairOrigin::Computed(report.sampling), disabled, pairs)
            }
        };
        let checked = RobotCollider::new(model, &disabled).self_pairs().len();
        Ok(Self {
            origin,
            pairs,
            checked,
        })
    }

    fn count(&self, reason: PairReason) -> usize {
        self.pairs.iter().filter(|p| p.2 == reason).count()
    }

    /// One line: how many pairs, from where, how many checked.
    fn summary(&self) -> String {
        let source = match &self.origin {
            PairOrigin::Srdf(path) => format!("from the SRDF {}", path.display()),
            PairOrigin::Computed(s) => format!(
                "computed: {} adjacent, {} default, {} always, {} never over {} samples \
                 (seed {}); give --srdf FILE to use an SRDF",
                self.count(PairReason::Adjacent),
                self.count(PairReason::Default),
                self.count(PairReason::Always),
                self.count(PairReason::Never),
                s.samples,
                s.seed
            ),
        };
        format!(
            "{} pairs disabled ({source}), {} pairs checked",
            self.pairs.len(),
            self.checked
        )
    }

    fn print(&self, out: &mut impl Write, model: &RobotModel) -> std::io::Result<()> {
        writeln!(out, "robot {}: {}", model.name(), self.summary())?;
        let links = model.links();
        for &(a, b, reason) in &self.pairs {
            writeln!(
                out,
                "  {:<24} {:<24} {}",
                links[a].name,
                links[b].name,
                reason.as_str()
            )?;
        }
        Ok(())
    }

    /// An SRDF document that `--srdf` reads back (MoveIt's reason names; none for pairs
    /// taken from an SRDF).
    fn print_srdf(&self, out: &mut impl Write, model: &RobotModel) -> std::io::Result<()> {
        writeln!(out, "<?xml version=\"1.0\"?>")?;
        let how = match &self.origin {
            PairOrigin::Srdf(path) => format!("read from {}", path.display()),
            PairOrigin::Computed(s) => format!(
                "computed by reflex from the URDF over {} samples (seed {})",
                s.samples, s.seed
            ),
        };
        // "--" may not appear inside an XML comment.
        writeln!(
            out,
            "<!-- Disabled self-collision pairs of {}, {} -->",
            model.name().replace("--", "- -"),
            how.replace("--", "- -")
        )?;
        writeln!(out, "<robot name=\"{}\">", xml_escape(model.name()))?;
        let links = model.links();
        for &(a, b, reason) in &self.pairs {
            let reason = match reason {
                PairReason::Srdf => String::new(),
                PairReason::Adjacent => " reason=\"Adjacent\"".into(),
                PairReason::Default => " reason=\"Default\"".into(),
                PairReason::Always => " reason=\"Always\"".into(),
                PairReason::Never => " reason=\"Never\"".into(),
            };
            writeln!(
                out,
                "  <disable_collisions link1=\"{}\" link2=\"{}\"{reason}/>",
                xml_escape(&links[a].name),
                xml_escape(&links[b].name)
            )?;
        }
        writeln!(out, "</robot>")
    }

    fn to_json(&self, model: &RobotModel) -> PairsJson {
        let links = model.links();
        let (source, srdf, samples, seed) = match &self.origin {
            PairOrigin::Srdf(path) => ("srdf", Some(path.display().to_string()), None, None),
            PairOrigin::Computed(s) => ("computed", None, Some(s.samples), Some(s.seed)),
        };
        PairsJson {
            source,
            srdf,
            samples,
            seed,
            checked: self.checked,
            pairs: self
                .pairs
                .iter()
                .map(|&(a, b, reason)| PairJson {
                    link1: links[a].name.clone(),
                    link2: links[b].name.clone(),
                    reason: reason.as_str(),
                })
                .collect(),
        }
    }
}

/// `reflex inspect --json` (schema `reflex.inspect`).
#[derive(Serialize)]
struct InspectJson {
    robot: String,
    joints: Vec<JointJson>,
    links: Vec<LinkJson>,
    disabled_pairs: PairsJson,
}

#[derive(Serialize)]
struct JointJson {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
    /// `None` (null) where the joint has no such limit.
    lower: Option<f64>,
    upper: Option<f64>,
    velocity: Option<f64>,
    mimic: Option<MimicJson>,
}

#[derive(Serialize)]
struct MimicJson {
    joint: String,
    multiplier: f64,
    offset: f64,
}

#[derive(Serialize)]
struct LinkJson {
    name: String,
    translation: [f64; 3],
    rotation: [f64; 9],
    shapes: usize,
    obb: Option<ObbJson>,
}

#[derive(Serialize)]
struct ObbJson {
    center: [f64; 3],
    half_extents: [f64; 3],
    rotation: [f64; 9],
}

#[derive(Serialize)]
struct PairsJson {
    source: &'static str,
    srdf: Option<String>,
    samples: Option<usize>,
    seed: Option<u64>,
    checked: usize,
    pairs: Vec<PairJson>,
}

#[derive(Serialize)]
struct PairJson {
    link1: String,
    link2: String,
    reason: &'static str,
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON numbers cannot be infinite: an absent limit is `null`.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn to_json(model: &RobotModel, poses: &[reflex_core::Pose], pairs: PairsJson) -> InspectJson {
    let joints = model
        .joints()
        .iter()
        .map(|j| JointJson {
            name: j.name.clone(),
            kind: j.kind.as_str(),
            lower: finite(j.limits.lower),
            upper: finite(j.limits.upper),
            velocity: finite(j.limits.velocity),
            mimic: j.mimic.map(|m| MimicJson {
                joint: model.joints()[m.leader].name.clone(),
                multiplier: m.multiplier,
                offset: m.offset,
            }),
        })
        .collect();
    let links = model
        .links()
        .iter()
        .zip(poses)
        .map(|(link, pose)| {
            let t = pose.translation.vector;
            LinkJson {
                name: link.name.clone(),
                translation: [t.x, t.y, t.z],
                rotation: rotation_row_major(pose),
                shapes: link.shapes.len(),
                obb: link.obb.map(|obb| {
                    let world = obb.transformed(pose);
                    let c = world.pose.translation.vector;
                    ObbJson {
                        center: [c.x, c.y, c.z],
                        half_extents: [obb.half_extents.x, obb.half_extents.y, obb.half_extents.z],
                        rotation: rotation_row_major(&world.pose),
                    }
                }),
            }
        })
        .collect();
    InspectJson {
        robot: model.name().to_string(),
        joints,
        links,
        disabled_pairs: pairs,
    }
}

fn describe(kind: &ShapeKind) -> String {
    match kind {
        ShapeKind::Box { half_extents: h } => {
            format!("box {:.3} x {:.3} x {:.3}", 2.0 * h.x, 2.0 * h.y, 2.0 * h.z)
        }
        ShapeKind::Sphere { radius } => format!("sphere r {radius:.3}"),
        ShapeKind::Cylinder {
            radius,
            half_length,
        } => {
            format!("cylinder r {radius:.3} l {:.3}", 2.0 * half_length)
        }
        ShapeKind::Capsule {
            radius,
            half_length,
        } => {
            format!("capsule r {radius:.3} l {:.3}", 2.0 * half_length)
        }
        ShapeKind::ConvexMesh {
            source,
            hull_vertices,
        } => {
            format!("convex hull ({hull_vertices} vertices) of {source}")
        }
        ShapeKind::TriMesh { source, triangles } => {
            format!("mesh ({triangles} triangles) {source}")
        }
    }
}

fn print_tables(
    out: &mut impl Write,
    model: &RobotModel,
    q: &[f64],
    poses: &[reflex_core::Pose],
) -> std::io::Result<()> {
    writeln!(
        out,
        "robot {}: {} links, {} joints, {} degrees of freedom",
        model.name(),
        model.links().len(),
        model.joints().len(),
        model.dof()
    )?;
    writeln!(out, "\njoints")?;
    writeln!(
        out,
        "  {:<24} {:<10} {:>10} {:>10} {:>10}  value",
        "name", "type", "lower", "upper", "velocity"
    )?;
    let values = model
        .all_joint_values(q)
        .expect("q was built for this model");
    for (joint, value) in model.joints().iter().zip(values) {
        let limit = |v: f64| {
            if v.is_finite() {
                format!("{v:.4}")
            } else {
                "-".into()
            }
        };
        let mimic = joint
            .mimic
            .map(|m| format!("  (mimics {})", model.joints()[m.leader].name))
            .unwrap_or_default();
        let value = if joint.kind == JointKind::Fixed {
            "-".to_string()
        } else {
            format!("{value:.4}")
        };
        writeln!(
            out,
            "  {:<24} {:<10} {:>10} {:>10} {:>10}  {value}{mimic}",
            joint.name,
            joint.kind.as_str(),
            limit(joint.limits.lower),
            limit(joint.limits.upper),
            limit(joint.limits.velocity),
        )?;
    }
    writeln!(out, "\nlinks (world pose at these joint values)")?;
    for (link, pose) in model.links().iter().zip(poses) {
        let t = pose.translation.vector;
        let (r, p, y) = pose.rotation.euler_angles();
        writeln!(
            out,
            "  {:<24} xyz [{:>8.4} {:>8.4} {:>8.4}]  rpy [{:>7.4} {:>7.4} {:>7.4}]",
            link.name, t.x, t.y, t.z, r, p, y
        )?;
        for shape in &link.shapes {
            writeln!(out, "      {}", describe(&shape.kind))?;
        }
        if let Some(obb) = link.obb {
            let h = obb.half_extents;
            writeln!(
                out,
                "      obb {:.3} x {:.3} x {:.3}",
                2.0 * h.x,
                2.0 * h.y,
                2.0 * h.z
            )?;
        }
    }
    Ok(())
}
