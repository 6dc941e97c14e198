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
    /// Re-slots (the flying set changed), the slots flying now, and the UNIX times of each.
    pub reslots: u64,
    pub flying_slots: usize,
    pub reslots_unix: Vec<f64>,
    pub mesh_in: u64,
    /// Mesh datagrams sent (reports, heartbeats, relays, requests, replies).
    pub mesh_out: u64,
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
    /// Control-tick compute time (µs): mean and max since start.
    pub tick_us_mean: f64,
    pub tick_us_max: f64,
    /// Sense-to-setpoint latency of the live loop (LOCAL_POSITION_NED read → setpoint written).
    pub sense_to_setpoint: LatencySummary,
}
