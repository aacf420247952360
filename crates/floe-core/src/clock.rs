//! The stages' wall clock (the `timing` feature): the only module of the
//! engine that calls `std::time`, and only in a step that is timed
//! (`Simulation::set_timing`). Some targets (wasm32) have no clock; a
//! build without the feature has none to call.

/// Laps of a timed step, or `None` when the step is not timed: then it
/// makes no `std::time` call.
pub(crate) struct Clock(Option<std::time::Instant>);

impl Clock {
    pub(crate) fn start(timed: bool) -> Self {
        Self(timed.then(std::time::Instant::now))
    }

    /// Seconds since the last lap (0 untimed), starting the next.
    pub(crate) fn lap(&mut self) -> f64 {
        let Some(clock) = &mut self.0 else {
            return 0.0;
        };
        let now = std::time::Instant::now();
        let t = (now - *clock).as_secs_f64();
        *clock = now;
        t
    }
}
