//! The swarm frame: one local NED frame shared by every vehicle. Each autopilot reports
//! LOCAL_POSITION_NED relative to its own origin (PX4 SITL and `stencil-sim`: the spawn point);
//! HOME_POSITION gives that origin's place on the Earth, and a configured swarm origin turns it
//! into a constant offset (local tangent plane, equirectangular: exact to millimetres over a
//! few kilometres). Pure.

use crate::config::GeoPoint;

const EARTH_RADIUS: f64 = 6_378_137.0;

/// North, east, down of a geodetic point from `origin`, m (equirectangular tangent plane).
pub fn ned_of(origin: &GeoPoint, lat: f64, lon: f64, alt: f64) -> [f64; 3] {
    let north = (lat - origin.lat).to_radians() * EARTH_RADIUS;
    let east = (lon - origin.lon).to_radians() * EARTH_RADIUS * origin.lat.to_radians().cos();
    [north, east, origin.alt - alt]
}

/// Where a vehicle's local frame origin sits in the swarm frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOffset {
    pub ned: [f64; 3],
}

impl FrameOffset {
    /// No offset: the vehicle's local frame is the swarm frame (common EKF origin).
    pub const IDENTITY: Self = Self { ned: [0.0; 3] };

    /// From HOME_POSITION: home is at `home_local` (x, y, z) in the vehicle's local frame and at
    /// (lat, lon in 1e-7 degrees, altitude in mm AMSL) on the Earth.
    pub fn from_home(origin: &GeoPoint, lat_e7: i32, lon_e7: i32, alt_mm: i32, home_local: [f32; 3]) -> Self {
        let home = ned_of(origin, lat_e7 as f64 * 1e-7, lon_e7 as f64 * 1e-7, alt_mm as f64 * 1e-3);
        Self { ned: [0, 1, 2].map(|i| home[i] - home_local[i] as f64) }
    }

    pub fn to_swarm(&self, local: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| local[i] + self.ned[i])
    }

    pub fn to_local(&self, swarm: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| swarm[i] - self.ned[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_home_north_east_of_the_origin_offsets_the_local_frame() {
        let o = GeoPoint { lat: 47.397742, lon: 8.545594, alt: 488.0 };
        // 10 m north, 5 m east, as the simulator encodes it (same equirectangular formula).
        let lat = o.lat + (10.0 / EARTH_RADIUS).to_degrees();
        let lon = o.lon + (5.0 / (EARTH_RADIUS * o.lat.to_radians().cos())).to_degrees();
        let f = FrameOffset::from_home(&o, (lat * 1e7) as i32, (lon * 1e7) as i32, 488_000, [0.0; 3]);
        assert!((f.ned[0] - 10.0).abs() < 0.02 && (f.ned[1] - 5.0).abs() < 0.02 && f.ned[2].abs() < 1e-9, "{f:?}");
        let s = f.to_swarm([1.0, 2.0, -3.0]);
        let back = f.to_local(s);
        assert!((back[0] - 1.0).abs() < 1e-12 && (back[2] + 3.0).abs() < 1e-12);
    }

    #[test]
    fn home_away_from_the_local_origin_is_subtracted() {
        let o = GeoPoint { lat: 0.0, lon: 0.0, alt: 0.0 };
        let f = FrameOffset::from_home(&o, 0, 0, 2_000, [1.0, -1.0, -2.0]);
        assert_eq!(f.ned, [-1.0, 1.0, 0.0]);
    }
}
