//! `stencil-sim px4-hil`: serves N real PX4 instances (airframe 10016 `none_iris`, `px4 -i i`)
//! on TCP 4560 + i with 6-DoF multicopters in one shared wind, lock-stepped. The options are
//! `json-physics`'s (same world); the port base defaults to PX4's 4560 (stride 1). Prints one
//! JSON line with the listening addresses on stdout, then runs; a JSON line of counters at the end.
//! Without --config the vehicle is the iris PX4's airframe is tuned for (`px4_hil::sim::iris`).

use crate::px4_hil::noise::NoiseParams;
use crate::px4_hil::protocol::{Home, MagField};
use crate::px4_hil::server::{serve, ServeOptions};
use crate::px4_hil::sim::Sensors;

/// Arguments of `stencil-sim px4-hil`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub world: super::json_physics::Args,
    /// Home latitude, deg (every instance's; PX4_HOME_LAT must agree).
    #[arg(long, default_value_t = Home::default().lat)]
    pub home_lat: f64,
    /// Home longitude, deg.
    #[arg(long, default_value_t = Home::default().lon)]
    pub home_lon: f64,
    /// Home altitude AMSL, m.
    #[arg(long, default_value_t = Home::default().alt)]
    pub home_alt: f64,
    /// World seconds per wall second once PX4 is lock-stepped (1: real time, for daemons and
    /// ground tools on the host clock); 0: as fast as the lock-step allows.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Scale of the HIL_SENSOR noise (1: the levels of PX4's own simulators; 0: none — PX4 then
    /// drops its magnetometer and barometer as stale and will not arm).
    #[arg(long, default_value_t = 1.0)]
    pub sensor_noise: f64,
    /// Earth's field DECLINATION INCLINATION (deg) STRENGTH (gauss), as PX4's World Magnetic Model
    /// tables give it at the home; the default is PX4's value at its default home (Zurich).
    #[arg(long, num_args = 3, value_names = ["DECL", "INCL", "GAUSS"])]
    pub mag_field: Option<Vec<f64>>,
    /// With --turbulence: the regime map's field instead (`regime::wind`: integral length L m,
    /// modes down to R_s/4, random phases), so a flight here is a point of the map.
    #[arg(long, requires = "ring_radius")]
    pub integral_length: Option<f64>,
    /// The ring radius R_s of --integral-length, m.
    #[arg(long)]
    pub ring_radius: Option<f64>,
}

/// The field and noise of the HIL_SENSOR messages.
fn sensors(args: &Args, home: &Home) -> anyhow::Result<Sensors> {
    let field = match args.mag_field.as_deref() {
        Some(&[declination_deg, inclination_deg, strength_gauss]) => {
            MagField { declination_deg, inclination_deg, strength_gauss }
        }
        Some(_) => anyhow::bail!("--mag-field: three numbers"),
        None => {
            let d = Home::default();
            let (dn, de) =
                ((home.lat - d.lat).to_radians(), (home.lon - d.lon).to_radians() * d.lat.to_radians().cos());
            let km = dn.hypot(de) * 6371.0;
            if km > 20.0 {
                tracing::warn!(km, "home far from PX4's default: give --mag-field as PX4's tables have it there");
            }
            MagField::PX4_DEFAULT_HOME
        }
    };
    let s = args.sensor_noise;
    if !(s.is_finite() && s >= 0.0) {
        anyhow::bail!("--sensor-noise: must be >= 0, got {s}");
    }
    let d = NoiseParams::default();
    let noise = NoiseParams { gyro: d.gyro * s, accel: d.accel * s, mag: d.mag.map(|m| m * s), baro_pa: d.baro_pa * s };
    Ok(Sensors { field, noise })
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let mut cfg = super::json_physics::config(&args.world)?;
    if args.world.config.is_none() {
        cfg.multicopter = crate::px4_hil::sim::iris(cfg.multicopter.frame);
    }
    if let (Some(l), Some(r)) = (args.integral_length, args.ring_radius) {
        let Some(rms) = args.world.turbulence else { anyhow::bail!("--integral-length needs --turbulence") };
        if !(l.is_finite() && l > 0.0 && r.is_finite() && r > 0.0) {
            anyhow::bail!("--integral-length {l} --ring-radius {r}: both must be > 0");
        }
        cfg.wind = crate::regime::wind::field(rms, l, r, args.world.wind_seed);
    }
    let duration = args.world.duration;
    if duration.is_some_and(|d| !(d.is_finite() && d > 0.0)) {
        anyhow::bail!("--duration: must be > 0");
    }
    let home = Home { lat: args.home_lat, lon: args.home_lon, alt: args.home_alt };
    if !(home.lat.abs() < 85.0 && home.lon.abs() <= 180.0 && home.alt.is_finite()) {
        anyhow::bail!("--home-lat/--home-lon/--home-alt: {home:?} is not a place");
    }
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        anyhow::bail!("--speed: must be >= 0 (0: as fast as the lock-step allows), got {}", args.speed);
    }
    let sensors = sensors(&args, &home)?;
    let opts = ServeOptions {
        bind: cfg.endpoints.bind.clone(),
        port_base: args.world.port_base.unwrap_or(4560),
        duration,
        home,
        speed: (args.speed > 0.0).then_some(args.speed),
        sensors,
    };
    tracing::info!(vehicles = cfg.vehicles, port_base = opts.port_base, "stencil-sim px4-hil");
    let stats = serve(&cfg, &opts, super::print_endpoints)?;
    println!("{}", serde_json::json!({ "stats": stats }));
    Ok(())
}
