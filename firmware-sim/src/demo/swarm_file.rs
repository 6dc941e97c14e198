//! The swarm file the demo's daemons fly, built from the `stencil` crate's typed config structs
//! (so it cannot drift from the schema) and validated before any daemon starts.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use stencil::config::{ControlConfig, FarRate, FcuConfig, GeoPoint, MeshConfig, PatternSpec, SwarmFile, SwarmSection};
use stencil::formation::swarm::{FloppySpec, RigidSpec};
use stencil::formation::Model;
use stencil::setpoint::Limits;

use super::error::{DemoError, Result};
use super::options::{Law, Options};

/// Where the daemons bind and send.
pub struct MeshPlan {
    pub binds: Vec<SocketAddr>,
    pub send_to: Vec<SocketAddr>,
    pub shared: bool,
}

/// The mesh's signing: the key file (relative to the swarm file) and the daemons' state folder.
pub struct Signing {
    pub key_file: PathBuf,
    pub state_dir: PathBuf,
}

/// The swarm file of a ring of `--vehicles` on the planned mesh, flying `law` around `centre`.
pub fn swarm_file(
    a: &Options,
    law: Law,
    mesh: &MeshPlan,
    signing: Option<&Signing>,
    origin: GeoPoint,
    centre: [f64; 2],
) -> SwarmFile {
    let mut m = MeshConfig::new(mesh.binds[0], mesh.send_to.clone());
    m.shared_port = mesh.shared;
    m.far = a.mesh_far_rate.map(|rate_hz| FarRate { rate_hz, ..FarRate::default() });
    if let Some(s) = signing {
        m.key_file = Some(s.key_file.clone());
        m.state_dir = s.state_dir.clone();
    }
    let mut control = ControlConfig::new(1.0);
    control.centre = centre;
    control.law = law.into();
    control.damping.floppy = a.damping_floppy;
    control.damping.rigid = a.damping_rigid;
    control.affine_hold.stiffness = a.affine_k;
    control.affine_hold.damping = a.affine_c;
    let mut fcu = FcuConfig::new("udpin:127.0.0.1:14540");
    fcu.swarm_origin = Some(origin);
    let mut limits = Limits::new(3.0, a.altitude, 200.0);
    limits.max_vertical_accel = 2.0;
    SwarmFile {
        swarm: SwarmSection { model: Model::Floppy, name: Some(format!("demo-ring{}", a.vehicles)) },
        pattern: PatternSpec::Ring { bots: a.vehicles, radius: a.radius },
        floppy: FloppySpec { h_x: a.h_floppy, neighbours: None },
        rigid: RigidSpec::with_h_x(a.h_rigid),
        roster: None,
        limits: Some(limits),
        mesh: Some(m),
        control: Some(control),
        fcu: Some(fcu),
        path: PathBuf::new(),
    }
}

/// Writes `file` to `path` and reads it back through the daemon's own validation, so a swarm
/// the daemons would refuse fails here, before anything starts.
pub fn write(file: &SwarmFile, path: &Path) -> Result<()> {
    let text = format!("# Written by `stencil-sim demo`.\n{}", toml::to_string(file)?);
    std::fs::write(path, text).map_err(|e| DemoError::at(format!("writing {}", path.display()), e))?;
    SwarmFile::open(path).map_err(|e| DemoError::config(format!("the demo's own swarm file {}", path.display()), e))?;
    Ok(())
}
