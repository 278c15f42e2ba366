//! The partition `N = N_d · N_t · N_s` of docs/model.md §4.

use crate::HybridError;

/// How `N` elements are wired to `N_d` RF chains through `N_t` TTDs per chain, each TTD
/// feeding `N_s` contiguous elements (docs/model.md §4).
///
/// Element `n` belongs to chain `i(n) = n / (N_t N_s)` and to TTD `l(n) = (n / N_s) mod N_t`;
/// its TTD group index is `g(n) = n / N_s = i·N_t + l`.
///
/// ```
/// use hybrid_array::Partition;
/// let p = Partition::new(256, 8, 16).unwrap();
/// assert_eq!(p.elements_per_ttd(), 2);
/// assert_eq!((p.chain_of(255), p.ttd_of(255)), (7, 15));
/// assert!(Partition::new(256, 3, 16).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Partition {
    rf_chains: usize,
    ttds_per_chain: usize,
    elements_per_ttd: usize,
}

impl Partition {
    /// The partition of `elements` into `rf_chains` chains of `ttds_per_chain` TTDs each;
    /// `N_s = N / (N_d N_t)` must be a whole number ≥ 1.
    pub fn new(elements: usize, rf_chains: usize, ttds_per_chain: usize) -> Result<Self, HybridError> {
        if elements == 0 {
            return Err(HybridError::ZeroCount { name: "array.elements" });
        }
        if rf_chains == 0 {
            return Err(HybridError::ZeroCount { name: "hybrid.rf_chains" });
        }
        if ttds_per_chain == 0 {
            return Err(HybridError::ZeroCount { name: "hybrid.ttds_per_chain" });
        }
        // A product that overflows is larger than any `N`, so it cannot divide it.
        let groups = rf_chains.checked_mul(ttds_per_chain);
        let Some(groups) = groups.filter(|&g| elements.is_multiple_of(g)) else {
            return Err(HybridError::PartitionDoesNotDivide { elements, rf_chains, ttds_per_chain });
        };
        Ok(Self { rf_chains, ttds_per_chain, elements_per_ttd: elements / groups })
    }

    /// The fully digital partition `N_d = N, N_t = N_s = 1` (docs/model.md §4).
    pub fn fully_digital(elements: usize) -> Result<Self, HybridError> {
        Self::new(elements, elements, 1)
    }

    /// `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.rf_chains
    }

    /// `N_t`.
    pub fn ttds_per_chain(&self) -> usize {
        self.ttds_per_chain
    }

    /// `N_s`.
    pub fn elements_per_ttd(&self) -> usize {
        self.elements_per_ttd
    }

    /// Elements per RF chain, `N_t N_s` (also `Q_m Q_mᴴ = N_t N_s I`).
    pub fn elements_per_chain(&self) -> usize {
        self.ttds_per_chain * self.elements_per_ttd
    }

    /// Number of TTDs, `N_d N_t`.
    pub fn ttds(&self) -> usize {
        self.rf_chains * self.ttds_per_chain
    }

    /// `N`.
    pub fn elements(&self) -> usize {
        self.ttds() * self.elements_per_ttd
    }

    /// Chain `i(n)` of element `n`.
    pub fn chain_of(&self, n: usize) -> usize {
        n / self.elements_per_chain()
    }

    /// TTD `l(n)` of element `n` within its chain.
    pub fn ttd_of(&self, n: usize) -> usize {
        (n / self.elements_per_ttd) % self.ttds_per_chain
    }
}
