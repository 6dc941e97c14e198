//! Ground truth of `json-physics` as JSON lines, in the shape of `stencil-sim run`'s: a `start`
//! line with the configuration, `state` lines (`t`, per vehicle `id`, `pos`, `vel`, `acc`,
//! `wind`, `mode`, `armed`, `landed`, plus `att`, `rate`, `thrust`, `pwm`) and `event` lines
//! (`joined`, `rejoined`, `reset`, `left`) with the instance's system id and frame count.

use super::config::JsonPhysicsConfig;
use super::world::MulticopterTruth;
use serde::Serialize;

/// A line of the ground-truth file.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Line<'a> {
    Start { vehicles: usize, flavour: &'static str, physics: &'static str, config: &'a JsonPhysicsConfig },
    State { t: f64, vehicles: &'a [MulticopterTruth] },
    Event { t: f64, id: u8, event: &'static str, frame: u32 },
}

impl Line<'_> {
    pub fn to_json(&self) -> String {
        crate::sim::truth::json_line(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_tagged_like_the_other_simulators() {
        let e = Line::Event { t: 1.0, id: 2, event: "reset", frame: 0 }.to_json();
        let v: serde_json::Value = serde_json::from_str(&e).unwrap();
        assert_eq!(
            (v["kind"].as_str(), v["event"].as_str(), v["id"].as_u64()),
            (Some("event"), Some("reset"), Some(2))
        );
        let cfg = JsonPhysicsConfig::default();
        let s = Line::Start { vehicles: 1, flavour: "ardupilot-json", physics: "multicopter-6dof", config: &cfg };
        let v: serde_json::Value = serde_json::from_str(&s.to_json()).unwrap();
        assert_eq!(v["config"]["multicopter"]["mass"], 3.0);
    }
}
