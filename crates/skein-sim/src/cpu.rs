//! The calling thread's CPU time, for the per-cycle compute numbers (`cycle_compute_ms`): CPU
//! time, unlike wall-clock time, does not grow when the machine is loaded or the thread waits.
//! Measured outside the pure agent; it never enters the outputs of a reproducible run.

/// CPU time this thread has used, s (Linux and other Unix: `CLOCK_THREAD_CPUTIME_ID`; elsewhere
/// a monotonic wall clock, which over-reports under load).
pub fn thread_seconds() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of libc.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    use std::sync::OnceLock;
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_secs_f64()
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_time_grows_with_work_and_not_with_sleep() {
        let a = super::thread_seconds();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let b = super::thread_seconds();
        let mut x = 0u64;
        let spin = std::time::Instant::now();
        while spin.elapsed().as_millis() < 30 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let c = super::thread_seconds();
        assert!(b - a < 0.02, "sleeping used {} s of CPU", b - a);
        assert!(c - b > 0.01, "30 ms of work used {} s of CPU", c - b);
    }
}
