//! The epoch clock of the receding-horizon cycle (Sect. 3.2): epochs t_k = k·Δt start every
//! region period from t = 0, the same instants for every agent; within an epoch, control step
//! s = (t − t_k)/h counts to the commit instant t_k + Δt1 (s = `commit_steps`). One place for
//! every question about "when" — no agent code compares times with its own tolerance.

/// Where the agent is in the cycle's time (no state beyond the epoch last started).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochClock {
    /// Epoch length Δt (the region period), s; `None` without regions (no epochs).
    period: Option<f64>,
    /// The cycle's (control period h in s, commit steps); `None` without the cycle.
    cycle: Option<(f64, u32)>,
    /// The latest epoch started.
    last: Option<u64>,
}

impl EpochClock {
    /// A clock with epochs every `period` s (regions) and, with the cycle, control steps of
    /// `control_period` s and the commit `commit_steps` steps into each epoch.
    pub fn new(period: Option<f64>, cycle: Option<(f64, u32)>) -> Self {
        Self { period, cycle, last: None }
    }

    /// The epoch that starts at time `t` (s), if one does and it has not started yet.
    pub fn epoch_at(&self, t: f64) -> Option<u64> {
        let period = self.period?;
        let k = (t / period).round();
        let e = k as u64;
        // Epoch instants are k·Δt in floating point: a relative tolerance of 1e-9 accepts the
        // rounding of t accumulated over a run, and nothing a control step away.
        ((t - k * period).abs() <= 1e-9 * period.max(1.0) && self.last.is_none_or(|l| e > l)).then_some(e)
    }

    /// The epoch running at time `t` (s) by the clock alone (started or not), if there are epochs.
    pub fn epoch_of(&self, t: f64) -> Option<u64> {
        let period = self.period?;
        Some(((t / period) * (1.0 + 1e-12) + 1e-12).floor().max(0.0) as u64)
    }

    /// Marks `epoch` as started (its regions are grown or failed).
    pub fn start(&mut self, epoch: u64) {
        self.last = Some(epoch);
    }

    /// The latest epoch started (0 before the first: events name some epoch).
    pub fn current_or_zero(&self) -> u64 {
        self.last.unwrap_or(0)
    }

    /// The running epoch and the control step within it at `t` (s), with the cycle.
    pub fn epoch_step(&self, t: f64) -> Option<(u64, u32)> {
        let period = self.period?;
        let (h, _) = self.cycle?;
        let e = self.last?;
        let s = ((t - e as f64 * period) / h).round();
        (s >= 0.0).then_some((e, s as u32))
    }

    /// Control steps from the epoch start to the commit instant.
    pub fn commit_steps(&self) -> u32 {
        self.cycle.map_or(0, |(_, n)| n)
    }

    /// Whether the step at `t` (s) needs the sensor's view: an epoch starts (regions are grown)
    /// or, with the cycle, it is the commit instant (a switch that starts there plans in a region
    /// grown around the agent itself at once).
    pub fn needs_view(&self, t: f64) -> bool {
        self.epoch_at(t).is_some() || self.cycle.is_some_and(|(_, n)| self.epoch_step(t).is_some_and(|(_, s)| s == n))
    }

    /// The commit instant of `epoch`, s (t_k + Δt1), with the cycle.
    pub fn commit_time(&self, epoch: u64) -> Option<f64> {
        let (h, n) = self.cycle?;
        Some(epoch as f64 * self.period? + f64::from(n) * h)
    }

    /// The epoch length Δt, s (0 without epochs).
    pub fn period(&self) -> f64 {
        self.period.unwrap_or(0.0)
    }

    /// The control period h, s (0 without the cycle).
    pub fn control_period(&self) -> f64 {
        self.cycle.map_or(0.0, |(h, _)| h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epochs_start_once_at_multiples_of_the_period() {
        let mut c = EpochClock::new(Some(0.25), Some((0.005, 10)));
        assert_eq!(c.epoch_at(0.0), Some(0));
        c.start(0);
        assert_eq!(c.epoch_at(0.0), None, "an epoch starts once");
        assert_eq!(c.epoch_at(0.125), None);
        // 50 steps of 5 ms accumulate rounding; the epoch still starts.
        let t = (0..50).fold(0.0, |t, _| t + 0.005);
        assert_eq!(c.epoch_at(t), Some(1));
    }

    #[test]
    fn steps_count_to_the_commit_and_the_commit_needs_a_view() {
        let mut c = EpochClock::new(Some(0.25), Some((0.005, 10)));
        assert_eq!(c.epoch_step(0.0), None, "no epoch started yet");
        c.start(4);
        assert_eq!(c.epoch_step(1.0), Some((4, 0)));
        assert_eq!(c.epoch_step(1.05), Some((4, 10)));
        assert!(c.needs_view(1.05), "the commit instant");
        assert!(!c.needs_view(1.045));
        assert!(c.needs_view(1.25), "the next epoch");
        assert_eq!(c.epoch_step(0.9), None, "before the epoch");
    }

    #[test]
    fn without_regions_there_are_no_epochs() {
        let c = EpochClock::new(None, None);
        assert_eq!(c.epoch_at(0.0), None);
        assert!(!c.needs_view(0.0));
        let free = EpochClock::new(Some(0.25), None);
        assert_eq!(free.epoch_step(0.0), None, "epochs but no cycle: no steps");
        assert_eq!(free.control_period(), 0.0);
    }
}
