//! Eq. (7) as a dynamical system, and the alignment targets that replace its G_k.
//!
//! Every quantity the update needs is an inner product of gradients, so the whole update is a
//! function of the Gram matrix M_ij = ⟨g_i, g_j⟩ of the per-tier gradients (plus, for the
//! held-out target, ⟨g_k, g_val⟩ and |g_val|²). The trainer returns that matrix; the simulation
//! builds it from synthetic gradients with chosen norms and pairwise cosine.
//!
//! Hand-derived condition (two tiers, |g_1| = a, |g_2| = b, cos(g_1, g_2) = c < 1, w = w_1):
//! with g = w g_1 + (1 − w) g_2,
//!   G_1 = (w a + (1 − w) b c) / |g|,   G_2 = (w a c + (1 − w) b) / |g|,
//! so one step of Eq. (7) changes log(w_1/w_2) by
//!   η (G_1 − G_2) = η (1 − c) (w_1 a − w_2 b) / |g|.
//! Tier 1 grows iff w_1 a > w_2 b, whatever c: the interior point w_1 = b / (a + b) is a repeller
//! and the weights run to the vertex of the tier with the larger w_k |g_k| at the start. The
//! same holds for K tiers with equal pairwise cosine c: G_k = (c Σ_j w_j |g_j| + (1 − c) w_k |g_k|)
//! / |g|, so the order of the G_k is the order of the w_k |g_k|, and the leader only gains.
//! Similarity only sets the speed, through the factor (1 − c).
use crate::errors::{BenchError, Result};
use serde::{Deserialize, Serialize};

/// A tier counts as collapsed onto when its weight exceeds this.
pub const COLLAPSE: f64 = 0.95;

/// What each tier's gradient is aligned with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AlignmentTarget {
    /// Eq. (7) as written: G_k = cos(g_k, Σ_j w_j g_j).
    #[default]
    Mixture,
    /// G_k = cos(g_k, g_val), g_val the gradient of the clean held-out split (DoGE-style).
    HeldOut,
    /// G_k = cos(g_k, Σ_{j≠k} w_j g_j): a tier cannot align with itself.
    LeaveOneOut,
}

impl AlignmentTarget {
    pub fn as_str(self) -> &'static str {
        match self {
            AlignmentTarget::Mixture => "mixture",
            AlignmentTarget::HeldOut => "heldout",
            AlignmentTarget::LeaveOneOut => "loo",
        }
    }
}

impl std::str::FromStr for AlignmentTarget {
    type Err = BenchError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "mixture" => Ok(AlignmentTarget::Mixture),
            "heldout" | "held-out" => Ok(AlignmentTarget::HeldOut),
            "loo" | "leave-one-out" => Ok(AlignmentTarget::LeaveOneOut),
            _ => Err(BenchError::unknown(
                "alignment target",
                s,
                &["mixture", "heldout", "loo"],
            )),
        }
    }
}

/// Inner products of the per-tier gradients (and of a held-out gradient).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gram {
    /// K × K, M_ij = ⟨g_i, g_j⟩.
    pub tiers: Vec<Vec<f64>>,
    /// (⟨g_k, g_val⟩ per tier, |g_val|²), when a held-out gradient was taken.
    pub heldout: Option<(Vec<f64>, f64)>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Gram {
    /// From explicit gradient vectors (all of one length).
    pub fn from_vectors(tiers: &[Vec<f64>], heldout: Option<&[f64]>) -> Result<Gram> {
        let d = tiers.first().map_or(0, Vec::len);
        if tiers.iter().any(|g| g.len() != d) || heldout.is_some_and(|v| v.len() != d) {
            return Err(BenchError::invalid(
                "gradients",
                "gradient vectors of different lengths",
            ));
        }
        let m = tiers
            .iter()
            .map(|a| tiers.iter().map(|b| dot(a, b)).collect())
            .collect();
        let h = heldout.map(|v| (tiers.iter().map(|g| dot(g, v)).collect(), dot(v, v)));
        Gram::new(m, h)
    }

    /// From a row-major (K [+ 1])² matrix whose last row/column is the held-out gradient when
    /// `with_heldout` (the trainer's `gradient_gram` layout).
    pub fn from_flat(k: usize, flat: &[f64], with_heldout: bool) -> Result<Gram> {
        let n = k + usize::from(with_heldout);
        if flat.len() != n * n {
            return Err(BenchError::invalid(
                "gradient gram",
                format!("{} entries for a {n} x {n} matrix", flat.len()),
            ));
        }
        let at = |i: usize, j: usize| flat[i * n + j];
        let m = (0..k).map(|i| (0..k).map(|j| at(i, j)).collect()).collect();
        let h = with_heldout.then(|| ((0..k).map(|i| at(i, k)).collect(), at(k, k)));
        Gram::new(m, h)
    }

    /// The symmetrised cross Gram M = (G_A G_Bᵀ + G_B G_Aᵀ)/2 of two independent alignment
    /// mini-batches per tier (row-major K × K, the trainer's two-batch `gradient_gram`):
    /// M_ij = (⟨g_i^A, g_j^B⟩ + ⟨g_i^B, g_j^A⟩)/2. Because the batches' noises are independent
    /// with mean zero, E[M] is the Gram of the true mean gradients, the diagonal included (a
    /// one-batch |g_k|² is biased up by tr(Cov)/n). M itself need not be positive
    /// semi-definite (⟨g_k^A, g_k^B⟩ ≤ 0 where noise dominates), so no such check: only
    /// finiteness and symmetry. [`alignments`] gives G_k = 0 where a squared norm (M_kk or
    /// |Σ w_j g_j|²) is ≤ 0, and [`Gram::norms`] gives |g_k| = 0 where M_kk ≤ 0.
    pub fn from_cross_flat(k: usize, flat: &[f64]) -> Result<Gram> {
        let g = Gram::from_flat(k, flat, false)?;
        for i in 0..k {
            for j in 0..i {
                let (a, b) = (g.tiers[i][j], g.tiers[j][i]);
                if (a - b).abs() > 1e-9 * (1.0 + a.abs().max(b.abs())) {
                    return Err(BenchError::invalid(
                        "gradient gram",
                        format!("cross Gram not symmetric: M[{i}][{j}] = {a}, M[{j}][{i}] = {b}"),
                    ));
                }
            }
        }
        Ok(g)
    }

    /// Synthetic gradients: norms |g_k|, every pair at cosine `cosine`, and optionally a unit
    /// held-out gradient at cosine `heldout[k]` to tier k. Errors if no vectors have these
    /// cosines (the matrix is not positive semi-definite).
    pub fn equicorrelated(norms: &[f64], cosine: f64, heldout: Option<&[f64]>) -> Result<Gram> {
        if norms.is_empty() {
            return Err(BenchError::invalid("norms", "no tiers"));
        }
        if norms.iter().any(|n| !n.is_finite() || *n <= 0.0) {
            return Err(BenchError::invalid(
                "norms",
                "gradient norms must be finite and > 0",
            ));
        }
        if !(-1.0..=1.0).contains(&cosine) {
            return Err(BenchError::invalid(
                "cosine",
                format!("{cosine}; must lie in [-1, 1]"),
            ));
        }
        let k = norms.len();
        let mut c = vec![vec![0.0; k]; k];
        for (i, row) in c.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j { 1.0 } else { cosine };
            }
        }
        if let Some(h) = heldout {
            if h.len() != k {
                return Err(BenchError::invalid(
                    "heldout-cosine",
                    format!("{} cosines for {k} tiers", h.len()),
                ));
            }
            if h.iter().any(|v| !(-1.0..=1.0).contains(v)) {
                return Err(BenchError::invalid(
                    "heldout-cosine",
                    "cosines must lie in [-1, 1]",
                ));
            }
            for (i, row) in c.iter_mut().enumerate() {
                row.push(h[i]);
            }
            let mut last = h.to_vec();
            last.push(1.0);
            c.push(last);
        }
        if !positive_semidefinite(&c) {
            return Err(BenchError::invalid(
                "cosine",
                "no set of vectors has these pairwise cosines (the matrix is not positive semi-definite)",
            ));
        }
        let mut scale = norms.to_vec();
        if heldout.is_some() {
            scale.push(1.0);
        }
        let flat: Vec<f64> = (0..scale.len())
            .flat_map(|i| {
                let (c, scale) = (&c, &scale);
                (0..scale.len()).map(move |j| c[i][j] * scale[i] * scale[j])
            })
            .collect();
        Gram::from_flat(k, &flat, heldout.is_some())
    }

    fn new(tiers: Vec<Vec<f64>>, heldout: Option<(Vec<f64>, f64)>) -> Result<Gram> {
        let k = tiers.len();
        let finite = tiers.iter().flatten().all(|v| v.is_finite())
            && heldout
                .as_ref()
                .is_none_or(|(v, n)| n.is_finite() && v.iter().all(|x| x.is_finite()));
        if !finite || tiers.iter().any(|r| r.len() != k) {
            return Err(BenchError::invalid(
                "gradient gram",
                "not a finite square matrix",
            ));
        }
        Ok(Gram { tiers, heldout })
    }

    pub fn k(&self) -> usize {
        self.tiers.len()
    }

    /// |g_k| per tier.
    pub fn norms(&self) -> Vec<f64> {
        (0..self.k())
            .map(|i| self.tiers[i][i].max(0.0).sqrt())
            .collect()
    }
}

/// Cholesky with a small tolerance: true iff `m` is positive semi-definite.
fn positive_semidefinite(m: &[Vec<f64>]) -> bool {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|p| l[i][p] * l[j][p]).sum();
            if i == j {
                let d = m[i][i] - s;
                if d < -1e-12 {
                    return false;
                }
                l[i][i] = d.max(0.0).sqrt();
            } else if l[j][j] > 1e-12 {
                l[i][j] = (m[i][j] - s) / l[j][j];
            } else if (m[i][j] - s).abs() > 1e-9 {
                return false;
            }
        }
    }
    true
}

/// ⟨a, b⟩ / (|a| |b|) clipped to [−1, 1] from the inner product and the squared norms; 0 when
/// either squared norm is ≤ 0 (a zero gradient, or a cross-Gram estimate that noise has pushed
/// to or below 0: no direction to align with).
fn cosine(dot: f64, n2a: f64, n2b: f64) -> f64 {
    if n2a > 0.0 && n2b > 0.0 {
        (dot / (n2a.sqrt() * n2b.sqrt())).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// G_k for every tier under `target` at weights `w` (length K). A zero norm gives G_k = 0.
pub fn alignments(gram: &Gram, w: &[f64], target: AlignmentTarget) -> Result<Vec<f64>> {
    let k = gram.k();
    if w.len() != k {
        return Err(BenchError::invalid(
            "weights",
            format!("{} weights for {k} tiers (K mismatch)", w.len()),
        ));
    }
    let m = &gram.tiers;
    // ⟨g_k, Σ_{j∈S} w_j g_j⟩ and |Σ_{j∈S} w_j g_j|² over the tiers `keep` admits.
    let combo = |i: usize, keep: &dyn Fn(usize) -> bool| {
        let d: f64 = (0..k).filter(|&j| keep(j)).map(|j| w[j] * m[i][j]).sum();
        let n2: f64 = (0..k)
            .filter(|&a| keep(a))
            .flat_map(|a| (0..k).filter(|&b| keep(b)).map(move |b| (a, b)))
            .map(|(a, b)| w[a] * w[b] * m[a][b])
            .sum();
        (d, n2)
    };
    (0..k)
        .map(|i| {
            let (d, n2) = match target {
                AlignmentTarget::Mixture => combo(i, &|_| true),
                AlignmentTarget::LeaveOneOut => combo(i, &|j| j != i),
                AlignmentTarget::HeldOut => {
                    let (v, n2) = gram.heldout.as_ref().ok_or_else(|| {
                        BenchError::invalid(
                            "signal",
                            "the held-out target needs the held-out gradient (no held-out split given)",
                        )
                    })?;
                    (v[i], *n2)
                }
            };
            Ok(cosine(d, m[i][i], n2))
        })
        .collect()
}

/// Lower and upper bounds w*/c and min(c w*, 1) of the anchored update.
pub fn anchor_bounds(anchor: &[f64], factor: f64) -> (Vec<f64>, Vec<f64>) {
    (
        anchor.iter().map(|a| a / factor).collect(),
        anchor.iter().map(|a| (a * factor).min(1.0)).collect(),
    )
}

/// The KL (I-)projection of `w` onto {v : w*/c ≤ v ≤ c w*, Σ v = 1}: v_k = clip(s w_k) for the
/// one scale s that makes the sum 1 (the KKT conditions of min KL(v‖w) under box constraints).
pub fn project_to_anchor(w: &[f64], anchor: &[f64], factor: f64) -> Result<Vec<f64>> {
    if !factor.is_finite() || factor < 1.0 {
        return Err(BenchError::invalid(
            "anchor-factor",
            format!("{factor}; must be finite and >= 1"),
        ));
    }
    if w.len() != anchor.len() {
        return Err(BenchError::invalid(
            "anchor",
            format!("{} weights for an anchor of {}", w.len(), anchor.len()),
        ));
    }
    let (lo, hi) = anchor_bounds(anchor, factor);
    let f = |s: f64| -> Vec<f64> {
        w.iter()
            .zip(lo.iter().zip(&hi))
            .map(|(&x, (&l, &h))| (s * x).clamp(l, h))
            .collect()
    };
    let sum = |s: f64| f(s).iter().sum::<f64>();
    if sum(0.0) > 1.0 + 1e-12 || hi.iter().sum::<f64>() < 1.0 - 1e-12 {
        return Err(BenchError::invalid(
            "anchor",
            "the anchor weights do not sum to 1",
        ));
    }
    let mut top = 1.0;
    let mut n = 0;
    while sum(top) < 1.0 {
        top *= 2.0;
        n += 1;
        if n > 2000 {
            return Err(BenchError::invalid(
                "weights",
                "the weights are zero on every tier the anchor allows",
            ));
        }
    }
    let mut bottom = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (bottom + top);
        if sum(mid) < 1.0 {
            bottom = mid;
        } else {
            top = mid;
        }
    }
    let v = f(top);
    let s: f64 = v.iter().sum();
    Ok(v.into_iter().map(|x| x / s).collect())
}

/// One simulated run of the online update on fixed gradients.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSpec {
    pub gram: Gram,
    pub init: Vec<f64>,
    pub eta: f64,
    pub updates: usize,
    pub target: AlignmentTarget,
    /// Keep the weights within this factor of `init` (the anchored variant).
    pub anchor: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// w(t) for t = 0..=updates.
    pub weights: Vec<Vec<f64>>,
    /// G_k(t) used by update t (t = 0..updates).
    pub alignments: Vec<Vec<f64>>,
    /// First update after which some tier's weight exceeds [`COLLAPSE`].
    pub collapsed_at: Option<usize>,
    /// Index of the heaviest tier at the end.
    pub leader: usize,
}

fn argmax(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

/// Runs `updates` steps of w ← w·exp(η G)/Σ (then the anchor projection) with G from `target`.
pub fn simulate(spec: &SimSpec) -> Result<Trajectory> {
    let k = spec.gram.k();
    if spec.init.len() != k {
        return Err(BenchError::invalid(
            "init",
            format!("{} weights for {k} tiers", spec.init.len()),
        ));
    }
    let s: f64 = spec.init.iter().sum();
    if spec.init.iter().any(|w| !w.is_finite() || *w < 0.0) || s <= 0.0 {
        return Err(BenchError::invalid(
            "init",
            "weights must be finite, >= 0 and not all 0",
        ));
    }
    let init: Vec<f64> = spec.init.iter().map(|w| w / s).collect();
    let mut w = init.clone();
    let mut weights = vec![w.clone()];
    let mut aligns = Vec::with_capacity(spec.updates);
    let mut collapsed_at = None;
    for t in 0..spec.updates {
        let g = alignments(&spec.gram, &w, spec.target)?;
        w = super::closed_form::eq7_step(&w, &g, spec.eta)?;
        if let Some(c) = spec.anchor {
            w = project_to_anchor(&w, &init, c)?;
        }
        if collapsed_at.is_none() && w.iter().any(|&x| x > COLLAPSE) {
            collapsed_at = Some(t + 1);
        }
        aligns.push(g);
        weights.push(w.clone());
    }
    Ok(Trajectory {
        leader: argmax(&w),
        weights,
        alignments: aligns,
        collapsed_at,
    })
}

/// The tier Eq. (7) collapses onto for equicorrelated gradients (c < 1): argmax_k w_k(0) |g_k|.
pub fn predicted_leader(gram: &Gram, init: &[f64]) -> usize {
    let v: Vec<f64> = gram.norms().iter().zip(init).map(|(n, w)| n * w).collect();
    argmax(&v)
}

/// The hand-derived change of log(w_1/w_2) in one Eq. (7) step for two tiers:
/// η (1 − c)(w_1 a − w_2 b) / |g|, |g|² = w_1² a² + w_2² b² + 2 c w_1 w_2 a b.
pub fn two_tier_log_ratio_step(a: f64, b: f64, c: f64, w1: f64, eta: f64) -> f64 {
    let w2 = 1.0 - w1;
    let g = (w1 * w1 * a * a + w2 * w2 * b * b + 2.0 * c * w1 * w2 * a * b).sqrt();
    eta * (1.0 - c) * (w1 * a - w2 * b) / g
}

/// One cell of the sweep: Eq. (7) from `init` at (η, c) for up to `max_updates` updates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepCell {
    pub eta: f64,
    pub cosine: f64,
    /// Max tier weight after each of the `checkpoints` update counts.
    pub max_weight: Vec<f64>,
    pub collapsed_at: Option<usize>,
    pub leader: usize,
}

/// The online update over a grid of η and pairwise cosine, with the max weight after each update
/// count in `checkpoints` and the first collapse within the largest. `heldout`: cos(g_k, g_val)
/// per tier, for the held-out target; a cell where no vectors have those cosines together with
/// the pairwise one is left out (the caller sees fewer cells).
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    norms: &[f64],
    init: &[f64],
    etas: &[f64],
    cosines: &[f64],
    checkpoints: &[usize],
    target: AlignmentTarget,
    heldout: Option<&[f64]>,
    anchor: Option<f64>,
) -> Result<Vec<SweepCell>> {
    let last = checkpoints.iter().copied().max().unwrap_or(0);
    let mut out = Vec::new();
    for &eta in etas {
        for &c in cosines {
            if heldout.is_some() && Gram::equicorrelated(norms, c, heldout).is_err() {
                continue;
            }
            let tr = simulate(&SimSpec {
                gram: Gram::equicorrelated(norms, c, heldout)?,
                init: init.to_vec(),
                eta,
                updates: last,
                target,
                anchor,
            })?;
            out.push(SweepCell {
                eta,
                cosine: c,
                max_weight: checkpoints
                    .iter()
                    .map(|&t| tr.weights[t].iter().copied().fold(0.0, f64::max))
                    .collect(),
                collapsed_at: tr.collapsed_at,
                leader: tr.leader,
            });
        }
    }
    Ok(out)
}

/// G_k from two independent mini-batches per tier (issue 29): `m` is the 2K×2K Gram of the
/// gradients g_1^A..g_K^A, g_1^B..g_K^B (row-major). With g^X = Σ_j w_j g_j^X, every term below
/// is an unbiased estimate of its noise-free counterpart, because the two batches' noises are
/// independent and have mean zero: ⟨g_k, g⟩ by (⟨g_k^A, g^B⟩ + ⟨g_k^B, g^A⟩)/2, |g_k|² by
/// ⟨g_k^A, g_k^B⟩ and |g|² by ⟨g^A, g^B⟩ (a one-batch |g_k|² carries the noise variance, which
/// shrinks a one-batch cosine toward 0). G_k = the first over √ of the other two (a ratio of
/// unbiased terms: consistent, with a small bias where noise is large), clipped to
/// [−1, 1]; 0 where an estimated squared norm is ≤ 0 (noise dominates).
pub fn two_batch_cosines(m: &[f64], w: &[f64]) -> Result<Vec<f64>> {
    let k = w.len();
    let n = 2 * k;
    if m.len() != n * n {
        return Err(BenchError::invalid(
            "gradient gram",
            format!("{} entries for the {n} x {n} two-batch matrix", m.len()),
        ));
    }
    let at = |i: usize, j: usize| m[i * n + j];
    // ⟨g_i^X, g^Y⟩ and ⟨g^A, g^B⟩.
    let with_full = |i: usize, y: usize| (0..k).map(|j| w[j] * at(i, y * k + j)).sum::<f64>();
    let full_ab: f64 = (0..k).map(|i| w[i] * with_full(i, 1)).sum();
    Ok((0..k)
        .map(|i| {
            let num = 0.5 * (with_full(i, 1) + with_full(k + i, 0));
            let nk = at(i, k + i);
            if nk <= 0.0 || full_ab <= 0.0 {
                0.0
            } else {
                (num / (nk * full_ab).sqrt()).clamp(-1.0, 1.0)
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    #[test]
    fn two_batch_cosine_tracks_the_true_cosine_where_one_batch_shrinks() {
        use rand::{Rng, SeedableRng};
        // True tier gradients in 40 dimensions: g_1 = e_1 + e_2, g_2 = e_1, g_3 = e_3; w below.
        let dim = 40;
        let w = [0.5, 0.3, 0.2];
        let mut truth = vec![vec![0.0; dim]; 3];
        truth[0][0] = 1.0;
        truth[0][1] = 1.0;
        truth[1][0] = 1.0;
        truth[2][2] = 1.0;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let full: Vec<f64> = (0..dim)
            .map(|d| (0..3).map(|j| w[j] * truth[j][d]).sum())
            .collect();
        let true_cos: Vec<f64> = (0..3)
            .map(|k| dot(&truth[k], &full) / (dot(&truth[k], &truth[k]) * dot(&full, &full)).sqrt())
            .collect();
        // Per-coordinate noise sd 0.15: |noise|² ≈ 40 · 0.0225 = 0.9, about |g_k|² (1 or 2).
        // Box-Muller normal draws.
        let normal = |rng: &mut rand_chacha::ChaCha8Rng| {
            let (u, v): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            0.15 * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        let reps = 4000;
        let (mut two, mut one) = ([0.0f64; 3], [0.0f64; 3]);
        for _ in 0..reps {
            let draw = |rng: &mut rand_chacha::ChaCha8Rng| -> Vec<Vec<f64>> {
                truth
                    .iter()
                    .map(|t| t.iter().map(|x| x + normal(rng)).collect())
                    .collect()
            };
            let (a, b) = (draw(&mut rng), draw(&mut rng));
            let all: Vec<&Vec<f64>> = a.iter().chain(b.iter()).collect();
            let m: Vec<f64> = all
                .iter()
                .flat_map(|x| all.iter().map(move |y| dot(x, y)))
                .collect();
            let g2 = super::two_batch_cosines(&m, &w).unwrap();
            // The one-batch cosine of Eq. (7) as trained: batch A alone.
            let fa: Vec<f64> = (0..dim)
                .map(|d| (0..3).map(|j| w[j] * a[j][d]).sum())
                .collect();
            for k in 0..3 {
                two[k] += g2[k] / reps as f64;
                one[k] +=
                    dot(&a[k], &fa) / (dot(&a[k], &a[k]) * dot(&fa, &fa)).sqrt() / reps as f64;
            }
        }
        for k in 0..3 {
            assert!(
                (two[k] - true_cos[k]).abs() < 0.03,
                "tier {k}: two-batch mean {} vs true {}",
                two[k],
                true_cos[k]
            );
            // The check can fail: the one-batch estimate is pulled further from the truth.
            assert!(
                (one[k] - true_cos[k]).abs() > 2.0 * (two[k] - true_cos[k]).abs(),
                "tier {k}: one-batch mean {} vs true {}",
                one[k],
                true_cos[k]
            );
        }
    }

    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn equicorrelated_gram_has_the_asked_norms_and_cosines() {
        let g = Gram::equicorrelated(&[1.0, 2.0], 0.5, None).unwrap();
        assert_eq!(g.tiers, vec![vec![1.0, 1.0], vec![1.0, 4.0]]);
        // Three unit vectors cannot all be at cosine -0.9 (the sum would have negative norm).
        assert!(Gram::equicorrelated(&[1.0; 3], -0.9, None).is_err());
        // Unit vectors at 0.99 to one another cannot be at -0.99 and 0.99 to a fourth.
        assert!(Gram::equicorrelated(&[1.0, 1.0], 0.99, Some(&[0.99, -0.99])).is_err());
    }

    #[test]
    fn cross_gram_accepts_a_non_psd_matrix_and_gives_hand_computed_cosines() {
        // M_11 = -1: no vectors have this Gram (not PSD), as a cross Gram can be.
        let flat = [4.0, 2.0, 1.0, 2.0, -1.0, 3.0, 1.0, 3.0, 9.0];
        let rows: Vec<Vec<f64>> = flat.chunks(3).map(<[f64]>::to_vec).collect();
        assert!(!positive_semidefinite(&rows));
        let g = Gram::from_cross_flat(3, &flat).unwrap();
        assert_eq!(g.norms(), vec![2.0, 0.0, 3.0]);
        // By hand, w = (0.5, 0.3, 0.2): <g_k, g> = sum_j w_j M_kj = 2.8, 1.3, 3.2;
        // |g|^2 = sum_k w_k <g_k, g> = 1.4 + 0.39 + 0.64 = 2.43.
        let got = alignments(&g, &[0.5, 0.3, 0.2], AlignmentTarget::Mixture).unwrap();
        let want = [
            2.8 / (2.0 * 2.43f64.sqrt()),
            0.0,
            3.2 / (3.0 * 2.43f64.sqrt()),
        ];
        for k in 0..3 {
            assert!(
                close(got[k], want[k], 1e-12),
                "{k}: {} vs {}",
                got[k],
                want[k]
            );
        }
        // |g|^2 = 0.25 (1 - 2 - 2 + 1) = -0.5 <= 0: every G_k is 0.
        let g = Gram::from_cross_flat(2, &[1.0, -2.0, -2.0, 1.0]).unwrap();
        let got = alignments(&g, &[0.5, 0.5], AlignmentTarget::Mixture).unwrap();
        assert_eq!(got, vec![0.0, 0.0]);
        // A cross Gram is symmetric by construction; an asymmetric one is refused.
        let e = Gram::from_cross_flat(2, &[1.0, 0.5, 0.4, 1.0]).unwrap_err();
        assert!(e.to_string().contains("not symmetric"), "{e}");
    }

    #[test]
    fn cross_gram_cosines_are_the_two_batch_estimator() {
        // The K x K cross Gram of two batches gives theory's two_batch_cosines of their 2K x 2K
        // Gram: the same unbiased numerator and squared norms.
        let a = [vec![1.0, 0.5, -0.2], vec![0.3, -1.0, 0.4]];
        let b = [vec![0.8, 0.1, 0.3], vec![-0.2, -0.7, 0.9]];
        let all: Vec<&Vec<f64>> = a.iter().chain(b.iter()).collect();
        let big: Vec<f64> = all
            .iter()
            .flat_map(|x| all.iter().map(move |y| dot(x, y)))
            .collect();
        let cross: Vec<f64> = (0..2)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|(i, j)| 0.5 * (dot(&a[i], &b[j]) + dot(&b[i], &a[j])))
            .collect();
        let w = [0.6, 0.4];
        let via_cross = alignments(
            &Gram::from_cross_flat(2, &cross).unwrap(),
            &w,
            AlignmentTarget::Mixture,
        )
        .unwrap();
        let via_big = two_batch_cosines(&big, &w).unwrap();
        for k in 0..2 {
            assert!(
                close(via_cross[k], via_big[k], 1e-12),
                "{via_cross:?} {via_big:?}"
            );
        }
    }

    #[test]
    fn flat_layout_puts_the_heldout_gradient_last() {
        let g = Gram::from_flat(2, &[1.0, 2.0, 3.0, 2.0, 5.0, 6.0, 3.0, 6.0, 9.0], true).unwrap();
        assert_eq!(g.tiers, vec![vec![1.0, 2.0], vec![2.0, 5.0]]);
        assert_eq!(g.heldout, Some((vec![3.0, 6.0], 9.0)));
        assert!(Gram::from_flat(2, &[1.0; 5], false).is_err());
    }

    #[test]
    fn projection_example_by_hand() {
        // w* = (0.5, 0.3, 0.2), c = 2: bounds [0.25, 1], [0.15, 0.6], [0.1, 0.4]. For
        // v = (0.1, 0.1, 0.8) the scale s = 3 gives (0.3, 0.3, clip(2.4) = 0.4), sum 1.
        let v = project_to_anchor(&[0.1, 0.1, 0.8], &[0.5, 0.3, 0.2], 2.0).unwrap();
        for (a, b) in v.iter().zip([0.3, 0.3, 0.4]) {
            assert!(close(*a, b, 1e-12), "{v:?}");
        }
        // c = 1 pins the weights to the anchor.
        let v = project_to_anchor(&[0.9, 0.05, 0.05], &[0.5, 0.3, 0.2], 1.0).unwrap();
        for (a, b) in v.iter().zip([0.5, 0.3, 0.2]) {
            assert!(close(*a, b, 1e-12), "{v:?}");
        }
        assert!(project_to_anchor(&[0.5, 0.5], &[0.5, 0.5], 0.5).is_err());
    }
}
