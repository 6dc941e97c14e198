//! χ_i (eq. S9), X = N⁻¹ Σ χ_i, and the non-affine force F_i = h_X ∂(N X)/∂r_i (eq. S11).
//!
//! With Δ_j = (r_j − r_i) − (R_j − R_i) and w_j = Σ_k p_jk Δ_k, χ_i = Σ_j Δ_j·w_j, and
//! ∂χ_i/∂r_j = 2 w_j for a real member j, ∂χ_i/∂r_i = −2 Σ_j w_j (ghosts included: they enter
//! Δ but are not differentiated). F_i sums these over χ_i and every χ_k whose Ω(k) holds i.

use super::neighbourhood::{Member, Neighbourhood};
use super::{FormationError, Point, Projection};

/// The reference data of one model on one pattern: Ω(i), their projectors, h_X.
#[derive(Clone, Debug)]
pub struct Formation<const D: usize> {
    pub(crate) reference: Vec<Point<D>>,
    pub(crate) ghost_reference: Vec<Point<D>>,
    pub(crate) hoods: Vec<Neighbourhood>,
    pub(crate) offsets: Vec<Vec<Point<D>>>,
    pub(crate) projections: Vec<Projection>,
    pub(crate) stencils: Vec<Stencil<D>>,
    pub(crate) supporters: Vec<Vec<(usize, usize)>>,
    h_x: f64,
}

/// One term of F_i: the contribution of χ_k, as g = Σ_l c_l r_{m_l} − s r_k − b, so that the
/// per-tick force is a handful of multiply-adds (the coefficients are precomputed).
#[derive(Clone, Debug)]
pub(crate) struct Term<const D: usize> {
    k: usize,
    members: Vec<Member>,
    c: Vec<f64>,
    s: f64,
    b: Point<D>,
}

#[derive(Clone, Debug)]
pub(crate) struct Stencil<const D: usize> {
    /// χ_i's own term first, then one per entry of `supporters[i]`, in that order.
    pub(crate) terms: Vec<Term<D>>,
}

/// Every bot's χ_i and F_i, and X, for one configuration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation<const D: usize> {
    pub chi: Vec<f64>,
    pub force: Vec<Point<D>>,
    /// X = N⁻¹ Σ χ_i.
    pub x: f64,
}

impl<const D: usize> Formation<D> {
    /// Precomputes every projector from the reference alone. Fails, naming the bot, on a
    /// degenerate or malformed neighbourhood.
    pub fn new(
        reference: Vec<Point<D>>,
        ghost_reference: Vec<Point<D>>,
        hoods: Vec<Neighbourhood>,
        h_x: f64,
    ) -> Result<Self, FormationError> {
        if !h_x.is_finite() {
            return Err(FormationError::BadStrength { h_x });
        }
        if hoods.len() != reference.len() {
            return Err(FormationError::HoodCount { hoods: hoods.len(), bots: reference.len() });
        }
        let mut offsets = Vec::with_capacity(hoods.len());
        let mut projections = Vec::with_capacity(hoods.len());
        for (i, h) in hoods.iter().enumerate() {
            validate_hood(i, h, reference.len(), ghost_reference.len())?;
            let off: Vec<Point<D>> =
                h.members.iter().map(|&m| member_pos(m, &reference, &ghost_reference) - reference[i]).collect();
            projections.push(Projection::new(i, &off)?);
            offsets.push(off);
        }
        let mut f = Self {
            reference,
            ghost_reference,
            hoods,
            offsets,
            projections,
            stencils: Vec::new(),
            supporters: Vec::new(),
            h_x,
        };
        f.supporters = f.build_supporters();
        f.stencils = (0..f.len()).map(|i| f.build_stencil(i)).collect();
        Ok(f)
    }

    pub fn len(&self) -> usize {
        self.reference.len()
    }

    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }

    pub fn h_x(&self) -> f64 {
        self.h_x
    }

    pub fn reference(&self) -> &[Point<D>] {
        &self.reference
    }

    pub fn ghost_reference(&self) -> &[Point<D>] {
        &self.ghost_reference
    }

    pub fn neighbourhood(&self, i: usize) -> &Neighbourhood {
        &self.hoods[i]
    }

    pub fn projection(&self, i: usize) -> &Projection {
        &self.projections[i]
    }

    /// The bots whose χ involves bot i, with i's index in their Ω: {(k, m) : Ω(k)[m] = i}.
    pub fn supporters(&self, i: usize) -> &[(usize, usize)] {
        &self.supporters[i]
    }

    /// Every bot whose position bot i needs to compute its force (i itself excluded).
    pub fn support(&self, i: usize) -> Vec<usize> {
        let mut s: Vec<usize> = std::iter::once(i)
            .chain(self.supporters[i].iter().map(|&(k, _)| k))
            .flat_map(|k| {
                std::iter::once(k).chain(self.hoods[k].members.iter().filter_map(|m| match m {
                    Member::Bot(j) => Some(*j),
                    Member::Ghost(_) => None,
                }))
            })
            .filter(|&j| j != i)
            .collect();
        s.sort_unstable();
        s.dedup();
        s
    }

    /// χ_k = Δᵀ P Δ for bot k (eq. S9).
    pub fn chi(&self, k: usize, bots: &[Point<D>], ghosts: &[Point<D>]) -> f64 {
        let (p, h) = (&self.projections[k], &self.hoods[k]);
        let delta: Vec<Point<D>> = self.deltas(k, bots, ghosts).collect();
        (0..h.members.len())
            .map(|j| {
                let w: Point<D> = p.row(j).iter().zip(&delta).map(|(c, d)| d * *c).sum();
                delta[j].dot(&w)
            })
            .sum()
    }

    /// N·X = Σ_k χ_k, the potential whose gradient is the force.
    pub fn total_non_affinity(&self, bots: &[Point<D>], ghosts: &[Point<D>]) -> f64 {
        (0..self.len()).map(|k| self.chi(k, bots, ghosts)).sum()
    }

    /// The force on bot i alone, from its stencil: what a daemon computes each tick.
    #[inline]
    pub fn force_on(&self, i: usize, bots: &[Point<D>], ghosts: &[Point<D>]) -> Point<D> {
        let g: Point<D> = self.stencils[i].terms.iter().map(|t| t.gradient(bots, ghosts)).sum();
        g * self.h_x
    }

    /// χ_i and F_i for every bot and X, into `out` (reused between calls: no allocation).
    ///
    /// Uses p = I − U Uᵀ: with C_μ = Σ_j U_jμ Δ_j, w_j = Δ_j − Σ_μ U_jμ C_μ and χ = Σ_j |w_j|²
    /// (p is idempotent), which costs O(N_Ω d²) per bot instead of O(N_Ω² d).
    pub fn evaluate(&self, bots: &[Point<D>], ghosts: &[Point<D>], out: &mut Evaluation<D>) {
        let n = self.len();
        out.chi.clear();
        out.chi.resize(n, 0.0);
        out.force.clear();
        out.force.resize(n, Point::<D>::zeros());
        let two_h = 2.0 * self.h_x;
        let mut delta = [Point::<D>::zeros(); 64];
        for k in 0..n {
            let (p, h) = (&self.projections[k], &self.hoods[k]);
            let nm = h.members.len();
            let (u, colsum) = (p.basis(), p.basis_colsum());
            let mut c = [Point::<D>::zeros(); D];
            let mut dsum = Point::<D>::zeros();
            for (j, (slot, d)) in delta.iter_mut().zip(self.deltas(k, bots, ghosts)).enumerate() {
                *slot = d;
                dsum += d;
                for (mu, cm) in c.iter_mut().enumerate() {
                    *cm += d * u[j * D + mu];
                }
            }
            let mut wsum = dsum;
            for (cm, s) in c.iter().zip(colsum) {
                wsum -= cm * *s;
            }
            let mut chi = 0.0;
            for (j, (d, member)) in delta[..nm].iter().zip(&h.members).enumerate() {
                let mut w = *d;
                for (mu, cm) in c.iter().enumerate() {
                    w -= cm * u[j * D + mu];
                }
                chi += w.norm_squared();
                if let Member::Bot(b) = *member {
                    out.force[b] += w * two_h;
                }
            }
            out.force[k] -= wsum * two_h;
            out.chi[k] = chi;
        }
        out.x = out.chi.iter().sum::<f64>() / n as f64;
    }

    /// Δ_j = (r_j − r_k) − (R_j − R_k) for the members of Ω(k).
    pub(crate) fn deltas<'a>(
        &'a self,
        k: usize,
        bots: &'a [Point<D>],
        ghosts: &'a [Point<D>],
    ) -> impl Iterator<Item = Point<D>> + 'a {
        let rk = bots[k];
        self.hoods[k].members.iter().zip(&self.offsets[k]).map(move |(&m, off)| member_pos(m, bots, ghosts) - rk - off)
    }

    fn build_supporters(&self) -> Vec<Vec<(usize, usize)>> {
        let mut s = vec![Vec::new(); self.len()];
        for (k, h) in self.hoods.iter().enumerate() {
            for (m, member) in h.members.iter().enumerate() {
                if let Member::Bot(b) = *member {
                    s[b].push((k, m));
                }
            }
        }
        s
    }

    fn build_stencil(&self, i: usize) -> Stencil<D> {
        let own = std::iter::once((i, None));
        let others = self.supporters[i].iter().map(|&(k, m)| (k, Some(m)));
        let terms = own
            .chain(others)
            .map(|(k, role)| term_for(k, role, &self.hoods[k].members, &self.offsets[k], &self.projections[k]))
            .collect();
        Stencil { terms }
    }
}

/// The coefficients of χ_k's gradient with respect to bot i: i is Ω(k)'s centre (`role` None)
/// or its member `m`. ∂χ_k/∂r_i = Σ_l c_l Δ_l with c = 2 p_m· or c = −2 Σ_j p_j·.
pub(crate) fn term_for<const D: usize>(
    k: usize,
    role: Option<usize>,
    members: &[Member],
    offsets: &[Point<D>],
    p: &Projection,
) -> Term<D> {
    let n = members.len();
    let c: Vec<f64> = match role {
        Some(m) => p.row(m).iter().map(|x| 2.0 * x).collect(),
        None => (0..n).map(|l| -2.0 * (0..n).map(|j| p.get(j, l)).sum::<f64>()).collect(),
    };
    let s = c.iter().sum();
    let b = c.iter().zip(offsets).map(|(c, o)| o * *c).sum();
    Term { k, members: members.to_vec(), c, s, b }
}

impl<const D: usize> Term<D> {
    /// ∂χ_k/∂r_i at the given positions.
    #[inline]
    pub(crate) fn gradient(&self, bots: &[Point<D>], ghosts: &[Point<D>]) -> Point<D> {
        self.gradient_with(bots[self.k], |m| member_pos(m, bots, ghosts))
    }

    /// ∂χ_k/∂r_i with r_k given and members looked up by `pos`.
    #[inline]
    pub(crate) fn gradient_with(&self, rk: Point<D>, pos: impl Fn(Member) -> Point<D>) -> Point<D> {
        let mut acc = -(rk * self.s) - self.b;
        for (c, &m) in self.c.iter().zip(&self.members) {
            acc += pos(m) * *c;
        }
        acc
    }
}

#[inline]
pub(crate) fn member_pos<const D: usize>(m: Member, bots: &[Point<D>], ghosts: &[Point<D>]) -> Point<D> {
    match m {
        Member::Bot(j) => bots[j],
        Member::Ghost(g) => ghosts[g],
    }
}

fn validate_hood(i: usize, h: &Neighbourhood, n_bots: usize, n_ghosts: usize) -> Result<(), FormationError> {
    if h.centre != i {
        return Err(FormationError::BadMember { bot: i, member: format!("centre {}", h.centre), n_bots, n_ghosts });
    }
    if h.members.len() > 64 {
        return Err(FormationError::TooManyNeighbours { bot: i, n: h.members.len() });
    }
    for m in &h.members {
        let ok = match *m {
            Member::Bot(j) => j < n_bots && j != i,
            Member::Ghost(g) => g < n_ghosts,
        };
        if !ok {
            return Err(FormationError::BadMember { bot: i, member: format!("{m:?}"), n_bots, n_ghosts });
        }
    }
    let mut sorted = h.members.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != h.members.len() {
        return Err(FormationError::RepeatedMember { bot: i });
    }
    Ok(())
}
