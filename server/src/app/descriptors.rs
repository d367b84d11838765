//! The process's limit on open file descriptors: each connection holds one, so the server
//! raises its soft limit to the hard limit at start and keeps its connection bound below it,
//! so accepting never fails for want of descriptors (docs/service.md §4).

/// Descriptors kept for the database, its readers, the listener and the logs (beside the
/// connections).
const RESERVED: u64 = 128;

/// Raises the soft limit on open descriptors to the hard limit and returns the soft limit now
/// in force (`None` where the platform has none to read).
pub fn raise_to_hard_limit() -> Option<u64> {
    #[cfg(unix)]
    {
        let mut limit = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit and setrlimit only read and write the struct passed.
        if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) } != 0 {
            return None;
        }
        if limit.rlim_cur < limit.rlim_max {
            let raised = libc::rlimit {
                rlim_cur: limit.rlim_max,
                rlim_max: limit.rlim_max,
            };
            // SAFETY: as above. Refused (macOS caps an unlimited hard limit): the old one holds.
            if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } == 0 {
                limit = raised;
            }
        }
        // `rlim_t` is 64 bits on Linux and macOS, not on every Unix.
        #[allow(clippy::unnecessary_cast)]
        Some(limit.rlim_cur as u64)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// The most connections to serve at once: `wanted`, lowered to fit `soft_limit` descriptors
/// with the reserved ones kept.
pub fn connections_within(wanted: u32, soft_limit: Option<u64>) -> usize {
    let fit = soft_limit.map_or(u64::MAX, |n| n.saturating_sub(RESERVED).max(1));
    u64::from(wanted).min(fit) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connections_leave_room_for_the_database() {
        assert_eq!(connections_within(4096, Some(1024)), 1024 - 128);
        assert_eq!(connections_within(4096, Some(1 << 20)), 4096);
        assert_eq!(connections_within(4096, Some(16)), 1);
        assert_eq!(connections_within(10, None), 10);
    }
}
