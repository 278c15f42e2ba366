//! Bit-identity across instruction sets (docs/decisions.md entry 25) of the pulp kernels of
//! ap-mle and of the estimator built on them: the packed quadratic forms of the per-user
//! likelihood (`UserLikelihood::value`, `N_d ≤ 16`), the coarse stage's exact statistics
//! (`CoarseSearch::candidates`) and Algorithm 1 end to end (`Localizer::localize`, which also
//! runs the distance, derivative and combined-steering kernels), and the planar coarse stage and
//! planar Algorithm 1 (`ap_mle::planar`). Each is run through every
//! instruction set this CPU has (`nf_channel::simd::with_isa`) and must give exactly the bits of
//! pulp's scalar fallback. Chain counts `N_d` cover one, two and four vectors of 4 and 8 lanes
//! (the vectorised forms) and the others (the scalar loop), and `N_d > 16` (the subspace path).

use ap_mle::search::CoarseSearch;
use ap_mle::{ApParams, Localizer, Projector, SearchParams, SearchRegion, UserLikelihood, synthesize};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::simd::{Isa, with_isa};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, trial_rng};

/// The vector instruction sets this CPU has, to compare with `Isa::Scalar`.
fn vector_isas() -> Vec<Isa> {
    let isas = Isa::vector_choices();
    let names: Vec<&str> = isas.iter().map(|i| i.resolved_name().unwrap_or("?")).collect();
    eprintln!("compared with scalar: {names:?}");
    isas
}

/// Under `NFLOC_SIMD` (as `.ci/scalar-check` runs this file), the kernels really run on the
/// instruction set it names: a misspelt or ignored variable fails here instead of letting a
/// comparison of a run with itself pass.
#[test]
fn env_choice_is_honoured() {
    use nf_channel::simd::{ENV_VAR, active, env_isa};
    let Ok(value) = std::env::var(ENV_VAR) else { return };
    let isa = env_isa().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(isa, Isa::parse(&value).unwrap());
    assert_eq!(Some(active()), isa.resolved_name(), "{ENV_VAR}={value}");
    // Rayon workers (the Monte Carlo threads) use the same choice.
    let on_worker = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(active);
    assert_eq!(Some(on_worker), isa.resolved_name(), "{ENV_VAR}={value} on a rayon worker");
    eprintln!("{ENV_VAR}={value}: kernels on {}", active());
}

/// The helper's premise: inside [`on`], work handed to rayon (a join, as the refinement's probes
/// do, and a parallel iterator, as the screenings do) runs on the chosen instruction set, so the
/// end-to-end comparisons below compare every kernel of a run. On the global pool, from the test
/// thread, neither would.
#[test]
fn the_choice_reaches_the_estimators_rayon_work() {
    use rayon::prelude::*;
    let on_scalar = on(Isa::Scalar, || {
        let (a, b) = rayon::join(nf_channel::simd::active, nf_channel::simd::active);
        let many: Vec<&str> = (0..64).into_par_iter().map(|_| nf_channel::simd::active()).collect();
        (a, b, many)
    });
    assert_eq!((on_scalar.0, on_scalar.1), ("scalar", "scalar"));
    assert!(on_scalar.2.iter().all(|&a| a == "scalar"), "{:?}", on_scalar.2);
}

/// `f` on `isa`, inside a one-thread rayon pool. `with_isa` sets the calling thread only, and
/// the estimator hands work to rayon (the screenings of a search, the refinement's probes:
/// docs/decisions.md entry 82); on a pool of one thread that work runs on the thread that `f`
/// runs on, so every kernel of the run is on `isa` (on the global pool, half of the refinement's
/// probes would run on a worker with the process-wide choice, and a comparison with scalar would
/// partly compare native with itself).
fn on<R: Send>(isa: Isa, f: impl FnOnce() -> R + Send) -> R {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool");
    pool.install(|| with_isa(isa, f).expect("available"))
}

fn polar_bits(p: &[Polar]) -> Vec<[u64; 2]> {
    p.iter().map(|p| [p.range_m.to_bits(), p.angle_rad.to_bits()]).collect()
}

/// A scenario of `users` (1 or 2) users (inside the default search region for 64 elements,
/// 0.5–1.99 m) on about `n` elements (rounded down to a multiple of
/// `nd`) with `nd` chains (`N_t = 1`), 4 subcarriers, 8 snapshots, 10 dB.
fn setup(n: usize, nd: usize, users: usize) -> (Scenario, Combiner) {
    let n = (n / nd).max(1) * nd;
    let all = [Polar::new(0.8, 0.25), Polar::new(1.3, -0.35)];
    let sc = Scenario::new(
        Ula::new(n, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        all[..users].to_vec(),
        8,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let a =
        AnalogConfig::random(Partition::new(n, nd, 1).unwrap(), 5e-9, &mut trial_rng(11, nd as u64)).unwrap();
    let comb = Combiner::new(&a, sc.band());
    (sc, comb)
}

/// `N_d` with their forms: 4, 8, 16 = one, two or four vectors of 4 lanes (AVX2) and 8, 16 one
/// or two of 8 (AVX-512); 1, 2, 3, 5, 7, 12 the scalar loop on at least one width.
const CHAINS: [usize; 10] = [1, 2, 3, 4, 5, 7, 8, 12, 16, 32];

#[test]
fn per_user_likelihood_is_bit_identical_across_instruction_sets() {
    let isas = vector_isas();
    for &nd in &CHAINS {
        let users = if nd >= 3 { 2 } else { 1 };
        let (sc, comb) = setup(64, nd, users);
        let obs = synthesize(&sc, &comb, &mut trial_rng(5, nd as u64));
        let mut projs = vec![Projector::identity(nd)];
        if users == 2 {
            projs.push(Projector::complement_of(sc.ula(), &comb, &sc.users()[1..]).unwrap());
        }
        let points =
            [Polar::new(0.8, 0.25), Polar::new(0.55, 0.1), Polar::new(2.5, -0.6), Polar::new(1.3, -0.35)];
        for (j, proj) in projs.iter().enumerate() {
            let run = |isa| {
                on(isa, || {
                    let mut ev = UserLikelihood::new();
                    let mut v = Vec::new();
                    for &p in &points {
                        v.push(ev.value(sc.ula(), &comb, &obs, p, proj).to_bits());
                        let (f, g) = ev.value_grad(sc.ula(), &comb, &obs, p, proj);
                        v.extend([f.to_bits(), g[0].to_bits(), g[1].to_bits()]);
                    }
                    v
                })
            };
            let scalar = run(Isa::Scalar);
            assert!(scalar.iter().all(|b| f64::from_bits(*b).is_finite()), "N_d = {nd}");
            for &isa in &isas {
                assert_eq!(run(isa), scalar, "N_d = {nd}, projector {j}: {} differs from scalar", isa.name());
            }
        }
    }
}

#[test]
fn coarse_candidates_are_bit_identical_across_instruction_sets() {
    let isas = vector_isas();
    // (One chain cannot localise even one user: K < N_d.)
    for &nd in &CHAINS[1..] {
        let (sc, comb) = setup(64, nd, 1);
        let obs = synthesize(&sc, &comb, &mut trial_rng(6, nd as u64));
        let region = SearchRegion::default_for(sc.ula(), sc.band());
        let proj = Projector::identity(nd);
        let run = |isa| {
            on(isa, || {
                let mut cs = CoarseSearch::new(sc.ula(), &comb, &SearchParams::default()).unwrap();
                polar_bits(&cs.candidates(sc.ula(), &comb, &obs, &proj, &region, 16))
            })
        };
        let scalar = run(Isa::Scalar);
        assert!(!scalar.is_empty(), "N_d = {nd}: no candidate");
        for &isa in &isas {
            assert_eq!(run(isa), scalar, "N_d = {nd}: {} differs from scalar", isa.name());
        }
    }
}

#[test]
fn algorithm_1_is_bit_identical_across_instruction_sets() {
    let isas = vector_isas();
    for &nd in &[3, 4, 8, 12, 16, 32] {
        let (sc, comb) = setup(64, nd, 2);
        let region = SearchRegion::default_for(sc.ula(), sc.band());
        for trial in 0..2u64 {
            let obs = synthesize(&sc, &comb, &mut trial_rng(8, trial));
            let run = |isa| {
                on(isa, || {
                    let mut loc = Localizer::new(sc.ula(), &comb, ApParams::default()).unwrap();
                    let (est, info) = loc.localize(sc.ula(), &comb, &obs, 2, &region).unwrap();
                    let track: Vec<u64> = info.steps.iter().map(|s| s.log_likelihood.to_bits()).collect();
                    (polar_bits(&est), track, info.sweeps, info.converged)
                })
            };
            let scalar = run(Isa::Scalar);
            for &isa in &isas {
                assert_eq!(run(isa), scalar, "N_d = {nd}, trial {trial}: {} differs from scalar", isa.name());
            }
        }
    }
}

/// The planar coarse stage (its harmonic forms, `N_d ≤ 16`) and the planar Algorithm 1 end to end
/// give the scalar bits on every instruction set: 16 × 4 elements, chains of half a row
/// (`N_d = 8`) and of two rows (`N_d = 2`, a chain spanning rows), with and without a user
/// projected out, and `K = 2` through `PlanarLocalizer::localize` at `N_d = 8`.
#[test]
fn planar_search_is_bit_identical_across_instruction_sets() {
    use ap_mle::planar::{
        PlanarCoarseSearch, PlanarLocalizer, PlanarRegion, planar_projector, synthesize_planar,
    };
    use nf_channel::{PlanarScenario, Spherical, Ura};
    let isas = vector_isas();
    let ura = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = vec![Spherical::new(0.6, 0.4, 0.15), Spherical::new(0.8, -0.3, -0.2)];
    let sc = PlanarScenario::new(ura, band, users.clone(), 64, Snr::from_db(20.0).unwrap()).unwrap();
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    let bits = |s: &[Spherical]| -> Vec<[u64; 3]> {
        s.iter().map(|p| [p.range_m.to_bits(), p.azimuth_rad.to_bits(), p.elevation_rad.to_bits()]).collect()
    };
    for (nd, nt) in [(8, 2), (2, 4)] {
        let part = Partition::new(64, nd, nt).unwrap();
        let comb = Combiner::new(&AnalogConfig::unit(part, 5e-9).unwrap(), sc.band());
        let obs = synthesize_planar(&sc, &comb, &mut trial_rng(9, nd as u64));
        let projs = [Projector::identity(nd), planar_projector(sc.ura(), &comb, &users[..1]).unwrap()];
        let run = |isa| {
            on(isa, || {
                let mut cs = PlanarCoarseSearch::new(sc.ura(), &comb, &SearchParams::default()).unwrap();
                let mut out: Vec<[u64; 3]> = projs
                    .iter()
                    .flat_map(|p| bits(&cs.candidates(sc.ura(), &comb, &obs, p, &region, 32)))
                    .collect();
                if nd > 2 {
                    let mut loc = PlanarLocalizer::new(sc.ura(), &comb, ApParams::default()).unwrap();
                    let (est, info) = loc.localize(sc.ura(), &comb, &obs, 2, &region).unwrap();
                    out.extend(bits(&est));
                    out.push([info.log_likelihood.to_bits(), info.sweeps as u64, u64::from(info.converged)]);
                }
                out
            })
        };
        let scalar = run(Isa::Scalar);
        assert!(scalar.len() >= 20, "N_d = {nd}: {} candidates", scalar.len());
        for &isa in &isas {
            assert_eq!(run(isa), scalar, "N_d = {nd}: {} differs from scalar", isa.name());
        }
    }
}
