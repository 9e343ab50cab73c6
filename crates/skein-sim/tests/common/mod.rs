//! Helpers shared by the test binaries that watch their own memory (each such test runs in a
//! binary of its own, so that the peak it reads is its own).

/// Peak resident memory of this process so far, bytes (Linux; `None` elsewhere).
pub fn peak_rss() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1e3)
}
