//! Per-tick compute of one daemon flying its slot of a 16-drone ring (Model A and Model B):
//! `Daemon::control` with a full peer table (extrapolation, Model B ghost fit, force, clamp,
//! setpoint message), and the sense-to-setpoint path (a LOCAL_POSITION_NED in — checked for
//! source, clock order and plausibility — then the tick). The daemon is driven into formation
//! flight through its real message handlers (`stencil::daemon::harness`); the demo's gains and
//! non-affine velocity damping (so each tick evaluates the stencil twice).

use criterion::{criterion_group, criterion_main, Criterion};
use stencil::daemon::harness::{flying, local_position};
use stencil::formation::{Model, Pattern};

const N: usize = 16;

fn bench(c: &mut Criterion) {
    for model in ["floppy", "rigid"] {
        let mut f = flying(model, N, 0);
        assert_eq!(f.daemon.model(), if model == "rigid" { Model::Rigid } else { Model::Floppy });
        let out = f.daemon.control(2.01);
        let accel = |out: &[stencil::daemon::Out]| {
            matches!(out, [stencil::daemon::Out::Fcu(mavlink::dialects::ardupilotmega::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp))]
                if sp.type_mask.bits() == stencil::daemon::autopilot::MASK_ACCEL)
        };
        assert!(accel(&out), "one acceleration setpoint per tick: {out:?}");
        c.bench_function(&format!("daemon_tick_{model}_n16"), |b| {
            b.iter(|| f.daemon.control(std::hint::black_box(2.01)))
        });
        let me = Pattern::ring(N, stencil::daemon::harness::RADIUS).unwrap().points()[0];
        let mut ms = 2000u32;
        ms += 1;
        f.fcu(&local_position(ms, me.x as f32, me.y as f32, -10.0));
        assert!(accel(&f.daemon.control(2.01)), "a new own sample still gives the force");
        c.bench_function(&format!("daemon_sense_to_setpoint_{model}_n16"), |b| {
            b.iter(|| {
                // A new sample each time (1 ms apart on the autopilot's clock), so it is taken;
                // the daemon's clock stays put so the peers' reports stay fresh.
                ms += 1;
                f.t = 2.01;
                f.fcu(&local_position(ms, me.x as f32, me.y as f32, -10.0));
                f.daemon.control(f.t)
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
