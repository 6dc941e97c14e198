//! Does the flight read the flow's slope? The forces' S_F slope with its bootstrap interval
//! against the truth's S_U slope (the simulator's wind at the vehicles, same pairs and window)
//! with its own: the flight reads it when the two slopes agree within a tolerance and the
//! truth's slope lies inside the flight's interval. Pure.

use serde::Serialize;

use super::bootstrap::{Bootstrapped, Interval};

/// The tolerance on the slope (docs/results.md, "The swarm as a probe").
pub const TOLERANCE: f64 = 0.1;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Verdict {
    pub flight_slope: f64,
    pub flight_ci: Interval,
    pub truth_slope: f64,
    pub truth_ci: Option<Interval>,
    pub difference: f64,
    pub tolerance: f64,
    /// |difference| ≤ tolerance.
    pub within: bool,
    /// The truth's slope inside the flight's interval.
    pub truth_inside: bool,
    pub reads: bool,
}

/// None when either slope (or the flight's interval) is missing.
pub fn verdict(flight: &Bootstrapped, truth: &Bootstrapped, tolerance: f64) -> Option<Verdict> {
    let (f, ci, t) = (flight.slope?, flight.slope_ci?, truth.slope?);
    let difference = f - t;
    let within = difference.abs() <= tolerance;
    let truth_inside = ci.contains(t);
    Some(Verdict {
        flight_slope: f,
        flight_ci: ci,
        truth_slope: t,
        truth_ci: truth.slope_ci,
        difference,
        tolerance,
        within,
        truth_inside,
        reads: within && truth_inside,
    })
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, w: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ci = |i: &Interval| format!("[{:.3}, {:.3}]", i.lo, i.hi);
        write!(
            w,
            "VERDICT: {} — S_F slope {:.3} {} against the truth's S_U slope {:.3} {}: |Δ| = {:.3} {} {} and the truth {} the flight's 95 % interval",
            if self.reads { "the flight READS the flow's slope" } else { "the flight does NOT read the flow's slope" },
            self.flight_slope,
            ci(&self.flight_ci),
            self.truth_slope,
            self.truth_ci.as_ref().map_or("(no interval)".into(), ci),
            self.difference.abs(),
            if self.within { "≤" } else { ">" },
            self.tolerance,
            if self.truth_inside { "inside" } else { "OUTSIDE" },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::known_slope::{Field, Flight};
    use super::*;

    /// The product's situation: the forces are (here) twice the flow at the bots plus a little
    /// noise of their own; the truth is the flow at the same bots over the same window.
    #[test]
    fn forces_that_follow_the_flow_read_its_slope_and_a_flatter_field_does_not() {
        let flight = Flight { bots: 24, radius: 8.0, samples: 400, dt: 0.5, tau: 2.0, seed: 7 };
        let flow = Field::new(2.0 / 3.0, 0.5, 11);
        let (truth, forces) = flight.fly(&flow, 2.0, 0.01, None);
        let (truth, forces) = (truth.bootstrap(1), forces.bootstrap(1));
        let v = verdict(&forces, &truth, TOLERANCE).unwrap();
        assert!(v.reads, "{v}");
        // Noise of the forces' own (white, 5 % of their r.m.s. per component) flattens S_F at
        // small r: the slopes agree within the tolerance, but 400 samples resolve the bias.
        let (_, noisy) = flight.fly(&flow, 2.0, 0.05, None);
        let n = verdict(&noisy.bootstrap(1), &truth, TOLERANCE).unwrap();
        assert!(n.within && n.difference < -0.02 && !n.reads, "{n}");
        assert!(v.flight_ci.hi - v.flight_ci.lo > 0.01, "{v}");
        assert!(v.to_string().contains("READS"));
        // Forces of another, flatter field (slope 0.2) in the same flight: the verdict fails.
        let flat = Field::new(0.2, 0.5, 12);
        let (_, wrong) = flight.fly(&flow, 2.0, 0.01, Some(&flat));
        let v = verdict(&wrong.bootstrap(1), &truth, TOLERANCE).unwrap();
        assert!(!v.reads && !v.within && !v.truth_inside, "{v}");
        assert!(v.to_string().contains("does NOT read") && v.to_string().contains("OUTSIDE"));
    }
}
