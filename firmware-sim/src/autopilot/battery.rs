//! The flight battery both emulated autopilots report (SYS_STATUS, BATTERY_STATUS): a LiPo pack
//! discharged by what the vehicle does. Pure: stepped with `dt` and the estimate.
//!
//! The model (docs/firmware-sim.md, "Battery"): the pack's state of charge q ∈ [0, 1] falls by
//! I·dt / (3600·C) (coulomb counting, C in Ah, as both autopilots estimate "remaining" from the
//! consumed charge); the current I is the avionics' draw when disarmed, that plus the motors'
//! idle when armed on the ground, and in the air the hover current scaled by (|T|/mg)^{3/2}
//! (momentum theory: induced power ∝ thrust^{3/2}, at constant voltage current ∝ power), T/m the
//! specific thrust |a − g|. The terminal voltage is the cells' open-circuit voltage at q (a
//! piecewise-linear LiPo curve, 4.20 V full … 3.27 V empty) times the cell count, less I·R.

use crate::vehicle::estimate::Estimate;
use crate::vehicle::G;
use serde::{Deserialize, Serialize};

/// A LiPo cell's open-circuit voltage at states of charge 0, 0.1, …, 1.0, V.
const OCV: [f64; 11] = [3.27, 3.69, 3.73, 3.77, 3.80, 3.84, 3.87, 3.95, 4.02, 4.11, 4.20];

/// The pack and its loads (config `[autopilot.battery]`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryConfig {
    /// Cells in series (4S by default).
    pub cells: u32,
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// The pack's internal resistance, Ω.
    pub resistance_ohm: f64,
    /// State of charge at start-up, 0–1.
    pub initial_charge: f64,
    /// Avionics (flight controller, radio, companion), A.
    pub avionics_a: f64,
    /// Motors idling armed on the ground, A.
    pub idle_a: f64,
    /// Motors at hover thrust, A.
    pub hover_a: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        // A 1.5 kg quad on a 4S 5 Ah pack: ≈ 20 min of hover.
        Self {
            cells: 4,
            capacity_ah: 5.0,
            resistance_ohm: 0.06,
            initial_charge: 1.0,
            avionics_a: 0.4,
            idle_a: 1.5,
            hover_a: 14.0,
        }
    }
}

impl BatteryConfig {
    pub fn validate(&self) -> Result<(), BatteryError> {
        let ok = (1..=14).contains(&self.cells)
            && self.capacity_ah > 0.0
            && self.capacity_ah <= 1000.0
            && (0.0..=1.0).contains(&self.resistance_ohm)
            && (0.0..=1.0).contains(&self.initial_charge)
            && [self.avionics_a, self.idle_a, self.hover_a].iter().all(|a| (0.0..=500.0).contains(a));
        ok.then_some(()).ok_or(BatteryError(*self))
    }
}

/// A battery configuration out of range (the configuration as given).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "[autopilot.battery] out of range: cells 1–14, capacity_ah in (0, 1000], resistance_ohm 0–1, \
     initial_charge 0–1, currents 0–500 A (got {0:?})"
)]
pub struct BatteryError(pub BatteryConfig);

/// The pack's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Battery {
    pub config: BatteryConfig,
    /// State of charge, 0–1.
    pub charge: f64,
    /// The current drawn in the last step, A.
    pub current_a: f64,
    /// Charge drawn since start-up, Ah.
    pub consumed_ah: f64,
}

/// A cell's open-circuit voltage at state of charge `q`, V.
fn open_circuit(q: f64) -> f64 {
    let x = q.clamp(0.0, 1.0) * 10.0;
    let i = (x.floor() as usize).min(9);
    OCV[i] + (OCV[i + 1] - OCV[i]) * (x - i as f64)
}

impl Battery {
    pub fn new(config: BatteryConfig) -> Self {
        Self { config, charge: config.initial_charge.clamp(0.0, 1.0), current_a: config.avionics_a, consumed_ah: 0.0 }
    }

    /// The current for what the vehicle does: disarmed, armed on the ground, or flying with the
    /// estimate's acceleration (NED, m s⁻²), A.
    pub fn load(&self, armed: bool, est: &Estimate) -> f64 {
        let c = &self.config;
        if !armed {
            return c.avionics_a;
        }
        if est.landed {
            return c.avionics_a + c.idle_a;
        }
        let thrust = (est.acc.x.powi(2) + est.acc.y.powi(2) + (G - est.acc.z).powi(2)).sqrt();
        c.avionics_a + c.hover_a * (thrust / G).powf(1.5)
    }

    /// Draws `current_a` for `dt` s.
    pub fn step(&mut self, dt: f64, current_a: f64) {
        let dt = dt.max(0.0);
        let drawn = if self.charge > 0.0 { current_a * dt / 3600.0 } else { 0.0 };
        self.current_a = if self.charge > 0.0 { current_a } else { 0.0 };
        self.consumed_ah += drawn;
        self.charge = (self.charge - drawn / self.config.capacity_ah).clamp(0.0, 1.0);
    }

    /// The terminal voltage under the present load, V.
    pub fn voltage(&self) -> f64 {
        let c = &self.config;
        (open_circuit(self.charge) * c.cells as f64 - self.current_a * c.resistance_ohm).max(0.0)
    }

    /// Remaining capacity, % (what SYS_STATUS / BATTERY_STATUS battery_remaining carry).
    pub fn remaining_pct(&self) -> i8 {
        (self.charge * 100.0).round() as i8
    }

    /// SYS_STATUS's battery fields: voltage (mV), current (cA), remaining (%).
    pub fn sys_status_fields(&self) -> (u16, i16, i8) {
        let mv = (self.voltage() * 1e3).round().min(65_534.0) as u16;
        let ca = (self.current_a * 1e2).round().min(i16::MAX as f64) as i16;
        (mv, ca, self.remaining_pct())
    }

    /// BATTERY_STATUS's cell voltages (mV): `per_cell` one entry per cell (each the pack's share),
    /// otherwise the pack voltage in cell 0 (MAVLink's form for cells not monitored); the rest
    /// UINT16_MAX.
    pub fn cell_voltages(&self, per_cell: bool) -> [u16; 10] {
        let mut v = [u16::MAX; 10];
        let total = self.voltage() * 1e3;
        if per_cell {
            let n = (self.config.cells as usize).min(10);
            let each = (total / n as f64).round() as u16;
            v[..n].fill(each);
        } else {
            v[0] = total.round().min(65_534.0) as u16;
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn hovering() -> Estimate {
        Estimate { landed: false, ..Default::default() }
    }

    #[test]
    fn a_full_pack_reads_16_8_v_at_rest_and_hover_drains_it_in_about_20_minutes() {
        let mut b = Battery::new(BatteryConfig { resistance_ohm: 0.0, ..Default::default() });
        assert!((b.voltage() - 16.8).abs() < 1e-9, "{}", b.voltage());
        let i = b.load(true, &hovering());
        assert!((i - 14.4).abs() < 1e-9, "hover + avionics: {i}");
        let mut t = 0.0f64;
        while b.charge > 0.0 && t < 7200.0 {
            b.step(1.0, i);
            t += 1.0;
        }
        assert!((t - 5.0 / 14.4 * 3600.0).abs() <= 1.0, "empty after {t} s");
        assert_eq!(b.remaining_pct(), 0);
        assert!((b.voltage() - 4.0 * 3.27).abs() < 1e-6);
    }

    #[test]
    fn current_grows_with_thrust_to_the_three_halves_and_sags_the_voltage() {
        let b = Battery::new(BatteryConfig::default());
        let c = b.config;
        assert_eq!(b.load(false, &hovering()), c.avionics_a);
        assert_eq!(b.load(true, &Estimate { landed: true, ..Default::default() }), c.avionics_a + c.idle_a);
        let climbing = Estimate { acc: Vector3::new(0.0, 0.0, -G), ..hovering() };
        let i = b.load(true, &climbing);
        assert!((i - (c.avionics_a + c.hover_a * 2f64.powf(1.5))).abs() < 1e-9, "{i}");
        let mut loaded = b;
        loaded.step(0.01, i);
        assert!(loaded.voltage() < b.voltage() - 2.0, "{} A sag the pack by I·R", i);
    }

    #[test]
    fn the_message_fields_follow_the_state() {
        let mut b = Battery::new(BatteryConfig { initial_charge: 0.55, ..Default::default() });
        b.step(0.0, 10.0);
        let (mv, ca, pct) = b.sys_status_fields();
        assert_eq!((ca, pct), (1000, 55));
        assert_eq!(mv, ((open_circuit(0.55) * 4.0 - 10.0 * 0.06) * 1e3).round() as u16);
        let cells = b.cell_voltages(true);
        assert_eq!(&cells[4..], &[u16::MAX; 6]);
        assert!((cells[..4].iter().map(|&c| c as i32).sum::<i32>() - mv as i32).abs() <= 2);
        let pack = b.cell_voltages(false);
        assert_eq!((pack[0], pack[1]), (mv, u16::MAX));
        assert!(BatteryConfig { cells: 0, ..Default::default() }.validate().is_err());
    }
}
