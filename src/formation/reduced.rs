//! Forces when some members of Ω are missing (a stale or lost drone): P is recomputed for the
//! reduced Ω and cached by (bot, which members are present). What remains may be degenerate:
//! then the answer is an explicit [`CannotCompute`], never a NaN.

use std::collections::HashMap;
use std::sync::Arc;

use thiserror::Error;

use super::force::term_for;
use super::neighbourhood::Member;
use super::{Formation, Point, Projection};

/// Why a bot's force could not be computed from what is known.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CannotCompute {
    #[error("bot {bot}: its own position is unknown")]
    OwnPositionUnknown { bot: usize },
    #[error("bot {bot}: only {present} of {total} neighbours are known, and they are degenerate")]
    Degenerate { bot: usize, present: usize, total: usize },
}

/// One neighbourhood restricted to the members present.
#[derive(Debug)]
pub struct ReducedHood<const D: usize> {
    /// Indices into the full Ω of the members kept.
    pub kept: Vec<usize>,
    pub members: Vec<Member>,
    pub offsets: Vec<Point<D>>,
    pub projection: Projection,
}

/// Cache of reduced projectors, keyed by (bot, bit mask of present members).
#[derive(Debug, Default)]
pub struct ReducedCache<const D: usize> {
    map: HashMap<(usize, u64), Option<Arc<ReducedHood<D>>>>,
}

impl<const D: usize> ReducedCache<D> {
    pub fn new() -> Self {
        Self { map: HashMap::new() }
    }

    /// Number of distinct reduced neighbourhoods computed so far.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    fn get(&mut self, f: &Formation<D>, k: usize, mask: u64) -> Option<Arc<ReducedHood<D>>> {
        self.map
            .entry((k, mask))
            .or_insert_with(|| {
                let kept: Vec<usize> = (0..f.hoods[k].members.len()).filter(|j| mask >> j & 1 == 1).collect();
                let offsets: Vec<Point<D>> = kept.iter().map(|&j| f.offsets[k][j]).collect();
                let members = kept.iter().map(|&j| f.hoods[k].members[j]).collect();
                Projection::new(k, &offsets)
                    .ok()
                    .map(|projection| Arc::new(ReducedHood { kept, members, offsets, projection }))
            })
            .clone()
    }
}

/// χ and F for every bot when some positions are unknown (`None`).
#[derive(Clone, Debug, PartialEq)]
pub struct PartialEvaluation<const D: usize> {
    pub chi: Vec<Option<f64>>,
    pub force: Vec<Result<Point<D>, CannotCompute>>,
    /// Mean of the χ_i that could be computed (None if none could).
    pub x: Option<f64>,
}

enum Hood<const D: usize> {
    Full,
    Reduced(Arc<ReducedHood<D>>),
    Unavailable,
}

impl<const D: usize> Formation<D> {
    /// The force on bot i when some bots' positions are unknown. With everyone present this
    /// is exactly [`Formation::force_on`].
    pub fn force_on_partial(
        &self,
        i: usize,
        bots: &[Option<Point<D>>],
        ghosts: &[Point<D>],
        cache: &mut ReducedCache<D>,
    ) -> Result<Point<D>, CannotCompute> {
        if bots[i].is_none() {
            return Err(CannotCompute::OwnPositionUnknown { bot: i });
        }
        let mut g = Point::<D>::zeros();
        let pos = |m| position_opt(m, bots, ghosts);
        let roles = std::iter::once((i, None)).chain(self.supporters[i].iter().map(|&(k, m)| (k, Some(m))));
        for (term, (k, role)) in self.stencils[i].terms.iter().zip(roles) {
            let Some(rk) = bots[k] else { continue };
            match self.hood_state(k, bots, cache) {
                Hood::Full => g += term.gradient_with(rk, pos),
                Hood::Reduced(r) => {
                    let Some(role) = reduce_role(role, &r.kept) else { continue };
                    g += term_for(k, role, &r.members, &r.offsets, &r.projection).gradient_with(rk, pos);
                }
                Hood::Unavailable if k == i => return Err(self.degenerate(i, bots)),
                Hood::Unavailable => {}
            }
        }
        Ok(g * self.h_x())
    }

    /// χ_i and F_i for every bot with unknown positions allowed.
    pub fn evaluate_partial(
        &self,
        bots: &[Option<Point<D>>],
        ghosts: &[Point<D>],
        cache: &mut ReducedCache<D>,
    ) -> PartialEvaluation<D> {
        let n = self.len();
        let chi: Vec<Option<f64>> = (0..n).map(|k| self.chi_partial(k, bots, ghosts, cache)).collect();
        let force = (0..n).map(|i| self.force_on_partial(i, bots, ghosts, cache)).collect();
        let known: Vec<f64> = chi.iter().flatten().copied().collect();
        let x = (!known.is_empty()).then(|| known.iter().sum::<f64>() / known.len() as f64);
        PartialEvaluation { chi, force, x }
    }

    fn chi_partial(
        &self,
        k: usize,
        bots: &[Option<Point<D>>],
        ghosts: &[Point<D>],
        cache: &mut ReducedCache<D>,
    ) -> Option<f64> {
        let rk = bots[k]?;
        let (members, offsets, p): (&[Member], &[Point<D>], &Projection) = match self.hood_state(k, bots, cache) {
            Hood::Full => (&self.hoods[k].members, &self.offsets[k], &self.projections[k]),
            Hood::Reduced(r) => return Some(chi_of(&r.members, &r.offsets, &r.projection, rk, bots, ghosts)),
            Hood::Unavailable => return None,
        };
        Some(chi_of(members, offsets, p, rk, bots, ghosts))
    }

    fn hood_state(&self, k: usize, bots: &[Option<Point<D>>], cache: &mut ReducedCache<D>) -> Hood<D> {
        let members = &self.hoods[k].members;
        let mask = members.iter().enumerate().fold(0u64, |m, (j, &mem)| match mem {
            Member::Bot(b) if bots[b].is_none() => m,
            _ => m | 1 << j,
        });
        if mask.count_ones() as usize == members.len() {
            return Hood::Full;
        }
        cache.get(self, k, mask).map_or(Hood::Unavailable, Hood::Reduced)
    }

    fn degenerate(&self, i: usize, bots: &[Option<Point<D>>]) -> CannotCompute {
        let members = &self.hoods[i].members;
        let present = members.iter().filter(|m| !matches!(m, Member::Bot(b) if bots[*b].is_none())).count();
        CannotCompute::Degenerate { bot: i, present, total: members.len() }
    }
}

fn reduce_role(role: Option<usize>, kept: &[usize]) -> Option<Option<usize>> {
    match role {
        None => Some(None),
        Some(m) => kept.iter().position(|&j| j == m).map(Some),
    }
}

fn chi_of<const D: usize>(
    members: &[Member],
    offsets: &[Point<D>],
    p: &Projection,
    rk: Point<D>,
    bots: &[Option<Point<D>>],
    ghosts: &[Point<D>],
) -> f64 {
    let delta: Vec<Point<D>> =
        members.iter().zip(offsets).map(|(&m, off)| position_opt(m, bots, ghosts) - rk - off).collect();
    (0..delta.len()).map(|j| delta[j].dot(&p.row(j).iter().zip(&delta).map(|(c, d)| d * *c).sum::<Point<D>>())).sum()
}

/// The position of a member known to be present.
pub(crate) fn position_opt<const D: usize>(m: Member, bots: &[Option<Point<D>>], ghosts: &[Point<D>]) -> Point<D> {
    match m {
        Member::Bot(j) => bots[j].expect("member filtered as present"),
        Member::Ghost(g) => ghosts[g],
    }
}
