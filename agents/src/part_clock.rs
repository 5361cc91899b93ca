//! Where an update's time goes, part by part, for `bench perf train`: the update code marks the
//! end of each part with [`lap`], and the time since the previous mark is that part's. The
//! clock is per thread and off unless [`Recording::start`] turned it on, so in training a lap
//! is one thread-local read: no timestamp, no tensor touched, no result's bits changed. It
//! lives apart from the update code's signatures because the marks sit deep inside it
//! (losses, optimiser steps), where passing a timer down would change every caller.

use std::cell::RefCell;
use std::time::Instant;
use tch::Device;

/// Seconds spent in one part of one group (an update: `world model`, `SAC`, ...).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Part {
    pub group: &'static str,
    pub name: &'static str,
    pub seconds: f64,
}

struct Clock {
    device: Device,
    group: &'static str,
    mark: Instant,
    parts: Vec<Part>,
}

impl Clock {
    /// Waits for the device's queued work, so that a part is charged for its own kernels.
    fn now(&self) -> Instant {
        if let Device::Cuda(i) = self.device {
            tch::Cuda::synchronize(i as i64);
        }
        Instant::now()
    }
}

thread_local! {
    static CLOCK: RefCell<Option<Clock>> = const { RefCell::new(None) };
}

/// Ends the current part: the time since the last mark goes to `name` in the current group.
/// Repeated names add up. A no-op while no recording runs.
pub fn lap(name: &'static str) {
    CLOCK.with(|c| {
        if let Some(clock) = c.borrow_mut().as_mut() {
            let now = clock.now();
            let seconds = now.duration_since(clock.mark).as_secs_f64();
            clock.mark = now;
            let group = clock.group;
            match clock
                .parts
                .iter_mut()
                .find(|p| p.group == group && p.name == name)
            {
                Some(p) => p.seconds += seconds,
                None => clock.parts.push(Part {
                    group,
                    name,
                    seconds,
                }),
            }
        }
    });
}

/// Names the group the following laps belong to (an update with several optimiser phases,
/// SLAC's model then SAC, marks each). A no-op while no recording runs.
pub fn group(name: &'static str) {
    CLOCK.with(|c| {
        if let Some(clock) = c.borrow_mut().as_mut() {
            clock.group = name;
        }
    });
}

/// The clock of this thread while it lives; dropping it turns the clock off.
pub struct Recording(());

impl Recording {
    /// Turns the clock on for laps in `group`; work on `device` is waited for at each lap.
    pub fn start(device: Device, group: &'static str) -> Recording {
        CLOCK.with(|c| {
            *c.borrow_mut() = Some(Clock {
                device,
                group,
                mark: Instant::now(),
                parts: Vec::new(),
            })
        });
        Recording(())
    }

    /// Sets the mark to now and the group to `group`: what ran since is no part's.
    pub fn restart(&self, group: &'static str) {
        CLOCK.with(|c| {
            if let Some(clock) = c.borrow_mut().as_mut() {
                clock.mark = clock.now();
                clock.group = group;
            }
        });
    }

    /// The parts so far, in the order they were first marked.
    pub fn parts(&self) -> Vec<Part> {
        CLOCK.with(|c| {
            c.borrow()
                .as_ref()
                .map_or_else(Vec::new, |k| k.parts.clone())
        })
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        CLOCK.with(|c| *c.borrow_mut() = None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn busy(ms: u64) {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }

    #[test]
    fn laps_split_the_time_between_marks_and_are_nothing_when_off() {
        lap("ignored");
        let rec = Recording::start(Device::Cpu, "g");
        busy(20);
        lap("a");
        busy(5);
        lap("b");
        busy(20);
        lap("a");
        group("h");
        lap("a");
        let parts = rec.parts();
        let names: Vec<_> = parts.iter().map(|p| (p.group, p.name)).collect();
        assert_eq!(names, [("g", "a"), ("g", "b"), ("h", "a")]);
        assert!(parts[0].seconds >= 0.040, "{parts:?}");
        assert!(parts[1].seconds >= 0.005, "{parts:?}");
        drop(rec);
        lap("after");
        let rec = Recording::start(Device::Cpu, "g");
        assert!(rec.parts().is_empty(), "a lap while off was recorded");
    }
}
