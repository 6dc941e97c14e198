//! Formation control of one slot: positions in, setpoint out. In the streaming phases it holds
//! (starting, or whenever the own position is unknown or refused), flies to the slot (forming),
//! or flies the formation: the non-affine force of the current model on this slot from the
//! members present (reduced Ω), Model B's ghosts by the best rigid fit, the optional non-affine
//! damping, the separation filter ([`crate::separation`]), then the limits
//! ([`crate::setpoint::decide`]). When the router reports members gone for good, the survivors
//! fly the pattern of N − k bots ([`crate::formation::reslot`]). Pure: `now`-free; the router
//! passes the phase, the own state and the neighbours.

use super::autopilot::{NoOwn, Own};
use super::flight::Phase;
use super::settings::Settings;
use crate::config::daemon::{ControlLaw, Damping};
use crate::formation::outliers;
use crate::formation::reslot::{rank, survivors_pattern, MIN_SURVIVORS};
use crate::formation::swarm::{FloppySpec, RigidSpec};
use crate::formation::{Ghosts, Model, Pattern, Point, ReducedCache, Swarm};
use crate::separation::{self, Other};
use crate::setpoint::{decide, Limits, OwnState, Setpoint};

/// What to send the autopilot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Acceleration, NED, m s⁻².
    Accel([f64; 3]),
    /// Hold or fly to this position, swarm frame (NED, m).
    Position([f64; 3]),
}

/// One tick's decision and what it took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Decided {
    pub target: Option<Target>,
    /// The drone reached its slot (forming → formation).
    pub formed: bool,
    pub clamped: bool,
    pub fenced: bool,
    /// Holding position in formation (force not computable, or the own position refused).
    pub held: bool,
    /// Computed with some member missing.
    pub reduced: bool,
    /// Members left out of the force as outliers (`formation::outliers`).
    pub outliers: usize,
}

/// The neighbourhood as the router sees it this tick, in slot order.
pub struct Members<'a> {
    /// Positions of the members flying the formation (own slot included), swarm frame.
    pub positions: &'a [Option<Point<2>>],
    /// Their velocities, where known.
    pub velocities: &'a [Option<Point<2>>],
    /// Every other airborne vehicle to keep clear of (members, drones forming up, dead
    /// drones' last positions).
    pub others: &'a [Other],
}

pub struct FormationControl {
    slot: usize,
    /// The slots flying the current swarm (all, or the survivors), ascending.
    flying: Vec<usize>,
    /// This slot's index in `flying`.
    local: usize,
    /// The slots whose positions this slot's force needs in either model (its stencil support).
    support: Vec<usize>,
    /// The same members as indices into `flying`: those the outlier guard checks.
    checked: Vec<usize>,
    /// `control.outlier_residual_m` (off, infinite, unless set).
    outlier_radius: f64,
    full: Pattern<2>,
    specs: (FloppySpec, RigidSpec),
    /// Each slot's fixed place in the swarm frame (forming up, position hold).
    slot_points: Vec<Point<2>>,
    swarm: Swarm<2>,
    caches: [ReducedCache<2>; 2],
    hold_at: Option<[f64; 3]>,
    last_force: f64,
    limits: Limits,
    mass: f64,
    centre: Point<2>,
    forming_tolerance: f64,
    law: ControlLaw,
    damping: Damping,
    affine_hold: crate::config::daemon::AffineHold,
}

impl FormationControl {
    pub fn new(s: &Settings, swarm: Swarm<2>) -> Self {
        let reference = swarm.formation(Model::Floppy).reference().to_vec();
        let n = reference.len();
        let centre = Point::<2>::new(s.centre[0], s.centre[1]);
        let full = match s.ring_radius.map(|r| Pattern::ring(n, r)) {
            Some(Ok(p)) => p,
            _ => Pattern::from_points(reference.clone(), None).expect("the swarm's own reference is a valid pattern"),
        };
        let flying: Vec<usize> = (0..n).collect();
        Self {
            slot: s.slot,
            support: support_of(&swarm, &flying, s.slot),
            checked: support_local(&swarm, s.slot),
            outlier_radius: s.outlier_residual.unwrap_or(f64::INFINITY),
            flying,
            local: s.slot,
            full,
            specs: (s.floppy.clone(), s.rigid.clone()),
            slot_points: reference.iter().map(|r| r + centre).collect(),
            swarm,
            caches: [ReducedCache::new(), ReducedCache::new()],
            hold_at: None,
            last_force: 0.0,
            limits: s.limits.clone(),
            mass: s.mass,
            centre: Point::<2>::new(s.centre[0], s.centre[1]),
            forming_tolerance: s.forming_tolerance,
            law: s.law,
            damping: s.damping,
            affine_hold: s.affine_hold,
        }
    }

    pub fn model(&self) -> Model {
        self.swarm.model()
    }

    /// |F|/m of the last formation tick (NaN if it could not be computed).
    pub fn last_force(&self) -> f64 {
        self.last_force
    }

    pub fn holding(&self) -> bool {
        self.hold_at.is_some()
    }

    /// The slot's fixed place in the swarm frame (pattern point + centre).
    pub fn slot_point(&self, slot: usize) -> Point<2> {
        self.slot_points[slot]
    }

    /// The slots flying the formation now (all, or the survivors after a re-slot).
    pub fn flying(&self) -> &[usize] {
        &self.flying
    }

    /// The slots this slot's force needs in either model, ascending: the members of its Ω and of
    /// the Ω of every bot whose Ω contains it (`Formation::support`). Model A on a ring: i±1 … i±4.
    pub fn support(&self) -> &[usize] {
        &self.support
    }

    /// Switches the model; unknown positions are taken at their slots.
    pub fn switch(&mut self, model: Model, positions: &[Option<Point<2>>]) {
        let fill = self.filled(positions);
        self.swarm.switch(model, &fill);
    }

    /// The flying slots' positions (every slot's in, the flying ones out, in order).
    fn local_positions(&self, all: &[Option<Point<2>>]) -> Vec<Option<Point<2>>> {
        self.flying.iter().map(|&s| all.get(s).copied().flatten()).collect()
    }

    /// The flying slots' positions, unknown ones at their current reference place.
    fn filled(&self, all: &[Option<Point<2>>]) -> Vec<Point<2>> {
        let reference = self.swarm.formation(Model::Floppy).reference();
        self.local_positions(all).iter().zip(reference).map(|(p, r)| p.unwrap_or(r + self.centre)).collect()
    }

    /// Re-slots when the set of members still with the swarm (`present`, ascending; this slot
    /// always among them) changes: the survivors fly the pattern of their number, everyone
    /// flies the full pattern again when all are back, and fewer than [`MIN_SURVIVORS`] keep
    /// the full pattern with its reduced Ω. True if the flying set changed.
    pub fn reslot(&mut self, present: &[usize], positions: &[Option<Point<2>>]) -> bool {
        let n = self.full.len();
        let flying: Vec<usize> = if present.len() >= MIN_SURVIVORS && present.contains(&self.slot) {
            present.to_vec()
        } else {
            (0..n).collect()
        };
        if flying == self.flying {
            return false;
        }
        let model = self.swarm.model();
        let swarm =
            survivors_pattern(&self.full, &flying).and_then(|p| Swarm::new(&p, &self.specs.0, &self.specs.1, model));
        let swarm = match swarm {
            Ok(s) => s,
            Err(why) => {
                tracing::warn!(%why, survivors = flying.len(), "cannot re-slot: keeping the current pattern");
                return false;
            }
        };
        tracing::info!(survivors = flying.len(), of = n, ?flying, "re-slotted");
        self.swarm = swarm;
        self.local = rank(&flying, self.slot).expect("this slot flies");
        self.flying = flying;
        self.support = support_of(&self.swarm, &self.flying, self.local);
        self.checked = support_local(&self.swarm, self.local);
        self.caches = [ReducedCache::new(), ReducedCache::new()];
        let fill = self.filled(positions);
        self.swarm.switch(model, &fill);
        true
    }

    /// (χ of this slot, X) of the current model at these positions (every slot's).
    pub fn evaluate(&mut self, positions: &[Option<Point<2>>]) -> (Option<f64>, Option<f64>) {
        let local = self.local_positions(positions);
        let model = self.swarm.model();
        let cache = &mut self.caches[model as usize];
        let eval = self.swarm.formation(model).evaluate_partial(&local, self.swarm.ghosts(), cache);
        (eval.chi[self.local], eval.x)
    }

    /// The control tick. `last_trusted`: where the own position was last believed (a refused
    /// position holds there).
    pub fn tick(
        &mut self,
        phase: Phase,
        own: Result<Own, NoOwn>,
        last_trusted: Option<[f64; 3]>,
        members: &Members,
    ) -> Decided {
        if !phase.streams() {
            self.hold_at = None;
            return Decided::default();
        }
        let alt = -self.limits.altitude;
        let own = match own {
            Ok(o) => o,
            // Unknown: keep holding where we were, if we know where.
            Err(NoOwn::Unknown) => {
                return Decided { target: self.hold_at.map(Target::Position), held: true, ..Default::default() }
            }
            Err(NoOwn::Fault(_)) => {
                let at = last_trusted.map(|p| [p[0], p[1], alt]);
                let h = self.hold_at.or(at);
                self.hold_at = h;
                return Decided { target: h.map(Target::Position), held: true, ..Default::default() };
            }
        };
        match phase {
            Phase::Starting => {
                let h = *self.hold_at.get_or_insert([own.pos[0], own.pos[1], alt]);
                Decided { target: Some(Target::Position(h)), ..Default::default() }
            }
            Phase::Forming => {
                self.hold_at = None;
                let slot = self.slot_point(self.slot);
                let d = (slot - Point::<2>::new(own.pos[0], own.pos[1])).norm();
                let speed = own.vel[0].hypot(own.vel[1]);
                let formed = d < self.forming_tolerance && speed < 0.5 && (own.pos[2] - alt).abs() < 0.5;
                Decided { target: Some(Target::Position([slot.x, slot.y, alt])), formed, ..Default::default() }
            }
            _ if self.law == ControlLaw::PositionHold => {
                self.hold_at = None;
                let slot = self.slot_point(self.slot);
                Decided { target: Some(Target::Position([slot.x, slot.y, alt])), ..Default::default() }
            }
            _ => self.formation(own, members),
        }
    }

    fn formation(&mut self, own: Own, members: &Members) -> Decided {
        let local = self.local_positions(members.positions);
        let (local, outliers) = self.without_outliers(local);
        let bots = &local[..];
        let reduced = bots.iter().any(Option::is_none);
        let model = self.swarm.model();
        if model == Model::Rigid {
            // Ghosts by the best rigid fit of the reference to everyone known now: the same
            // on every daemon, no integrated drift (docs/physics.md).
            let rigid = self.swarm.formation(Model::Rigid);
            let (r, c): (Vec<Point<2>>, Vec<Point<2>>) =
                bots.iter().zip(rigid.reference()).filter_map(|(b, r)| b.map(|b| (*r, b))).unzip();
            if r.len() >= 3 {
                let g = Ghosts::fit(&r, rigid.ghost_reference(), &c);
                // Same length as the reference ghosts by construction.
                let _ = self.swarm.set_ghosts(g);
            }
        }
        let cache = &mut self.caches[model as usize];
        let f = self.swarm.formation(model).force_on_partial(self.local, bots, self.swarm.ghosts(), cache);
        let f = f.map(|f| f + self.damping_force(model, members) + self.affine_force(model, bots, members));
        let accel = match &f {
            Ok(f) => {
                let a = separation::filter(
                    f / self.mass,
                    Point::<2>::new(own.pos[0], own.pos[1]),
                    Point::<2>::new(own.vel[0], own.vel[1]),
                    members.others,
                    self.limits.min_separation,
                    self.limits.max_horizontal_accel,
                );
                Some([a.x, a.y])
            }
            Err(why) => {
                if self.hold_at.is_none() {
                    tracing::warn!(%why, "cannot compute the formation force: holding position");
                }
                None
            }
        };
        self.last_force = f.as_ref().map_or(f64::NAN, |f| f.norm() / self.mass);
        let d = decide(accel, &OwnState { position_ned: own.pos, velocity_ned: own.vel }, &self.limits);
        let mut out = Decided { clamped: d.clamped, fenced: d.fenced, reduced, outliers, ..Default::default() };
        match d.setpoint {
            Setpoint::Accel(a) => {
                self.hold_at = None;
                out.target = Some(Target::Accel(a));
            }
            Setpoint::Hold => {
                let h = *self.hold_at.get_or_insert([own.pos[0], own.pos[1], -self.limits.altitude]);
                out.target = Some(Target::Position(h));
                out.held = true;
            }
        }
        out
    }

    /// The members present, the outliers among this slot's support left out. Compared with
    /// the support only: a long ring bends smoothly, which is affine only locally.
    fn without_outliers(&self, local: Vec<Option<Point<2>>>) -> (Vec<Option<Point<2>>>, usize) {
        let reference = self.swarm.formation(Model::Floppy).reference();
        outliers::reject(reference, &local, &self.checked, self.outlier_radius)
    }

    /// Model A's weak hold on the affine mode (`control.affine_hold`, `formation::affine`), as a
    /// force (× mass); zero in Model B, whose ghosts hold the ring already.
    fn affine_force(&self, model: Model, bots: &[Option<Point<2>>], members: &Members) -> Point<2> {
        let h = self.affine_hold;
        if model != Model::Floppy || (h.stiffness == 0.0 && h.damping == 0.0) {
            return Point::<2>::zeros();
        }
        let reference = self.swarm.formation(Model::Floppy).reference();
        let vel: Vec<Option<Point<2>>> =
            self.flying.iter().map(|&s| members.velocities.get(s).copied().flatten()).collect();
        let a = crate::formation::affine::hold(reference, bots, &vel, reference[self.local], h.stiffness, h.damping);
        a * self.mass
    }

    /// Non-affine velocity damping (`control.damping`, `formation::damping`) from the velocities
    /// of the members present; zero when it cannot be computed.
    fn damping_force(&mut self, model: Model, members: &Members) -> Point<2> {
        let c = match model {
            Model::Floppy => self.damping.floppy,
            Model::Rigid => self.damping.rigid,
        };
        if c == 0.0 {
            return Point::<2>::zeros();
        }
        let vel: Vec<Option<Point<2>>> = self
            .flying
            .iter()
            .map(|&s| members.positions.get(s).copied().flatten().and(members.velocities.get(s).copied().flatten()))
            .collect();
        let cache = &mut self.caches[model as usize];
        self.swarm
            .formation(model)
            .damping_on_partial(self.local, &vel, c, cache)
            .unwrap_or_else(|_| Point::<2>::zeros())
    }
}

/// The slots (through `flying`) of the support of the flying swarm's bot `local`, both models.
fn support_of(swarm: &Swarm<2>, flying: &[usize], local: usize) -> Vec<usize> {
    support_local(swarm, local).into_iter().map(|j| flying[j]).collect()
}

/// The support of the flying swarm's bot `local` in both models, as indices of the swarm flown.
fn support_local(swarm: &Swarm<2>, local: usize) -> Vec<usize> {
    let mut s: Vec<usize> =
        [Model::Floppy, Model::Rigid].iter().flat_map(|&m| swarm.formation(m).support(local)).collect();
    s.sort_unstable();
    s.dedup();
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AnySwarm, SwarmFile};
    use crate::formation::Pattern;

    const TOML: &str =
        "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 5.0\n[floppy]\nh_x = -1.0\n\
        [rigid]\nh_x = -1.0\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 100.0\n\
        [mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 2.0\n\
        [fcu]\nlink = \"udpin:127.0.0.1:14540\"\n";

    fn control() -> FormationControl {
        let f = SwarmFile::parse(TOML, std::path::Path::new("t.toml")).unwrap();
        let AnySwarm::D2(swarm) = f.build().unwrap() else { unreachable!() };
        FormationControl::new(&Settings::from_file(&f, 8, 0).unwrap(), swarm)
    }

    fn own_at(p: Point<2>) -> Own {
        Own { pos: [p.x, p.y, -10.0], vel: [0.0; 3] }
    }

    #[test]
    fn outside_the_streaming_phases_nothing_is_sent() {
        let mut c = control();
        let none = Members { positions: &[], velocities: &[], others: &[] };
        for phase in [Phase::Idle, Phase::Hovering, Phase::Landing] {
            assert_eq!(c.tick(phase, Ok(own_at(Point::<2>::zeros())), None, &none).target, None);
        }
    }

    #[test]
    fn a_refused_own_position_holds_at_the_last_trusted_one() {
        let mut c = control();
        let none = Members { positions: &[], velocities: &[], others: &[] };
        let d = c.tick(Phase::Formation, Err(NoOwn::Fault("jump")), Some([3.0, 4.0, -9.0]), &none);
        assert_eq!(d.target, Some(Target::Position([3.0, 4.0, -10.0])));
        assert!(d.held);
        let again = c.tick(Phase::Formation, Err(NoOwn::Fault("jump")), Some([50.0, 0.0, -9.0]), &none);
        assert_eq!(again.target, d.target, "the hold point does not follow later samples");
    }

    #[test]
    fn a_perturbed_member_is_pushed_back_within_the_limits() {
        let mut c = control();
        let ring = Pattern::ring(8, 5.0).unwrap();
        let mut pos: Vec<Option<Point<2>>> = ring.points().iter().map(|p| Some(*p)).collect();
        let me = ring.points()[0] + Point::<2>::new(0.5, 0.0);
        pos[0] = Some(me);
        let vel = vec![Some(Point::<2>::zeros()); 8];
        let d =
            c.tick(Phase::Formation, Ok(own_at(me)), None, &Members { positions: &pos, velocities: &vel, others: &[] });
        let Some(Target::Accel(a)) = d.target else { panic!("{d:?}") };
        assert!(a[0] < 0.0 && a[0].hypot(a[1]) <= 3.0 + 1e-12, "{a:?}");
        assert!(!d.reduced && !d.held);
        pos[4] = None;
        let r =
            c.tick(Phase::Formation, Ok(own_at(me)), None, &Members { positions: &pos, velocities: &vel, others: &[] });
        assert!(r.reduced);
    }

    /// A neighbour claimed at the origin (a forged report the peer table took) moves the bot
    /// exactly as much as that neighbour missing would; with the guard off it drives the bot to
    /// the limit.
    #[test]
    fn a_neighbour_claimed_far_off_its_place_counts_as_missing() {
        let ring = Pattern::ring(8, 5.0).unwrap();
        let me = ring.points()[0] + Point::<2>::new(0.2, 0.1);
        let vel = vec![Some(Point::<2>::zeros()); 8];
        let mut pos: Vec<Option<Point<2>>> = ring.points().iter().map(|p| Some(*p)).collect();
        pos[0] = Some(me);
        let accel = |c: &mut FormationControl, pos: &[Option<Point<2>>]| {
            let d = c.tick(
                Phase::Formation,
                Ok(own_at(me)),
                None,
                &Members { positions: pos, velocities: &vel, others: &[] },
            );
            match d.target {
                Some(Target::Accel(a)) => (a, d.outliers),
                other => panic!("{other:?}"),
            }
        };
        let mut missing = pos.clone();
        missing[1] = None;
        let guarded = || {
            let mut c = control();
            c.outlier_radius = outliers::default_radius(Pattern::ring(8, 5.0).unwrap().points());
            c
        };
        let (a_missing, _) = accel(&mut guarded(), &missing);
        pos[1] = Some(Point::<2>::new(1e-45, 1e-45));
        let (a_forged, n) = accel(&mut guarded(), &pos);
        assert_eq!((a_forged, n), (a_missing, 1));
        let mut off = control();
        off.outlier_radius = f64::INFINITY;
        let (a_unguarded, n) = accel(&mut off, &pos);
        assert_eq!(n, 0);
        assert!(a_unguarded[0].hypot(a_unguarded[1]) > 10.0 * a_missing[0].hypot(a_missing[1]), "{a_unguarded:?}");
    }

    /// Model B's ghost fit with `mesh.far`: the support (i±1 … i±4) reports every 50 ms, the
    /// other 119 bots of a 128-ring every 0.5 s, extrapolated by their velocity. Their position
    /// error is then −a τ²/2, at worst (τ = 0.5 s, |a| = 0.3 m s⁻², the demo wind's scale)
    /// 3.75 cm. Uncorrelated errors average out in the fit (|Δa| < 0.015 m s⁻²); a swarm-wide
    /// gust shifts the whole ghost frame by ≈ 3.5 cm against the exactly known support, which
    /// Model B resists as any offset of its ghosts: 0.125 m s⁻² on a force of 1.09 m s⁻² here
    /// (docs/protocol.md, "Report rates").
    #[test]
    fn far_reports_half_a_second_old_barely_move_the_rigid_force() {
        let text = TOML
            .replace("model = \"floppy\"", "model = \"rigid\"")
            .replace("bots = 8\nradius = 5.0", "bots = 128\nradius = 64.0")
            .replace("[rigid]\nh_x = -1.0", "[rigid]\nh_x = -0.3")
            .replace("geofence_radius = 100.0", "geofence_radius = 200.0")
            .replace("mass_kg = 2.0", "mass_kg = 1.0");
        let f = SwarmFile::parse(&text, std::path::Path::new("t.toml")).unwrap();
        let AnySwarm::D2(swarm) = f.build().unwrap() else { unreachable!() };
        let mut c = FormationControl::new(&Settings::from_file(&f, 128, 0).unwrap(), swarm);
        let ring = Pattern::ring(128, 64.0).unwrap();
        let theta = |k: usize| 2.0 * std::f64::consts::PI * k as f64 / 128.0;
        let truth: Vec<Point<2>> = (0..128)
            .map(|k| ring.points()[k] + Point::<2>::new(0.3 * (3.0 * theta(k)).sin(), 0.3 * (5.0 * theta(k)).cos()))
            .collect();
        let vel: Vec<Option<Point<2>>> = (0..128).map(|k| Some(Point::<2>::new(0.2 * theta(k).cos(), 0.1))).collect();
        let force = |c: &mut FormationControl, pos: &[Option<Point<2>>]| {
            let m = Members { positions: pos, velocities: &vel, others: &[] };
            let Some(Target::Accel(a)) = c.tick(Phase::Formation, Ok(own_at(truth[0])), None, &m).target else {
                panic!("no force")
            };
            Point::<2>::new(a[0], a[1])
        };
        let exact: Vec<Option<Point<2>>> = truth.iter().copied().map(Some).collect();
        let a_exact = force(&mut c, &exact);
        let support = c.support().to_vec();
        assert_eq!(support, vec![1, 2, 3, 4, 124, 125, 126, 127]);
        let jitter = |k: usize| ((k as f64 * 12.9898).sin() * 43_758.545).fract();
        let gusts: [&dyn Fn(usize) -> Point<2>; 2] =
            [&|k| Point::<2>::new(jitter(k), jitter(k + 500)).normalize() * 0.3, &|_| Point::<2>::new(0.3, 0.0)];
        for (name, gust) in ["random", "uniform"].iter().zip(gusts) {
            let tau = 0.5;
            let far: Vec<Option<Point<2>>> = (0..128)
                .map(|k| {
                    Some(if support.contains(&k) || k == 0 { truth[k] } else { truth[k] - gust(k) * (0.5 * tau * tau) })
                })
                .collect();
            let a_far = force(&mut c, &far);
            let err = (a_far - a_exact).norm();
            let bound = if *name == "random" { 0.015 } else { 0.13 };
            assert!(err < bound, "{name} gust: |Δa| = {err} of |a| = {}", a_exact.norm());
        }
    }

    #[test]
    fn forming_reports_arrival_at_the_slot() {
        let mut c = control();
        let none = Members { positions: &[], velocities: &[], others: &[] };
        let slot = c.slot_point(0);
        assert!(!c.tick(Phase::Forming, Ok(own_at(slot + Point::<2>::new(2.0, 0.0))), None, &none).formed);
        assert!(c.tick(Phase::Forming, Ok(own_at(slot)), None, &none).formed);
    }
}
