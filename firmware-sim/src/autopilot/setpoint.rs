//! SET_POSITION_TARGET_LOCAL_NED read as each autopilot reads it. Pure.
//!
//! PX4 (`MavlinkReceiver::handle_message_set_position_target_local_ned`): only MAV_FRAME_LOCAL_NED
//! and MAV_FRAME_BODY_NED; a message with the FORCE bit is dropped; every ignored or non-finite
//! component becomes "not set" *per axis*, so position z with acceleration x/y is valid.
//! ArduPilot Copter (`GCS_MAVLINK_Copter::handle_message_set_position_target_local_ned`): a group
//! (position, velocity, acceleration) counts as ignored only when all three of its bits are set;
//! the accepted combinations are pos, pos+vel, vel, vel+acc, acc; anything else, and the FORCE bit,
//! re-initialises GUIDED (the vehicle stops).

use super::control::{Axis, Target};
use crate::vehicle::estimate::Estimate;
use mavlink::dialects::ardupilotmega::{MavFrame, SET_POSITION_TARGET_LOCAL_NED_DATA};
use nalgebra::Vector3;

pub const X_IGNORE: u16 = 1;
pub const POS_IGNORE: u16 = 0b111;
pub const VEL_IGNORE: u16 = 0b111 << 3;
pub const ACC_IGNORE: u16 = 0b111 << 6;
pub const FORCE_SET: u16 = 512;
pub const YAW_IGNORE: u16 = 1024;
pub const YAW_RATE_IGNORE: u16 = 2048;

fn rotate(yaw: f64, v: Vector3<f64>) -> Vector3<f64> {
    let (s, c) = yaw.sin_cos();
    Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

fn yaw_parts(m: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> (Option<f64>, Option<f64>) {
    let mask = m.type_mask.bits();
    let yaw = (mask & YAW_IGNORE == 0 && m.yaw.is_finite()).then_some(m.yaw as f64);
    let rate = (mask & YAW_RATE_IGNORE == 0 && m.yaw_rate.is_finite()).then_some(m.yaw_rate as f64);
    (yaw, rate)
}

/// PX4: the target, or why the message is dropped. MAV_FRAME_LOCAL_NED positions are in the
/// vehicle's local frame, whose origin (where its estimator started) is `origin` in the world.
pub fn px4(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    est: &Estimate,
    origin: Vector3<f64>,
) -> Result<Target, &'static str> {
    let body = match m.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => false,
        MavFrame::MAV_FRAME_BODY_NED => true,
        _ => return Err("unsupported frame"),
    };
    let mask = m.type_mask.bits();
    if mask & FORCE_SET != 0 {
        return Err("force setpoints not supported");
    }
    let get = |bit: u16, v: f32| (mask & (X_IGNORE << bit) == 0 && v.is_finite()).then_some(v as f64);
    let pos = [get(0, m.x), get(1, m.y), get(2, m.z)];
    let mut vel = [get(3, m.vx), get(4, m.vy), get(5, m.vz)];
    let mut acc = [get(6, m.afx), get(7, m.afy), get(8, m.afz)];
    let mut pos = pos;
    if body {
        let rot = |v: &mut [Option<f64>; 3]| {
            if v[0].is_some() || v[1].is_some() {
                let r = rotate(est.yaw, Vector3::new(v[0].unwrap_or(0.0), v[1].unwrap_or(0.0), 0.0));
                v[0] = Some(r.x);
                v[1] = Some(r.y);
            }
        };
        rot(&mut vel);
        rot(&mut acc);
        if pos[0].is_some() || pos[1].is_some() {
            rot(&mut pos);
            pos[0] = pos[0].map(|p| p + est.pos.x);
            pos[1] = pos[1].map(|p| p + est.pos.y);
        }
        pos[2] = pos[2].map(|p| p + est.pos.z);
    } else {
        for (i, p) in pos.iter_mut().enumerate() {
            *p = p.map(|v| v + origin[i]);
        }
    }
    let axes = [0, 1, 2].map(|i| Axis { pos: pos[i], vel: vel[i], acc: acc[i] });
    if axes.iter().any(Axis::is_empty) {
        return Err("an axis has no finite setpoint");
    }
    let (yaw, yaw_rate) = yaw_parts(m);
    Ok(Target { axes, yaw, yaw_rate })
}

/// An ArduPilot GUIDED target (its `ModeGuided::SubMode`s that this message can select).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Guided {
    Pos(Vector3<f64>),
    PosVel(Vector3<f64>, Vector3<f64>),
    Vel(Vector3<f64>),
    VelAccel(Vector3<f64>, Vector3<f64>),
    Accel(Vector3<f64>),
    /// `mode_guided.init(true)`: stop and hold.
    Stop,
}

/// ArduPilot Copter: the GUIDED target with yaw and yaw rate, or why the message is ignored.
/// MAV_FRAME_LOCAL_NED positions are relative to the vehicle's local origin, `origin` in the world.
pub fn ardupilot(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    est: &Estimate,
    origin: Vector3<f64>,
) -> Result<(Guided, Option<f64>, Option<f64>), &'static str> {
    let (body, offset) = match m.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (false, false),
        MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (false, true),
        MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED => (true, true),
        _ => return Err("unsupported frame"),
    };
    let mask = m.type_mask.bits();
    let (yaw, yaw_rate) = yaw_parts(m);
    if mask & FORCE_SET != 0 {
        return Ok((Guided::Stop, yaw, yaw_rate));
    }
    let pos_ignore = mask & POS_IGNORE == POS_IGNORE;
    let vel_ignore = mask & VEL_IGNORE == VEL_IGNORE;
    let acc_ignore = mask & ACC_IGNORE == ACC_IGNORE;
    let v3 = |x: f32, y: f32, z: f32| Vector3::new(x as f64, y as f64, z as f64);
    let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
    let mut pos = v3(m.x, m.y, m.z);
    let mut vel = v3(m.vx, m.vy, m.vz);
    let mut acc = v3(m.afx, m.afy, m.afz);
    if (!pos_ignore && !finite(&pos)) || (!vel_ignore && !finite(&vel)) || (!acc_ignore && !finite(&acc)) {
        return Err("non-finite setpoint");
    }
    if body {
        pos = rotate(est.yaw, pos);
        vel = rotate(est.yaw, vel);
        acc = rotate(est.yaw, acc);
    }
    if offset {
        pos += est.pos;
    } else {
        pos += origin;
    }
    let g = match (pos_ignore, vel_ignore, acc_ignore) {
        (false, false, _) => Guided::PosVel(pos, vel),
        (true, false, true) => Guided::Vel(vel),
        (true, false, false) => Guided::VelAccel(vel, acc),
        (true, true, false) => Guided::Accel(acc),
        (false, true, true) => Guided::Pos(pos),
        _ => Guided::Stop,
    };
    Ok((g, yaw, yaw_rate))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::PositionTargetTypemask;

    pub(crate) fn msg(mask: u16, frame: MavFrame) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: 1.0,
            y: 2.0,
            z: -3.0,
            vx: 0.1,
            vy: 0.2,
            vz: 0.3,
            afx: 0.5,
            afy: -0.5,
            afz: 0.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            coordinate_frame: frame,
            ..Default::default()
        }
    }

    #[test]
    fn px4_reads_per_axis_accel_xy_with_altitude_held() {
        // Ignore x/y position, all velocity, z acceleration, yaw rate.
        let mask = 0b011 | VEL_IGNORE | (1 << 8) | YAW_RATE_IGNORE;
        let t = px4(&msg(mask, MavFrame::MAV_FRAME_LOCAL_NED), &Estimate::default(), Vector3::zeros()).unwrap();
        assert_eq!(t.axes[0], Axis { pos: None, vel: None, acc: Some(0.5) });
        assert_eq!(t.axes[1], Axis { pos: None, vel: None, acc: Some(-0.5) });
        assert_eq!(t.axes[2], Axis { pos: Some(-3.0), vel: None, acc: None });
    }

    #[test]
    fn px4_drops_force_other_frames_nan_and_empty_axes() {
        let e = Estimate::default();
        assert!(px4(&msg(POS_IGNORE | VEL_IGNORE | FORCE_SET, MavFrame::MAV_FRAME_LOCAL_NED), &e, Vector3::zeros())
            .is_err());
        assert!(px4(&msg(POS_IGNORE | VEL_IGNORE, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), &e, Vector3::zeros())
            .is_err());
        assert!(px4(&msg(POS_IGNORE | ACC_IGNORE | VEL_IGNORE, MavFrame::MAV_FRAME_LOCAL_NED), &e, Vector3::zeros())
            .is_err());
        let mut m = msg(POS_IGNORE | VEL_IGNORE, MavFrame::MAV_FRAME_LOCAL_NED);
        m.afx = f32::NAN;
        assert!(px4(&m, &e, Vector3::zeros()).is_err(), "NaN on the only x component leaves x without a setpoint");
    }

    #[test]
    fn ardupilot_needs_whole_groups() {
        let e = Estimate::default();
        let g = |mask| ardupilot(&msg(mask, MavFrame::MAV_FRAME_LOCAL_NED), &e, Vector3::zeros()).unwrap().0;
        assert!(matches!(g(POS_IGNORE | VEL_IGNORE), Guided::Accel(a) if a == Vector3::new(0.5, -0.5, 0.0)));
        // A partial ignore mask does not ignore the group: all three axes are flown, z included.
        let mut m = msg(POS_IGNORE | VEL_IGNORE | (1 << 8), MavFrame::MAV_FRAME_LOCAL_NED);
        m.afz = -1.0;
        assert!(matches!(ardupilot(&m, &e, Vector3::zeros()).unwrap().0, Guided::Accel(a) if a.z == -1.0));
        // Position z with acceleration x/y: pos+acc is not an accepted combination → stop.
        assert_eq!(g(0b011 | VEL_IGNORE | (1 << 8)), Guided::Stop);
        assert_eq!(g(POS_IGNORE | VEL_IGNORE | FORCE_SET), Guided::Stop);
        assert!(matches!(g(VEL_IGNORE | ACC_IGNORE), Guided::Pos(_)));
        assert!(matches!(g(POS_IGNORE | ACC_IGNORE), Guided::Vel(_)));
    }

    #[test]
    fn body_frame_rotates_by_heading() {
        let e = Estimate { yaw: std::f64::consts::FRAC_PI_2, ..Default::default() };
        let t = px4(&msg(POS_IGNORE | VEL_IGNORE, MavFrame::MAV_FRAME_BODY_NED), &e, Vector3::zeros()).unwrap();
        // Body forward 0.5, right −0.5 while facing east → north 0.5, east 0.5.
        assert!((t.axes[0].acc.unwrap() - 0.5).abs() < 1e-9);
        assert!((t.axes[1].acc.unwrap() - 0.5).abs() < 1e-9);
    }

    #[test]
    fn local_ned_positions_are_in_the_vehicles_own_frame_not_the_worlds() {
        // A vehicle that started 10 m north, 5 m east of home: its LOCAL_NED (0, 0, −3) is 3 m
        // above where it started, as LOCAL_POSITION_NED reports it.
        let origin = Vector3::new(10.0, 5.0, 0.0);
        let mut m = msg(VEL_IGNORE | ACC_IGNORE, MavFrame::MAV_FRAME_LOCAL_NED);
        (m.x, m.y, m.z) = (0.0, 0.0, -3.0);
        let t = px4(&m, &Estimate::default(), origin).unwrap();
        assert_eq!(t.axes.map(|a| a.pos), [Some(10.0), Some(5.0), Some(-3.0)]);
        let (g, _, _) = ardupilot(&m, &Estimate::default(), origin).unwrap();
        assert_eq!(g, Guided::Pos(Vector3::new(10.0, 5.0, -3.0)));
        m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_OFFSET_NED;
        let e = Estimate { pos: Vector3::new(1.0, 1.0, -2.0), ..Estimate::default() };
        let (g, _, _) = ardupilot(&m, &e, origin).unwrap();
        assert_eq!(g, Guided::Pos(Vector3::new(1.0, 1.0, -5.0)), "offsets are from the vehicle");
    }
}
