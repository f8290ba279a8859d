//! The paper-exact BFGS on the twin: how each line search spends its
//! evaluation budget, and the problem files of the SciPy cross-check.
//!
//! Needs the ingested twin (`make reproduce`, or at least `build/subjects`). For every
//! subject × {index, thumb} × {even weights, draw 0 of the search stream} (28 problems) it
//! solves the `pipelines/paper-exact.toml` cost (no prior, one 1/N, nominal start) with
//! BFGS under fminunc's stopping rules and both line searches, and to its minimum with LM;
//! prints per problem the evaluations, iterations, line-search trials per iteration and
//! the stop's excess over the minimum, and writes each problem to
//! `target/bench-problems/bfgs/*.json` (the format of `benches/scipy_peer.py`, plus the
//! BFGS settings and exocal's stops) for `benches/scipy_bfgs_peer.sh`. Then criterion
//! times one BFGS solve (S1 index, even weights) with each line search.
//!
//!   cargo bench --bench bfgs -- --warm-up-time 1 --measurement-time 3
//!   benches/scipy_bfgs_peer.sh

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use exocal::calibrate::{bfgs, DigitInput};
use exocal::device::Device;
use exocal::model::Digit;
use exocal::settings::{LineSearchKind, Pipeline, SolverMethod};
use exocal::study::evaluate::{segments, SCORED_DIGITS};
use exocal::study::search::draw_weights;
use exocal::study::solver_gap::free_coordinate;
use serde_json::json;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let pipeline = Pipeline::load(&root.join("pipelines/paper-exact.toml")).unwrap();
    let device = Device::load(pipeline.device().unwrap()).unwrap();
    let build = root.join("build/subjects");
    let subjects = match exocal::study::stages::load_subjects(&build, &pipeline, &device) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("bfgs bench: {e:#} (run `make reproduce` first); nothing to do");
            return;
        }
    };
    let cal = &pipeline.study.calibration;
    let mut lm = cal.clone();
    lm.solver.method = SolverMethod::Lm;
    let out_dir = root.join("target/bench-problems/bfgs");
    std::fs::create_dir_all(&out_dir).unwrap();
    println!("| problem | line search | termination | evals | iters | evals/iter | trials/iter | excess over min | free coord (mm) |");
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|");
    for s in &subjects {
        for d in SCORED_DIGITS {
            let m = device.digit(d).unwrap();
            let k = exocal::calibrate::problem::n_terms(m.kind);
            let l2 = segments(s, m)[1];
            let data = &s.calibration[&d];
            let draw0 = draw_weights(pipeline.study.seed, &s.id, d, k, 1, pipeline.study.weight_range).remove(0);
            for (wname, w) in [("even", vec![1.0; k]), ("draw0", draw0)] {
                let p = DigitInput::new(m, data, s.hand_length_cm, l2, cal).problem(&w);
                let min = exocal::calibrate::solve(&p, &m.nominal_links, &lm, false);
                let mut stops = serde_json::Map::new();
                for ls in [LineSearchKind::MoreThuente, LineSearchKind::Interpolating] {
                    let mut bs = cal.solver.bfgs.clone();
                    bs.line_search = ls;
                    let (r, counts) = bfgs::solve_counted(&p, &m.nominal_links, &bs, false);
                    // Trials: every cost call but BFGS's one at the start.
                    let trials = counts.cost_calls.saturating_sub(1) as f64 / r.iterations.max(1) as f64;
                    let name = format!("{ls:?}");
                    println!(
                        "| {} {d} {wname} | {name} | {} | {} | {} | {:.1} | {:.2} | {:.2} % | {:.1} |",
                        s.id,
                        r.termination,
                        r.evaluations,
                        r.iterations,
                        r.evaluations as f64 / r.iterations.max(1) as f64,
                        trials,
                        100.0 * (r.cost / min.cost - 1.0),
                        free_coordinate(m.kind, &r.x)
                    );
                    stops.insert(
                        name,
                        json!({"links": r.x, "cost": r.cost, "iterations": r.iterations,
                               "evaluations": r.evaluations, "termination": r.termination.to_string(),
                               "cost_calls": counts.cost_calls, "gradient_calls": counts.gradient_calls,
                               "skipped_updates": counts.skipped_updates}),
                    );
                }
                let sensors = |v: &[exocal::model::Sensors]| -> Vec<[f64; 5]> {
                    v.iter().map(|s| [s.alpha2, s.beta2, s.gamma2, s.delta1, s.delta2]).collect()
                };
                let problem = json!({
                    "digit": format!("{} {d} {wname}", s.id),
                    "kind": if k == 6 { "finger" } else { "thumb" },
                    "b1": m.b1, "psi0": m.psi0, "loop2": [m.loop2.0, m.loop2.1],
                    "loop3": m.loop3.map(|(d, a)| vec![d, a]),
                    "l2": l2,
                    "nominal_links": m.nominal_links,
                    "weights": w,
                    "normalisation": cal.normalisation,
                    "prior": p.prior(),
                    "flat": sensors(&data.flat.sensors),
                    "mcp": sensors(&data.mcp.sensors),
                    "solver": cal.solver,
                    "exocal": {"links": min.x, "cost": min.cost, "iterations": min.iterations,
                               "termination": min.termination.to_string()},
                    "exocal_bfgs": stops,
                    "free_nominal": free_coordinate(m.kind, &m.nominal_links),
                    "free_min": free_coordinate(m.kind, &min.x),
                });
                let file = out_dir.join(format!("{}-{d}-{wname}.json", s.id));
                std::fs::write(file, serde_json::to_string(&problem).unwrap()).unwrap();
            }
        }
    }
    let s = &subjects[0];
    let m = device.digit(Digit::Index).unwrap();
    let l2 = segments(s, m)[1];
    let p = DigitInput::new(m, &s.calibration[&Digit::Index], s.hand_length_cm, l2, cal).problem(&[1.0; 6]);
    for ls in [LineSearchKind::MoreThuente, LineSearchKind::Interpolating] {
        let mut bs = cal.solver.bfgs.clone();
        bs.line_search = ls;
        c.bench_function(&format!("bfgs_paper_exact_{ls:?}_{}_index_even", s.id), |b| {
            b.iter(|| bfgs::solve(&p, black_box(&m.nominal_links), &bs, false))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
