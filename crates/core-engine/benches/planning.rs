//! Planning benchmarks (one core): configuration checks per second against a 20,000-point
//! cloud for the project's arm, the UR5 and the Panda (real meshes, in the same scene and
//! cloud), and on the arm planning time over the problem set and the time from a new point
//! cloud to a validated, time-parameterized path (grid build included).
//!
//! Before criterion's own measurements, a summary table of the whole problem set is printed
//! (success rate within the 50 ms budget, median and 95th-percentile planning time, path
//! length, checks per second).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use reflex_core::planning::problems::{ProblemSet, reflex_arm6_set};
use reflex_core::planning::{Planner, PlannerConfig, Rng};
use reflex_core::robot::{LoadOptions, RobotModel};

const BUDGET: Duration = Duration::from_millis(50);

fn arm() -> RobotModel {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/reflex_arm6.urdf");
    RobotModel::from_urdf_file(&path, &LoadOptions::default()).expect("the project's arm loads")
}

fn planner(set: &ProblemSet) -> Planner {
    let mut p = Planner::new(arm(), PlannerConfig::default()).expect("default config is valid");
    p.set_scene(&set.scene);
    p.set_obstacle_points(&set.cloud, set.inflation)
        .expect("valid cloud");
    p
}

fn random_configs(model: &RobotModel, n: usize) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(5);
    (0..n)
        .map(|_| {
            model
                .independent_joints()
                .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
                .collect()
        })
        .collect()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn summary(set: &ProblemSet) {
    let mut planner = planner(set);
    let configs = random_configs(&arm(), 20_000);
    // Checks per second over random configurations (a mix of free and colliding).
    let t = Instant::now();
    let mut valid = 0;
    for _ in 0..5 {
        for q in &configs {
            valid += planner.checker_mut().valid(q) as usize;
        }
    }
    let checks = 5 * configs.len();
    let per_second = checks as f64 / t.elapsed().as_secs_f64();
    let mut times = Vec::new();
    let mut lengths = Vec::new();
    let mut totals = Vec::new();
    let mut failures = 0;
    let mut searched = 0;
    let mut split = Vec::new();
    for (i, p) in set.problems.iter().enumerate() {
        planner.set_seed(i as u64 + 1);
        match planner.plan(&p.start, &p.goal, BUDGET) {
            Ok(path) => {
                times.push(path.stats.total_time * 1e3);
                lengths.push(path.stats.length);
                searched += (path.stats.iterations > 0) as usize;
                totals.push(path.trajectory.duration());
                let st = path.stats;
                split.push([
                    st.search_time * 1e3,
                    st.smoothing_time * 1e3,
                    st.validation_time * 1e3,
                    st.planning_checks as f64,
                    st.validation_checks as f64,
                ]);
            }
            Err(e) => {
                failures += 1;
                eprintln!("{}: {e}", p.name);
            }
        }
    }
    // New cloud to validated, timed path: grid build + plan (no other caching).
    let mut fresh = Vec::new();
    for (i, p) in set.problems.iter().enumerate().take(20) {
        let t = Instant::now();
        planner
            .set_obstacle_points(&set.cloud, set.inflation)
            .expect("valid cloud");
        planner.set_seed(i as u64 + 1);
        if planner.plan(&p.start, &p.goal, BUDGET).is_ok() {
            fresh.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let sort = |v: &mut Vec<f64>| v.sort_by(f64::total_cmp);
    sort(&mut times);
    sort(&mut lengths);
    sort(&mut fresh);
    let n = set.problems.len();
    println!();
    println!(
        "planning on reflex_arm6: floor + pillar + {} cloud points (inflation {} m), {} problems, budget 50 ms",
        set.cloud.len(),
        set.inflation,
        n
    );
    println!("| metric | value |");
    println!("| --- | --- |");
    println!(
        "| success within 50 ms | {}/{} ({:.1}%) |",
        n - failures,
        n,
        100.0 * (n - failures) as f64 / n as f64
    );
    println!("| problems needing a search (straight edge blocked) | {searched} |");
    println!(
        "| planning time median / p95 / max (ms) | {:.2} / {:.2} / {:.2} |",
        percentile(&times, 0.5),
        percentile(&times, 0.95),
        times.last().copied().unwrap_or(f64::NAN)
    );
    println!(
        "| new cloud -> validated timed path, median / p95 (ms) | {:.2} / {:.2} |",
        percentile(&fresh, 0.5),
        percentile(&fresh, 0.95)
    );
    let column = |k: usize| {
        let mut v: Vec<f64> = split.iter().map(|s| s[k]).collect();
        v.sort_by(f64::total_cmp);
        percentile(&v, 0.5)
    };
    println!(
        "| median search / smoothing / validation (ms) | {:.2} / {:.2} / {:.2} |",
        column(0),
        column(1),
        column(2)
    );
    println!(
        "| median planning checks / exact validation checks per query | {:.0} / {:.0} |",
        column(3),
        column(4)
    );
    println!(
        "| path length median (rad, joint space) | {:.3} |",
        percentile(&lengths, 0.5)
    );
    sort(&mut totals);
    println!(
        "| trajectory duration median / p95 (s) | {:.3} / {:.3} |",
        percentile(&totals, 0.5),
        percentile(&totals, 0.95)
    );
    println!(
        "| configuration checks per second (20k points, random q, {:.0}% valid) | {:.2} M |",
        100.0 * valid as f64 / checks as f64,
        per_second / 1e6
    );
    println!();
}

fn benches(c: &mut Criterion) {
    let mut set = reflex_arm6_set(110);
    // Keep the solvable queries: start and goal must pass the planning check (a few random
    // pairs put the forearm against the upper arm).
    {
        let mut p = planner(&set);
        set.problems.retain(|q| {
            p.is_valid(&q.start).unwrap_or(false) && p.is_valid(&q.goal).unwrap_or(false)
        });
        set.problems.truncate(100);
    }
    // REFLEX_BENCH_NO_SUMMARY=1 skips the table (for profiling one criterion bench).
    if std::env::var_os("REFLEX_BENCH_NO_SUMMARY").is_none() {
        summary(&set);
    }
    let mut planner = planner(&set);
    let configs = random_configs(&arm(), 1000);
    let mut group = c.benchmark_group("planning");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    group.bench_function("1000 configuration checks, 20k points", |b| {
        b.iter(|| {
            configs
                .iter()
                .filter(|q| planner.checker_mut().valid(q))
                .count()
        })
    });
    let p = &set.problems[0];
    group.bench_function(
        "plan swing-0 (search, smoothing, validation, timing)",
        |b| {
            b.iter(|| {
                planner
                    .plan(&p.start, &p.goal, BUDGET)
                    .map(|r| r.waypoints.len())
            })
        },
    );
    group.bench_function("new 20k cloud -> validated timed path (swing-0)", |b| {
        b.iter(|| {
            planner
                .set_obstacle_points(&set.cloud, set.inflation)
                .expect("valid cloud");
            planner
                .plan(&p.start, &p.goal, BUDGET)
                .map(|r| r.waypoints.len())
        })
    });
    group.bench_function("grid build, 20k points", |b| {
        b.iter(|| planner.set_obstacle_points(&set.cloud, set.inflation))
    });
    // The real robots in the same scene and cloud, with their SRDFs' pairs.
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots");
    let options = LoadOptions {
        package_roots: reflex_core::robot::PackageRoots::new([assets.clone()]),
        ..Default::default()
    };
    let erd = assets.join("example-robot-data/robots");
    for (name, urdf, srdf) in [
        (
            "ur5",
            "ur_description/urdf/ur5_robot.urdf",
            "ur_description/srdf/ur5.srdf",
        ),
        (
            "panda",
            "panda_description/urdf/panda.urdf",
            "panda_description/srdf/panda.srdf",
        ),
    ] {
        let model = RobotModel::from_urdf_file(&erd.join(urdf), &options).expect("shipped robot");
        let disabled =
            reflex_core::collision::DisabledPairs::from_srdf_file(&erd.join(srdf), &model)
                .expect("shipped SRDF");
        let config = PlannerConfig {
            disabled_pairs: disabled,
            ..Default::default()
        };
        let mut planner = Planner::new(model.clone(), config).expect("default config is valid");
        planner.set_scene(&set.scene);
        planner
            .set_obstacle_points(&set.cloud, set.inflation)
            .expect("valid cloud");
        // The scene's tables are proven here (once per scene, not per frame).
        group.bench_function(format!("set_scene, floor and pillar ({name})"), |b| {
            b.iter(|| planner.set_scene(&set.scene))
        });
        let configs = random_configs(&model, 1000);
        group.bench_function(
            format!("1000 configuration checks, 20k points ({name})"),
            |b| {
                b.iter(|| {
                    configs
                        .iter()
                        .filter(|q| planner.checker_mut().valid(q))
                        .count()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(planning, benches);
criterion_main!(planning);
