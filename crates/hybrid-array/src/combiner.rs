//! The structured combiner `Q_m = T_m A` of docs/model.md §4, applied in O(N) per subcarrier.

#![allow(non_snake_case)]

use std::f64::consts::TAU;

use faer::{Col, ColRef, Mat, MatMut, MatRef, c64};
use nf_channel::Band;

use crate::{AnalogConfig, Partition};

/// The combiners `Q_m` of all subcarriers of a band for one analog configuration:
/// `Q_m[i, n] = exp(+j2π f_m t_{i,l(n)}) · a_n` if `i = i(n)`, else 0 (docs/model.md §4).
///
/// It stores `a_n` and the `M × N_d N_t` TTD phasors, never the dense `N_d × N` matrices.
///
/// ```
/// use hybrid_array::{AnalogConfig, Combiner, Partition};
/// use nf_channel::Band;
/// let p = Partition::new(16, 2, 4).unwrap();
/// let band = Band::new(300e9, 30e9, 4).unwrap();
/// let q = Combiner::new(&AnalogConfig::unit(p, 5e-9).unwrap(), &band);
/// let x = faer::Col::<faer::c64>::from_fn(16, |_| faer::c64::new(1.0, 0.0));
/// let y = q.apply(0, x.as_ref());
/// assert!((y[0].re - 8.0).abs() < 1e-12); // 8 elements per chain
/// ```
#[derive(Debug, Clone)]
pub struct Combiner {
    partition: Partition,
    freqs_hz: Vec<f64>,
    spacing_hz: f64,
    ps: Vec<c64>,
    /// `ttd[m * N_d N_t + g] = exp(+j2π f_m t_g)`.
    ttd: Vec<c64>,
    /// The kernel's element order ("lane order"): position `t = j N_d + i` holds element
    /// `n = i N_t N_s + j`, the `j`-th element of chain `i`, so that the `N_d` chain sums over a
    /// chain's elements become sums of `N_t N_s` contiguous rows of length `N_d` (vertical,
    /// vectorisable additions).
    lanes: Vec<usize>,
    /// In lane order, `exp(+j2π (B/M) t_{g(n)})`: the TTD phasor's step from one subcarrier to
    /// the next, split into real and imaginary parts.
    step_re: Vec<f64>,
    step_im: Vec<f64>,
    /// In lane order, `Q_0[i(n), n]`, split into real and imaginary parts.
    q0_re: Vec<f64>,
    q0_im: Vec<f64>,
}

impl Combiner {
    /// The combiners of `band`'s subcarriers for `analog`.
    pub fn new(analog: &AnalogConfig, band: &Band) -> Self {
        let partition = analog.partition();
        let freqs_hz = band.frequencies_hz();
        let ttd: Vec<c64> = freqs_hz
            .iter()
            .flat_map(|&f| analog.delays_s().iter().map(move |&t| c64::from_polar(1.0, TAU * f * t)))
            .collect();
        let ns = partition.elements_per_ttd();
        let (nd, per_chain) = (partition.rf_chains(), partition.elements_per_chain());
        let lanes: Vec<usize> = (0..partition.elements()).map(|t| (t % nd) * per_chain + t / nd).collect();
        let ttd_step: Vec<c64> = lanes
            .iter()
            .map(|&n| c64::from_polar(1.0, TAU * band.spacing_hz() * analog.delays_s()[n / ns]))
            .collect();
        let q0: Vec<c64> = lanes.iter().map(|&n| analog.phase_shifters()[n] * ttd[n / ns]).collect();
        Self {
            lanes,
            partition,
            spacing_hz: band.spacing_hz(),
            freqs_hz,
            ps: analog.phase_shifters().to_vec(),
            ttd,
            step_re: ttd_step.iter().map(|z| z.re).collect(),
            step_im: ttd_step.iter().map(|z| z.im).collect(),
            q0_re: q0.iter().map(|z| z.re).collect(),
            q0_im: q0.iter().map(|z| z.im).collect(),
        }
    }

    /// The partition.
    pub fn partition(&self) -> Partition {
        self.partition
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.freqs_hz.len()
    }

    /// Subcarrier frequencies, Hz.
    pub fn frequencies_hz(&self) -> &[f64] {
        &self.freqs_hz
    }

    /// `N_t N_s`: `Q_m Q_mᴴ = N_t N_s I`.
    pub fn gain(&self) -> f64 {
        self.partition.elements_per_chain() as f64
    }

    /// The phase shifters `a_n`.
    pub fn phase_shifters(&self) -> &[c64] {
        &self.ps
    }

    /// The TTD phasors `exp(+j2π f_m t_{i,l})` of subcarrier `m`, chain-major (length `N_d N_t`).
    pub fn ttd_phasors(&self, m: usize) -> &[c64] {
        let g = self.partition.ttds();
        &self.ttd[m * g..(m + 1) * g]
    }

    /// `out ← Q_m x`: `y_i = Σ_l exp(j2πf_m t_{i,l}) Σ_{n∈(i,l)} a_n x_n` (paper eq. (10)), O(N).
    ///
    /// # Panics
    /// If `x.len() ≠ N` or `out.len() ≠ N_d`.
    #[track_caller]
    pub fn apply_into(&self, m: usize, x: &[c64], out: &mut [c64]) {
        let p = self.partition;
        assert_eq!(x.len(), p.elements(), "input length must be N");
        assert_eq!(out.len(), p.rf_chains(), "output length must be N_d");
        let ns = p.elements_per_ttd();
        let nt = p.ttds_per_chain();
        let t = self.ttd_phasors(m);
        for (i, o) in out.iter_mut().enumerate() {
            let mut acc = c64::new(0.0, 0.0);
            for l in 0..nt {
                let g = i * nt + l;
                let lo = g * ns;
                let mut s = c64::new(0.0, 0.0);
                for (a, xn) in self.ps[lo..lo + ns].iter().zip(&x[lo..lo + ns]) {
                    s += a * xn;
                }
                acc += t[g] * s;
            }
            *o = acc;
        }
    }

    /// `Q_m x` as a new column.
    pub fn apply(&self, m: usize, x: ColRef<'_, c64>) -> Col<c64> {
        let xv: Vec<c64> = x.iter().copied().collect();
        let mut out = vec![c64::new(0.0, 0.0); self.partition.rf_chains()];
        self.apply_into(m, &xv, &mut out);
        Col::from_fn(out.len(), |i| out[i])
    }

    /// `out ← Q_m X` for a block of snapshots (`N × L` to `N_d × L`), O(N L).
    ///
    /// # Panics
    /// If the shapes disagree with the partition.
    #[track_caller]
    pub fn apply_block_into(&self, m: usize, X: MatRef<'_, c64>, mut out: MatMut<'_, c64>) {
        let p = self.partition;
        assert_eq!(X.nrows(), p.elements(), "input rows must be N");
        assert_eq!((out.nrows(), out.ncols()), (p.rf_chains(), X.ncols()), "output must be N_d × L");
        let mut x = vec![c64::new(0.0, 0.0); p.elements()];
        let mut y = vec![c64::new(0.0, 0.0); p.rf_chains()];
        for l in 0..X.ncols() {
            for (n, v) in x.iter_mut().enumerate() {
                *v = X[(n, l)];
            }
            self.apply_into(m, &x, &mut y);
            for (i, v) in y.iter().enumerate() {
                out[(i, l)] = *v;
            }
        }
    }

    /// `Q_m X` as a new `N_d × L` matrix.
    pub fn apply_block(&self, m: usize, X: MatRef<'_, c64>) -> Mat<c64> {
        let mut out = Mat::zeros(self.partition.rf_chains(), X.ncols());
        self.apply_block_into(m, X, out.as_mut());
        out
    }

    /// `out ← Q_mᴴ y`: `(Q_mᴴ y)_n = conj(a_n) exp(−j2πf_m t_{i(n),l(n)}) y_{i(n)}`, O(N).
    ///
    /// # Panics
    /// If `y.len() ≠ N_d` or `out.len() ≠ N`.
    #[track_caller]
    pub fn apply_adjoint_into(&self, m: usize, y: &[c64], out: &mut [c64]) {
        let p = self.partition;
        assert_eq!(y.len(), p.rf_chains(), "input length must be N_d");
        assert_eq!(out.len(), p.elements(), "output length must be N");
        let ns = p.elements_per_ttd();
        let nt = p.ttds_per_chain();
        let t = self.ttd_phasors(m);
        for (n, o) in out.iter_mut().enumerate() {
            let g = n / ns;
            *o = (self.ps[n] * t[g]).conj() * y[g / nt];
        }
    }

    /// `Q_mᴴ y` as a new column.
    pub fn apply_adjoint(&self, m: usize, y: ColRef<'_, c64>) -> Col<c64> {
        let yv: Vec<c64> = y.iter().copied().collect();
        let mut out = vec![c64::new(0.0, 0.0); self.partition.elements()];
        self.apply_adjoint_into(m, &yv, &mut out);
        Col::from_fn(out.len(), |i| out[i])
    }

    /// The dense `N_d × N` matrix `Q_m`. **For tests and oracles only**: hot paths use the
    /// structured products above.
    pub fn to_dense(&self, m: usize) -> Mat<c64> {
        let p = self.partition;
        let t = self.ttd_phasors(m);
        Mat::from_fn(p.rf_chains(), p.elements(), |i, n| {
            if p.chain_of(n) == i { t[n / p.elements_per_ttd()] * self.ps[n] } else { c64::new(0.0, 0.0) }
        })
    }

    /// In lane order, `exp(+j2π (B/M) t_{g(n)})` as (re, im) planes.
    pub(crate) fn ttd_steps(&self) -> (&[f64], &[f64]) {
        (&self.step_re, &self.step_im)
    }

    /// In lane order, `Q_m[i(n), n]` as (re, im) planes: stored for `m = 0`, computed otherwise.
    pub(crate) fn element_weights(
        &self,
        m: usize,
    ) -> (std::borrow::Cow<'_, [f64]>, std::borrow::Cow<'_, [f64]>) {
        use std::borrow::Cow;
        if m == 0 {
            return (Cow::Borrowed(&self.q0_re), Cow::Borrowed(&self.q0_im));
        }
        let ns = self.partition.elements_per_ttd();
        let t = self.ttd_phasors(m);
        let q: Vec<c64> = self.lanes.iter().map(|&n| self.ps[n] * t[n / ns]).collect();
        (Cow::Owned(q.iter().map(|z| z.re).collect()), Cow::Owned(q.iter().map(|z| z.im).collect()))
    }

    pub(crate) fn spacing_hz(&self) -> f64 {
        self.spacing_hz
    }
}
