//! What the coordinator reads about processes from `/proc`: the one parser of
//! `/proc/<pid>/stat` (state, CPU ticks, start time), `kB` fields of `/proc/<pid>/status` and
//! CPU time from `/proc/<pid>/schedstat`. Used to say whether a participant is stopped or
//! gone (drive, spawn), whether a dead run's coordinator is still alive (rundir) and what a
//! run cost (bench).

/// The fields of `/proc/<pid>/stat` the coordinator uses (proc(5)).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Stat {
    /// Field 3: `R`, `S`, `D`, `T` (stopped), `t` (tracing stop), `Z` (zombie), `X` (dead), …
    pub state: String,
    /// Fields 14 and 15: user and system CPU time, in clock ticks.
    pub utime: Option<u64>,
    pub stime: Option<u64>,
    /// Field 22: when the process started, in clock ticks since boot.
    pub start_time: Option<u64>,
}

impl Stat {
    /// Parses the text of `/proc/<pid>/stat`. The command name (field 2) may hold spaces and
    /// parentheses, so the fields are counted after its last `)`.
    pub fn parse(text: &str) -> Option<Self> {
        let rest = &text[text.rfind(')')? + 1..];
        let fields: Vec<&str> = rest.split_whitespace().collect();
        // Field n (1-based) is fields[n - 3].
        let number = |n: usize| fields.get(n - 3).and_then(|v| v.parse().ok());
        Some(Self {
            state: fields.first()?.to_string(),
            utime: number(14),
            stime: number(15),
            start_time: number(22),
        })
    }

    /// Reads and parses `/proc/<pid>/stat` (`None`: no such process, or unreadable).
    pub fn read(pid: u32) -> Option<Self> {
        Self::parse(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?)
    }

    /// Stopped by a signal (SIGSTOP) or by a tracer.
    pub fn is_stopped(&self) -> bool {
        matches!(self.state.as_str(), "T" | "t")
    }

    /// Exited: a zombie not yet reaped, or dead.
    pub fn is_dead(&self) -> bool {
        matches!(self.state.as_str(), "Z" | "X")
    }

    /// User + system CPU seconds (clock ticks of 1/100 s; 0 for a field that is missing).
    pub fn cpu_s(&self) -> f64 {
        (self.utime.unwrap_or(0) + self.stime.unwrap_or(0)) as f64 / 100.0
    }
}

/// The value of a `kB` line of `/proc/<pid>/status` (`VmRSS:`, `VmHWM:`), 0 if unreadable.
pub fn status_kb(pid: u32, field: &str) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| parse_status_kb(&s, field))
        .unwrap_or(0)
}

/// A process's proportional set size in kB (`Pss:` of `/proc/<pid>/smaps_rollup`: its private
/// pages plus its share of pages mapped by several, so the sum over processes is the memory
/// they take together, where the sum of RSS counts the shared binary and libc once per
/// process); 0 if unreadable.
pub fn pss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup"))
        .ok()
        .and_then(|s| parse_status_kb(&s, "Pss:"))
        .unwrap_or(0)
}

fn parse_status_kb(status: &str, field: &str) -> Option<u64> {
    status
        .lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
}

/// CPU seconds of a process: nanoseconds on the CPU from `/proc/<pid>/schedstat`, else user +
/// system clock ticks from `/proc/<pid>/stat`; 0 when neither can be read.
pub fn cpu_s(pid: u32) -> f64 {
    if let Some(ns) = std::fs::read_to_string(format!("/proc/{pid}/schedstat"))
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
    {
        return ns / 1e9;
    }
    Stat::read(pid).map_or(0.0, |s| s.cpu_s())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A line as the kernel writes it, with a command name that holds `) (` and spaces.
    const LINE: &str = "4242 (a) (b c) T 1 4242 4242 0 -1 4194560 100 0 0 0 250 75 0 0 20 0 1 0 987654 1000 10 18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 1 0 0 0 0 0\n";

    #[test]
    fn stat_fields_are_counted_after_the_last_parenthesis() {
        let s = Stat::parse(LINE).unwrap();
        assert_eq!(s.state, "T");
        assert_eq!(
            (s.utime, s.stime, s.start_time),
            (Some(250), Some(75), Some(987654))
        );
        assert!(s.is_stopped() && !s.is_dead());
        assert_eq!(s.cpu_s(), 3.25);
        let zombie = Stat::parse("7 (x) Z 1").unwrap();
        assert!(zombie.is_dead() && !zombie.is_stopped());
        assert_eq!((zombie.utime, zombie.start_time), (None, None));
        assert_eq!(Stat::parse("no parenthesis"), None);
        assert_eq!(Stat::parse("7 (x)"), None);
    }

    #[test]
    fn this_process_is_alive_and_has_a_start_time_and_memory() {
        let me = Stat::read(std::process::id()).unwrap();
        assert!(!me.is_stopped() && !me.is_dead(), "{me:?}");
        assert!(me.start_time.is_some(), "{me:?}");
        assert!(status_kb(std::process::id(), "VmRSS:") > 0);
        assert!(cpu_s(std::process::id()) > 0.0);
        // pid 0 has no /proc entry.
        assert_eq!(Stat::read(0), None);
        assert_eq!(status_kb(0, "VmRSS:"), 0);
    }

    #[test]
    fn status_lines_are_read_by_their_field() {
        let status = "Name:\tx\nVmHWM:\t    5120 kB\nVmRSS:\t    4096 kB\n";
        assert_eq!(parse_status_kb(status, "VmRSS:"), Some(4096));
        assert_eq!(parse_status_kb(status, "VmHWM:"), Some(5120));
        assert_eq!(parse_status_kb(status, "VmSwap:"), None);
    }
}
