//! Ground truth as JSON lines: one `state` line per sample with every vehicle's true position,
//! velocity, delivered acceleration and the wind at it, and one `event` line per mode change,
//! arming, command result or rejected setpoint. Tests judge flights from this, not from the client.

use crate::autopilot::EventKind;
use serde::Serialize;

/// One vehicle in a state sample.
#[derive(Clone, Debug, Serialize)]
pub struct VehicleTruth {
    /// MAVLink system id.
    pub id: u8,
    /// Position NED from home, m.
    pub pos: [f64; 3],
    /// Velocity NED, m/s.
    pub vel: [f64; 3],
    /// Delivered thrust acceleration beyond hover, NED, m/s².
    pub acc: [f64; 3],
    /// Wind at the vehicle (north, east), m/s.
    pub wind: [f64; 2],
    pub mode: &'static str,
    pub armed: bool,
    pub landed: bool,
}

/// The wind's vorticity on a square grid around the vehicles, for `stencil view --wind FILE`
/// (written by `stencil-sim run --view FILE`; docs/view.md). Cell (row k, column c) spans
/// north0 + k·step … + step, east0 + c·step … + step, in the same frame as `pos`.
#[derive(Clone, Debug, Serialize)]
pub struct WindGrid {
    /// Simulator time, s.
    pub t: f64,
    pub north0: f64,
    pub east0: f64,
    /// Cell size, m.
    pub step: f64,
    pub rows: usize,
    pub cols: usize,
    /// Γ = ẑ·∇×U (NED, ẑ down: positive is clockwise seen from above), s⁻¹, row-major.
    pub vorticity: Vec<f64>,
    /// max |Γ| on the grid, s⁻¹.
    pub max_abs: f64,
    /// R.m.s. wind speed over the grid's cell centres, m/s.
    pub speed_rms: f64,
}

/// A line of the ground-truth file.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Line<'a> {
    Start {
        vehicles: usize,
        flavour: &'a str,
        physics_hz: f64,
        config: &'a super::config::SimConfig,
    },
    State {
        t: f64,
        vehicles: &'a [VehicleTruth],
    },
    Event {
        t: f64,
        id: u8,
        #[serde(flatten)]
        event: &'a EventKind,
    },
}

impl Line<'_> {
    pub fn to_json(&self) -> String {
        json_line(self)
    }
}

/// One line of any ground-truth file (`run`, `json-physics`, `px4-hil`): compact JSON.
pub fn json_line(line: &impl Serialize) -> String {
    serde_json::to_string(line).expect("ground-truth lines serialise")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_lines_are_flat() {
        let e = EventKind::Mode { from: "AUTO.LOITER", to: "OFFBOARD", reason: "command" };
        let s = Line::Event { t: 1.5, id: 3, event: &e }.to_json();
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["kind"], "event");
        assert_eq!(v["event"], "mode");
        assert_eq!(v["to"], "OFFBOARD");
        assert_eq!(v["id"], 3);
    }
}
