//! Solve a unimodular quadratic program instance (the JSON format of `tests/data/`):
//!
//! `cargo run --release -p manifold-opt --example uqp -- --instance FILE [--solver cg-pr|cg-hs|cg-fr|cg-hz|cg-pymanopt|sd|power|power+cg] [--initial quadratic|adaptive] [--switch REL] [--starts K] --json`
//!
//! Starts from the stored `a0` (or from the first `K` stored multi-start phases with
//! `--starts K`, keeping the best) and prints one JSON line; `seconds` is the median of 7 solves
//! in this process (the first, warm-up solve is not counted).

use std::time::Instant;

use manifold_opt::instance::UqpInstance;
use manifold_opt::{
    Armijo, BetaRule, ComplexCircle, ConjugateGradient, InitialStep, MultiStart, PhasePowerIteration,
    PowerThenCg, QuadraticForm, Solution, Solver, SteepestDescent,
};

enum Choice {
    Cg(ConjugateGradient),
    Sd(SteepestDescent),
    Power(PhasePowerIteration),
    PowerCg(PowerThenCg),
}

fn run<V: Solver<ComplexCircle> + Sync>(
    v: &V,
    inst: &UqpInstance,
    starts: usize,
) -> Result<(Solution<faer::c64>, usize), String> {
    let m = ComplexCircle::new(inst.dim());
    let p = QuadraticForm::maximize_dense(inst.r.as_ref());
    if starts == 0 {
        let s = v.solve(&m, &mut p.clone(), &inst.a0).map_err(|e| e.to_string())?;
        let evals = s.info.cost_evaluations;
        Ok((s, evals))
    } else {
        let k = starts.min(inst.starts_phases.len());
        let ms = MultiStart::new(
            inst.starts_phases[..k].iter().map(|ph| ComplexCircle::from_phases(ph)).collect(),
        )
        .map_err(|e| e.to_string())?;
        let r = ms.run(&m, &p, v).map_err(|e| e.to_string())?;
        Ok((r.best, r.cost_evaluations))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |k: &str| args.iter().position(|a| a == k).and_then(|i| args.get(i + 1)).cloned();
    let Some(path) = get("--instance") else {
        eprintln!(
            "usage: uqp --instance FILE [--solver NAME] [--initial quadratic|adaptive] [--starts K] --json"
        );
        std::process::exit(2);
    };
    let inst = match UqpInstance::from_file(std::path::Path::new(&path)) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let initial = match get("--initial").as_deref() {
        None | Some("quadratic") => InitialStep::Quadratic,
        Some("adaptive") => InitialStep::Adaptive,
        Some(o) => {
            eprintln!("error: unknown --initial {o}");
            std::process::exit(2);
        }
    };
    let ls = Armijo::default().initial(initial).expect("valid");
    let cg = |b| ConjugateGradient::new(b).line_search(ls);
    let solver = match get("--solver").as_deref().unwrap_or("power+cg") {
        "cg-pr" => Choice::Cg(cg(BetaRule::PolakRibiere)),
        "cg-hs" => Choice::Cg(cg(BetaRule::HestenesStiefel)),
        "cg-fr" => Choice::Cg(cg(BetaRule::FletcherReeves)),
        "cg-hz" => Choice::Cg(cg(BetaRule::HagerZhang)),
        "cg-pymanopt" => Choice::Cg(ConjugateGradient::pymanopt()),
        "sd" => Choice::Sd(SteepestDescent { line_search: ls, ..Default::default() }),
        "power" => Choice::Power(PhasePowerIteration::default()),
        "power+cg" => {
            let mut v = PowerThenCg { cg: cg(BetaRule::HestenesStiefel), ..Default::default() };
            if let Some(sw) = get("--switch").and_then(|s| s.parse::<f64>().ok()) {
                // The default's other switch rules (rate, iteration cap) are kept.
                v.power = v.power.rel_tol(sw).expect("valid switch");
            }
            Choice::PowerCg(v)
        }
        o => {
            eprintln!("error: unknown --solver {o}");
            std::process::exit(2);
        }
    };
    let starts: usize = get("--starts").map(|s| s.parse().unwrap_or(0)).unwrap_or(0);
    let once = || match &solver {
        Choice::Cg(v) => run(v, &inst, starts),
        Choice::Sd(v) => run(v, &inst, starts),
        Choice::Power(v) => run(v, &inst, starts),
        Choice::PowerCg(v) => run(v, &inst, starts),
    };
    let (sol, evals) = match once() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let mut times: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            let _ = std::hint::black_box(once());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"objective\": {}, \"iterations\": {}, \"cost_evaluations\": {}, \"gradient_evaluations\": {}, \"hessian_evaluations\": {}, \"grad_norm\": {}, \"stop\": \"{}\", \"seconds\": {}}}",
        -sol.cost,
        sol.info.iterations,
        evals,
        sol.info.gradient_evaluations,
        sol.info.hessian_evaluations,
        sol.info.grad_norm,
        sol.info.stop.name(),
        times[times.len() / 2]
    );
}
