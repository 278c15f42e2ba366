//! Multi-start: the same solver from many points, in parallel, keeping the best.

use rayon::prelude::*;

use super::{Solution, Solver};
use crate::{Manifold, OptError, Problem};

/// Runs a solver from each of a list of starts (in parallel with rayon; the result does not
/// depend on the thread count) and keeps the lowest cost.
#[derive(Debug, Clone)]
pub struct MultiStart<S> {
    starts: Vec<Vec<S>>,
}

/// The best solution and the spread of the final costs.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiStartResult<S> {
    /// The solution of lowest cost (ties: the earliest start).
    pub best: Solution<S>,
    /// Index of the best start.
    pub best_index: usize,
    /// Final cost of every start, in order.
    pub costs: Vec<f64>,
    /// Total cost evaluations over all starts.
    pub cost_evaluations: usize,
}

impl<S: crate::Scalar> MultiStart<S> {
    /// Starts given explicitly.
    pub fn new(starts: Vec<Vec<S>>) -> Result<Self, OptError> {
        if starts.is_empty() {
            return Err(OptError::NoStarts);
        }
        Ok(Self { starts })
    }

    /// The starts.
    pub fn starts(&self) -> &[Vec<S>] {
        &self.starts
    }

    /// Solves from every start; `problem` is cloned per start.
    pub fn run<M, P, V>(&self, manifold: &M, problem: &P, solver: &V) -> Result<MultiStartResult<S>, OptError>
    where
        M: Manifold<Scalar = S>,
        P: Problem<S> + Clone + Sync,
        V: Solver<M> + Sync,
    {
        let sols: Vec<Solution<S>> = self
            .starts
            .par_iter()
            .map(|x0| solver.solve(manifold, &mut problem.clone(), x0))
            .collect::<Result<_, _>>()?;
        let costs: Vec<f64> = sols.iter().map(|s| s.cost).collect();
        let best_index = (0..costs.len()).fold(0, |b, i| if costs[i] < costs[b] { i } else { b });
        let cost_evaluations = sols.iter().map(|s| s.info.cost_evaluations).sum();
        let best = sols.into_iter().nth(best_index).expect("non-empty");
        Ok(MultiStartResult { best, best_index, costs, cost_evaluations })
    }
}

impl MultiStart<faer::c64> {
    /// `count` starts of i.i.d. uniform phases on the complex circle from `seed` (start `i` uses
    /// its own ChaCha8 stream, so the set does not depend on the thread count).
    pub fn random_phases(n: usize, count: usize, seed: u64) -> Result<Self, OptError> {
        use rand::SeedableRng;
        let circle = crate::ComplexCircle::new(n);
        Self::new(
            (0..count as u64)
                .map(|i| {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                    rng.set_stream(i);
                    circle.random_point(&mut rng)
                })
                .collect(),
        )
    }
}
