//! The flight battery as the autopilot reports it. Every autopilot sends SYS_STATUS (battery 0:
//! voltage, current, remaining); PX4 and ArduPilot also send BATTERY_STATUS per battery (cell
//! voltages — ArduPilot puts the pack voltage in cell 0 when it does not monitor cells, PX4 the
//! mean cell voltage in each of its cells — current and remaining). Pure: MAVLink's raw fields
//! in, SI values out, MAVLink's "unknown" markers as `None`.

use serde::{Deserialize, Serialize};

/// MAVLink's "not sent" voltage (SYS_STATUS.voltage_battery, an unused BATTERY_STATUS cell).
const NO_VOLTAGE: u16 = u16::MAX;

/// What is known of one battery.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Battery {
    /// Pack voltage, V.
    pub voltage_v: Option<f32>,
    /// Current drawn, A (positive when discharging).
    pub current_a: Option<f32>,
    /// Remaining capacity, % (0–100).
    pub remaining_pct: Option<u8>,
}

impl Battery {
    /// From the raw fields: cell voltages (mV, `u16::MAX` unused; the pack voltage is their
    /// sum), current (cA, −1 unknown), remaining (%, −1 unknown). `None` when nothing is known.
    pub fn from_fields(cells_mv: &[u16], current_ca: i16, remaining: i8) -> Option<Self> {
        let cells: Vec<u16> = cells_mv.iter().copied().filter(|&c| c != NO_VOLTAGE && c != 0).collect();
        let voltage_v = (!cells.is_empty()).then(|| cells.iter().map(|&c| c as f32).sum::<f32>() / 1e3);
        // Divided, not multiplied by 1e-3: a correctly rounded quotient of exact integers is the
        // f32 nearest the true value (15 800 mV × 1e-3 would give 15.800001 V).
        let current_a = (current_ca != -1).then_some(current_ca as f32 / 1e2);
        let remaining_pct = (0..=100).contains(&remaining).then_some(remaining as u8);
        let b = Self { voltage_v, current_a, remaining_pct };
        (b != Self::default()).then_some(b)
    }

    /// Each field from `self`, or from `other` where `self` does not know it.
    pub fn or(self, other: Option<Self>) -> Self {
        let o = other.unwrap_or_default();
        Self {
            voltage_v: self.voltage_v.or(o.voltage_v),
            current_a: self.current_a.or(o.current_a),
            remaining_pct: self.remaining_pct.or(o.remaining_pct),
        }
    }

    /// The raw fields back, as BATTERY_STATUS carries them when cells are not monitored: the
    /// pack voltage in cell 0 (mV, at most 65 534), every other cell unused; current in cA (−1
    /// unknown), remaining in % (−1 unknown).
    pub fn to_fields(&self) -> ([u16; 10], i16, i8) {
        let mut cells = [NO_VOLTAGE; 10];
        if let Some(v) = self.voltage_v.filter(|v| v.is_finite() && *v > 0.0) {
            cells[0] = (v * 1e3).round().min(65_534.0) as u16;
        }
        let current = self
            .current_a
            .filter(|a| a.is_finite())
            .map_or(-1, |a| (a * 1e2).round().clamp(i16::MIN as f32, i16::MAX as f32) as i16);
        let remaining = self.remaining_pct.map_or(-1, |p| p.min(100) as i8);
        (cells, current, remaining)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn unknown_markers_are_none_and_cells_add_up() {
        assert_eq!(Battery::from_fields(&[NO_VOLTAGE; 10], -1, -1), None);
        let px4 = Battery::from_fields(&[4050, 4050, 4050, 4050, NO_VOLTAGE, NO_VOLTAGE], 1250, 87).unwrap();
        assert_eq!(px4, Battery { voltage_v: Some(16.2), current_a: Some(12.5), remaining_pct: Some(87) });
        let apm = Battery::from_fields(&[16_200, NO_VOLTAGE], -1, -1).unwrap();
        assert_eq!((apm.voltage_v, apm.current_a, apm.remaining_pct), (Some(16.2), None, None));
        assert_eq!(Battery::from_fields(&[], -1, 101), None, "more than 100 % is not a percentage");
    }

    #[test]
    fn fields_fill_in_from_another_report() {
        let status = Battery { voltage_v: Some(15.9), ..Default::default() };
        let sys = Battery { voltage_v: Some(16.0), current_a: Some(9.0), remaining_pct: Some(70) };
        assert_eq!(
            status.or(Some(sys)),
            Battery { voltage_v: Some(15.9), current_a: Some(9.0), remaining_pct: Some(70) }
        );
    }

    proptest! {
        #[test]
        fn the_fields_round_trip_to_a_centivolt(v in 0.1f32..65.0, a in -300.0f32..300.0, p in 0u8..=100) {
            let b = Battery { voltage_v: Some(v), current_a: Some(a), remaining_pct: Some(p) };
            let (cells, ca, pct) = b.to_fields();
            let back = Battery::from_fields(&cells, ca, pct).unwrap();
            prop_assert!((back.voltage_v.unwrap() - v).abs() <= 1e-3);
            prop_assert!((back.current_a.unwrap() - a).abs() <= 0.01 || ca == -1);
            prop_assert_eq!(back.remaining_pct, Some(p));
        }
    }
}
