//! What the swarm file says, for one daemon's slot: read once at start-up.

use crate::config::daemon::{ControlLaw, Damping, Px4Setpoint};
use crate::config::{ConfigError, GeoPoint, PatternSpec, SwarmFile};
use crate::formation::swarm::{FloppySpec, RigidSpec};
use crate::mesh::peers::Plausibility;
use crate::setpoint::Limits;

#[derive(Clone, Debug)]
pub struct Settings {
    pub slot: usize,
    pub sysid: u8,
    pub roster: Vec<u8>,
    pub limits: Limits,
    pub mass: f64,
    pub control_rate: f64,
    pub stale_after: f64,
    /// Position reports per second (`mesh.rate_hz`).
    pub mesh_rate: f64,
    /// Reports at a lower rate to the peers that do not need every one (`mesh.far`).
    pub far: Option<crate::config::FarRate>,
    pub fcu_component: u8,
    pub fcu_timeout: f64,
    pub swarm_origin: Option<GeoPoint>,
    pub centre: [f64; 2],
    pub forming_tolerance: f64,
    pub ground_ids: Vec<u8>,
    pub law: ControlLaw,
    pub damping: Damping,
    /// Seconds a member may be away before the survivors re-slot (0: never).
    pub reslot_after: f64,
    /// Model A's hold on the affine mode.
    pub affine_hold: crate::config::daemon::AffineHold,
    /// `control.outlier_residual_m` (None: half the pattern's smallest spacing).
    pub outlier_residual: Option<f64>,
    /// The models' specs and the ring's radius (a ring re-slots into a ring), for re-slotting.
    pub floppy: FloppySpec,
    pub rigid: RigidSpec,
    pub ring_radius: Option<f64>,
    /// Autopilot streams to turn off (message ids).
    pub unused_streams: Vec<u32>,
    /// Rate of SYS_STATUS, GPS_RAW_INT, EKF_STATUS_REPORT, Hz (0: not asked).
    pub readiness_rate: f64,
    /// Swarm commands from a ground station over the autopilot link are taken (`fcu.accept_gcs_commands`).
    pub accept_gcs_commands: bool,
    /// PX4's formation setpoints: Some(γ) sends the velocity reference of drag rate γ with the
    /// acceleration (`fcu.px4_setpoint = "velocity"`), None acceleration only.
    pub px4_velocity_drag: Option<f64>,
    /// UNIX time at the shell's `now` = 0 (for the stats file only).
    pub unix_at_zero: f64,
}

impl Settings {
    /// Everything the daemon needs from the swarm file; names the missing section.
    pub fn from_file(f: &SwarmFile, bots: usize, slot: usize) -> Result<Self, ConfigError> {
        let roster = f.roster(bots).system_ids;
        let sysid = *roster.get(slot).ok_or_else(|| ConfigError::NoSlot { path: f.path.clone(), slot, bots })?;
        let missing = |section| ConfigError::MissingSection { path: f.path.clone(), section };
        let limits = f.limits.clone().ok_or_else(|| missing("limits"))?;
        let control = f.control.clone().ok_or_else(|| missing("control"))?;
        let mesh = f.mesh.clone().ok_or_else(|| missing("mesh"))?;
        let fcu = f.fcu.clone().ok_or_else(|| missing("fcu"))?;
        let unused_streams = crate::config::daemon::message_ids(&fcu.unused_streams).map_err(|e| {
            ConfigError::Field { path: f.path.clone(), field: "fcu.unused_streams", message: e.to_string() }
        })?;
        Ok(Self {
            slot,
            sysid,
            roster,
            limits,
            mass: control.mass_kg,
            control_rate: control.rate_hz,
            stale_after: mesh.stale_after_s,
            mesh_rate: mesh.rate_hz,
            far: mesh.far,
            fcu_component: fcu.component,
            fcu_timeout: fcu.heartbeat_timeout_s,
            swarm_origin: fcu.swarm_origin,
            centre: control.centre,
            forming_tolerance: control.forming_tolerance_m,
            ground_ids: mesh.ground_ids,
            law: control.law,
            damping: control.damping,
            reslot_after: control.reslot_after_s,
            affine_hold: control.affine_hold,
            outlier_residual: control.outlier_residual_m,
            floppy: f.floppy.clone(),
            rigid: f.rigid.clone(),
            ring_radius: match f.pattern {
                PatternSpec::Ring { radius, .. } => Some(radius),
                PatternSpec::Points { .. } => None,
            },
            unused_streams,
            readiness_rate: fcu.readiness_rate_hz,
            accept_gcs_commands: fcu.accept_gcs_commands,
            px4_velocity_drag: match fcu.px4_setpoint {
                Px4Setpoint::Acceleration => None,
                Px4Setpoint::Velocity => Some(fcu.reference_drag_per_s),
            },
            unix_at_zero: 0.0,
        })
    }

    /// What a believable position is, from the limits.
    pub fn plausibility(&self) -> Plausibility {
        Plausibility {
            max_speed: self.limits.max_speed,
            tolerance: self.limits.jump_tolerance,
            fence_radius: self.limits.geofence_radius,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const RING: &str = "[swarm]\nmodel = \"rigid\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 5.0\n[floppy]\nh_x = -1.0\nneighbours = 4\n[rigid]\nh_x = -1.0\n";
    const SECTIONS: &str = "[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 100.0\n[mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 1.5\n";

    fn error(text: &str, slot: usize) -> String {
        let f = SwarmFile::parse(text, Path::new("ring.toml")).unwrap();
        Settings::from_file(&f, 8, slot).unwrap_err().to_string()
    }

    #[test]
    fn the_missing_section_and_a_slot_beyond_the_swarm_are_named_with_the_file() {
        assert_eq!(error(RING, 0), "ring.toml: the daemon needs a [limits] section");
        assert_eq!(error(&format!("{RING}{SECTIONS}"), 0), "ring.toml: the daemon needs an [fcu] section");
        assert_eq!(error(RING, 8), "ring.toml: --slot 8: the swarm has 8 slots");
    }
}
