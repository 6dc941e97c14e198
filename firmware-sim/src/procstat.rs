//! CPU time and memory of a process from Linux `/proc` (the demo's and the benchmarks' reports).

/// User + system CPU seconds of `pid` ("self" or a number), from `/proc/PID/stat`.
pub fn cpu_seconds(pid: &str) -> Option<f64> {
    parse_stat(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?)
}

/// A `/proc/PID/status` field in bytes (`VmRSS`, `VmHWM`, …).
pub fn memory_bytes(pid: &str, field: &str) -> Option<u64> {
    parse_status(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?, field)
}

/// utime + stime (fields 14 and 15 of proc(5)), in clock ticks of 1/100 s (USER_HZ on Linux).
/// A plain count of `/proc/PID/status` (`voluntary_ctxt_switches`, …).
pub fn status_count(pid: &str, field: &str) -> Option<u64> {
    parse_status(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?, field).map(|b| b / 1024)
}

fn parse_stat(s: &str) -> Option<f64> {
    // The command name (field 2) may contain spaces: the fields after it start at the last ')'.
    let rest = s.get(s.rfind(')')? + 2..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
}

fn parse_status(s: &str, field: &str) -> Option<u64> {
    let line = s.lines().find(|l| l.strip_prefix(field).is_some_and(|r| r.starts_with(':')))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_and_status_lines_parse() {
        let stat = "4242 (stencil d) S 1 4242 4242 0 -1 4194560 500 0 0 0 123 45 0 0 20 0 1 0 100 1000 200";
        assert_eq!(parse_stat(stat), Some(1.68));
        let status = "Name:\tstencil\nVmHWM:\t    6200 kB\nVmRSS:\t    6144 kB\n";
        assert_eq!(parse_status(status, "VmRSS"), Some(6144 * 1024));
        assert_eq!(parse_status(status, "VmHWM"), Some(6200 * 1024));
        assert_eq!(parse_status(status, "VmSwap"), None);
        assert!(status_count("self", "voluntary_ctxt_switches").is_some());
        assert!(cpu_seconds("self").is_some_and(|c| c >= 0.0));
    }
}
