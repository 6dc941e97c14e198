//! No heap allocation per control tick in the daemon's steady state, counted by a counting
//! global allocator (`stats_alloc`; this test binary's only test, so nothing else allocates
//! meanwhile). After a warm-up (buffers and tables reach their working size), a tick of
//! formation flight in a 16-drone signed mesh is: the own position in, the 15 neighbours'
//! signed reports read off a real loopback socket in batches, admitted, decoded and verified,
//! the control tick, and the report encoded and fanned out.

use std::alloc::System;
use std::net::SocketAddr;

use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use stencil::daemon::harness::{self, local_position};
use stencil::formation::Pattern;
use stencil::mesh::admission::{Admission, Budgets};
use stencil::mesh::protocol::{self, Beat, Phase};
use stencil::mesh::socket::{Batch, MeshSocket, BATCH};
use stencil::mesh::wire::{Codec, COMPONENT};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

const N: usize = 16;
const KEY: [u8; 32] = [5; 32];
const UNIX0: f64 = 1_797_000_000.0;

/// The 15 peers of slot 0, each with its socket, sending to the daemon's.
struct Swarm {
    peers: Vec<(Codec, MeshSocket)>,
    frame: Vec<u8>,
}

impl Swarm {
    fn report(&mut self, t: f64) {
        let ring = Pattern::ring(N, harness::RADIUS).expect("ring");
        for (k, (c, tx)) in self.peers.iter_mut().enumerate() {
            let p = ring.points()[k + 1];
            let m = protocol::state((t * 1e3) as u32, [p.x, p.y, -10.0], [0.0; 3]);
            c.encode_into(UNIX0 + t, &m, &mut self.frame);
            tx.fan_out(&self.frame);
        }
    }

    fn beat(&mut self, t: f64) {
        let beat = Beat {
            model: stencil::formation::Model::Floppy,
            seq: 0,
            phase: Phase::Formation,
            holding: false,
            fcu_link: true,
        };
        for (c, tx) in &mut self.peers {
            c.encode_into(UNIX0 + t, &beat.heartbeat(), &mut self.frame);
            tx.fan_out(&self.frame);
        }
    }
}

/// Allocations counted per part of the tick.
#[derive(Default)]
struct Parts {
    shell: stats_alloc::Stats,
    mesh: stats_alloc::Stats,
    control: stats_alloc::Stats,
}

fn add(into: &mut stats_alloc::Stats, r: &Region<System>) {
    let c = r.change();
    into.allocations += c.allocations;
    into.reallocations += c.reallocations;
    into.bytes_allocated += c.bytes_allocated;
}

#[test]
fn a_steady_tick_allocates_nothing_in_the_shell_and_one_frame_per_datagram() {
    let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
    let mut f = harness::flying("floppy", N, 0);
    let mut rx = MeshSocket::bind(any, &[], false).unwrap();
    let mut out_sock = MeshSocket::bind(any, &["127.0.0.1:9".parse().unwrap()], false).unwrap();
    let to = rx.local_addr().unwrap();
    let peers = (2..=N as u8)
        .map(|id| (Codec::new(id, COMPONENT, Some(KEY)), MeshSocket::bind(any, &[to], false).unwrap()))
        .collect();
    let mut swarm = Swarm { peers, frame: Vec::with_capacity(280) };
    let mut codec = Codec::new(1, COMPONENT, Some(KEY));
    let roster: Vec<u8> = (1..=N as u8).collect();
    let mut admission = Admission::new(&roster, Budgets::for_swarm(N, 20.0));
    let mut batch = Batch::default();
    let mut frame = Vec::with_capacity(280);
    let me = Pattern::ring(N, harness::RADIUS).unwrap().points()[0];
    let fcu = SocketAddr::from(harness::FCU_ADDR);
    let fcu_header = mavlink::MavHeader { system_id: 1, component_id: 1, sequence: 0 };

    let mut tick = |k: u32, f: &mut harness::Flying, parts: &mut Parts| -> usize {
        // From 3 s on: the harness's own reports (from other addresses, at 2 s) are stale.
        let t = 3.0 + 0.02 * k as f64;
        f.t = t;
        f.fcu_ms = 3000 + 20 * k;
        let expected = if k % 25 == 0 { 30 } else { 15 };
        if k % 25 == 0 {
            swarm.beat(t);
        }
        swarm.report(t);
        let give_up = std::time::Instant::now() + std::time::Duration::from_secs(2);
        let position = local_position(f.fcu_ms, me.x as f32, me.y as f32, -10.0);
        let r = Region::new(GLOBAL);
        let (o, sensed) = f.daemon.on_fcu(t, Some(fcu), &fcu_header, &position);
        assert!(sensed && o.is_empty());
        add(&mut parts.control, &r);
        let mut got = 0;
        loop {
            let r = Region::new(GLOBAL);
            let n = rx.recv_batch(&mut batch, BATCH);
            let admitted: [bool; BATCH] = std::array::from_fn(|i| {
                i < n && {
                    let (d, from) = batch.get(i);
                    admission.admit(t, from, d)
                }
            });
            add(&mut parts.shell, &r);
            let r = Region::new(GLOBAL);
            for (i, ok) in admitted.iter().enumerate().take(n) {
                assert!(ok);
                let (d, from) = batch.get(i);
                assert!(f.daemon.on_datagram(t, UNIX0 + t, &mut codec, from, d).is_empty());
            }
            add(&mut parts.mesh, &r);
            got += n;
            // Loopback delivers in the sender's call, unless the kernel defers it under load:
            // then wait for the rest (a short read is not the end).
            if n < BATCH && (got >= expected || std::time::Instant::now() > give_up) {
                break;
            }
            if n < BATCH {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        let r = Region::new(GLOBAL);
        let setpoint = f.daemon.control(t);
        assert_eq!(setpoint.len(), 1);
        drop(setpoint);
        let report = (k % 5 == 0).then(|| f.daemon.publish(t));
        add(&mut parts.control, &r);
        let r = Region::new(GLOBAL);
        for o in report.iter().flatten() {
            let stencil::daemon::Out::Mesh(m) = o else { panic!("a report to every peer: {o:?}") };
            codec.encode_into(UNIX0 + t, m, &mut frame);
            out_sock.fan_out(&frame);
        }
        add(&mut parts.shell, &r);
        got
    };
    let mut read = 0;
    for k in 0..200 {
        read += tick(k, &mut f, &mut Parts::default());
    }
    let (ticks, mut parts) = (1000, Parts::default());
    for k in 200..200 + ticks {
        read += tick(k, &mut f, &mut parts);
    }
    let datagrams = ticks as usize * 15 + (ticks as usize / 25) * 15;
    assert_eq!(read, 200 * 15 + 8 * 15 + datagrams, "every report and heartbeat read");
    assert_eq!(f.daemon.stats().stale_neighbour_events, 0);
    let c = &parts.control;
    println!(
        "over {ticks} ticks: shell {:?}, mesh {:?}; control tick {:.1} allocations and {:.0} bytes per tick",
        parts.shell,
        parts.mesh,
        c.allocations as f64 / ticks as f64,
        c.bytes_allocated as f64 / ticks as f64
    );
    assert_eq!((parts.shell.allocations, parts.shell.reallocations), (0, 0), "the shell: {:?}", parts.shell);
    let m = &parts.mesh;
    assert_eq!((m.allocations, m.reallocations), (datagrams, 0), "one read-ahead per datagram: {m:?}");
    assert!(m.bytes_allocated <= 400 * datagrams, "a frame's, not the default 16 KiB: {m:?}");
}
