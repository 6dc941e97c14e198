//! Counters a daemon keeps and writes to its `--stats` file (JSON) every second: what it flew,
//! what it refused and why.

use serde::Serialize;

use super::latency::LatencySummary;

#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    pub slot: usize,
    pub sysid: u8,
    pub model: String,
    pub model_seq: u16,
    pub phase: String,
    /// Wall-clock (UNIX, s) times at which this daemon adopted a new model.
    pub model_switches_unix: Vec<(String, f64)>,
    pub setpoints_sent: u64,
    pub setpoints_clamped: u64,
    pub setpoints_fenced: u64,
    /// Ticks on which the force could not be computed (or the own position was not trusted)
    /// and the drone held position.
    pub hold_ticks: u64,
    /// A neighbour's report went stale (fresh → stale transitions).
    pub stale_neighbour_events: u64,
    /// Ticks computed with a reduced Ω (some member missing).
    pub reduced_ticks: u64,
    /// Members left out of a tick's force as outliers, summed over ticks (`formation::outliers`).
    pub outliers_left_out: u64,
    /// Re-slots (the flying set changed), the slots flying now, and the UNIX times of each.
    pub reslots: u64,
    pub flying_slots: usize,
    pub reslots_unix: Vec<f64>,
    pub mesh_in: u64,
    /// Mesh datagrams sent (reports, heartbeats, relays, requests, replies).
    pub mesh_out: u64,
    /// Mesh bytes (MAVLink frames, UDP payload: add 28 B per datagram for IPv4 and UDP)
    /// received (all read, dropped ones too) and sent, and their rates over the last stats
    /// interval, B/s: the radio budget of docs/deploy.md, measured.
    pub mesh_bytes_in: u64,
    pub mesh_bytes_out: u64,
    pub mesh_bytes_in_per_s: f64,
    pub mesh_bytes_out_per_s: f64,
    /// `mesh.far`: peers served every report now (they hold a lease), peers this daemon needs
    /// at the full rate, and the requests for it received and sent.
    pub mesh_full_rate_peers: usize,
    pub mesh_needed_peers: usize,
    pub mesh_rate_requests_in: u64,
    pub mesh_rate_requests_out: u64,
    pub mesh_unknown_system: u64,
    pub mesh_malformed: u64,
    /// Frames refused by signing (unsigned, bad signature, replayed, outside the window).
    pub mesh_signature_refused: u64,
    /// Neighbour reports refused (non-finite, outside the fence, out of order, a jump).
    pub mesh_rejected_reports: u64,
    /// Roster ids quarantined for repeated implausible reports (src/mesh/peers.rs).
    pub mesh_quarantines: u64,
    /// Reports of a fresh neighbour from another address than its own (src/mesh/peers.rs).
    pub mesh_wrong_source: u64,
    /// Commands taken (first copy), copies answered from memory, commands malformed.
    pub commands_taken: u64,
    pub commands_duplicate: u64,
    pub commands_malformed: u64,
    /// Commands relayed; new commands not relayed because the relay budget was spent.
    pub relayed: u64,
    pub relay_budget_spent: u64,
    /// Swarm commands from ground stations behind the autopilot: taken (first copies and
    /// repeats), refused (switched off, unknown, malformed, not a ground id).
    pub gcs_commands: u64,
    pub gcs_commands_refused: u64,
    /// Mesh datagrams left in the socket for the next tick (reads per tick are bounded).
    pub mesh_reads_deferred: u64,
    /// Mesh datagrams dropped unread by the flood budgets (`mesh::admission`).
    pub mesh_flood_dropped: u64,
    /// Status subscriptions refused (too many subscribers, or not a ground id).
    pub subscribers_refused: u64,
    pub fcu_link_losses: u64,
    pub fcu_reconnects: u64,
    pub fcu_flavour: Option<String>,
    /// Messages from the own autopilot, and whether it accepted the stream requests (the
    /// control-rate LOCAL_POSITION_NED and the unused streams turned off).
    pub fcu_in: u64,
    pub fcu_streams_set: bool,
    /// Frames on the autopilot link from another (system, component) or another address.
    pub fcu_foreign_frames: u64,
    /// Datagrams a `udpout` autopilot link dropped because they came from another address.
    pub fcu_foreign_datagrams: u64,
    /// Own positions refused (non-finite, time going backwards, a jump, outside the fence).
    pub fcu_rejected_positions: u64,
    /// HOME_POSITION changes heard while armed (logged, not applied: the frame is frozen).
    pub fcu_home_changes_ignored: u64,
    /// HOME_POSITIONs refused because they put the local frame outside the geofence.
    pub fcu_home_refused: u64,
    pub last_force: f64,
    pub last_chi: Option<f64>,
    pub last_x: Option<f64>,
    /// The shell's cost counters (src/daemon/run.rs), since start: control ticks run, times
    /// the shell's loop woke (one per event it handled), system calls made on the mesh socket
    /// (batched: `recvmmsg`/`sendmmsg` on Linux) and on the autopilot link (datagrams read and
    /// frames written). The async runtime's own calls (its `epoll_wait`, the read that finds
    /// a socket empty) are not counted here: docs/performance-daemon.md measures them.
    pub control_ticks: u64,
    pub shell_wakeups: u64,
    pub mesh_calls: u64,
    pub fcu_calls: u64,
    /// Control-tick compute time (µs): mean and max since start.
    pub tick_us_mean: f64,
    pub tick_us_max: f64,
    /// Sense-to-setpoint latency of the live loop (LOCAL_POSITION_NED read → setpoint written).
    pub sense_to_setpoint: LatencySummary,
    /// `fcu.clock` ("host" or "autopilot") and the daemon's time on it at the last write, s
    /// (on the autopilot's clock: its time plus an offset fixed at the first sample and at
    /// each restart); the autopilot restarts seen (its time went back) and the stops of its
    /// time (no newer sample for `daemon::clock::STALL_S` of host time).
    pub clock: String,
    pub clock_s: f64,
    pub autopilot_restarts: u64,
    pub autopilot_time_stops: u64,
}

/// The mesh's byte rates between two stats writes.
#[derive(Clone, Copy, Debug, Default)]
pub struct ByteRates {
    at: Option<f64>,
    bytes_in: u64,
    bytes_out: u64,
}

impl ByteRates {
    /// Sets `st`'s rates from its byte counters at `now` (s); the first call only remembers.
    pub fn update(&mut self, now: f64, st: &mut Stats) {
        if let Some(at) = self.at.filter(|&at| now > at) {
            st.mesh_bytes_in_per_s = (st.mesh_bytes_in - self.bytes_in) as f64 / (now - at);
            st.mesh_bytes_out_per_s = (st.mesh_bytes_out - self.bytes_out) as f64 / (now - at);
        }
        *self = Self { at: Some(now), bytes_in: st.mesh_bytes_in, bytes_out: st.mesh_bytes_out };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_the_bytes_between_two_writes_over_their_interval() {
        let (mut r, mut st) = (ByteRates::default(), Stats::default());
        st.mesh_bytes_in = 1000;
        r.update(10.0, &mut st);
        assert_eq!(st.mesh_bytes_in_per_s, 0.0, "nothing to compare with yet");
        st.mesh_bytes_in += 3000;
        st.mesh_bytes_out += 500;
        r.update(12.0, &mut st);
        assert_eq!((st.mesh_bytes_in_per_s, st.mesh_bytes_out_per_s), (1500.0, 250.0));
    }
}
