//! The figures of one finished episode, gathered decision by decision.

use super::repeat::Decision;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    pub episode_return: f64,
    /// Env steps.
    pub length: u64,
    pub abs_lateral_sum: f64,
    pub speed_sum: f64,
    pub terminated: bool,
    /// Terminated by the stall rule rather than by leaving the road or a collision.
    pub stalled: bool,
    /// Hour of day at the episode's first step.
    pub start_hour: f64,
}

impl EpisodeStats {
    pub fn add(&mut self, d: &Decision) {
        if self.length == 0 {
            self.start_hour = d.hour;
        }
        self.episode_return += d.reward;
        self.length += d.steps;
        self.abs_lateral_sum += d.abs_lateral_sum;
        self.speed_sum += d.speed_sum;
        self.terminated = d.terminated;
        self.stalled = d.stalled;
    }

    pub fn mean_abs_lateral_m(&self) -> f64 {
        self.abs_lateral_sum / self.length.max(1) as f64
    }

    /// Mean forward speed: a policy can keep its lane by standing still, and this tells.
    pub fn mean_speed_mps(&self) -> f64 {
        self.speed_sum / self.length.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_adds_its_decisions_and_keeps_the_first_hour() {
        let d = |reward, steps, hour, terminated| Decision {
            reward,
            steps,
            hour,
            terminated,
            abs_lateral_sum: 0.5 * steps as f64,
            speed_sum: 4.0 * steps as f64,
            ..Decision::default()
        };
        let mut s = EpisodeStats::default();
        s.add(&d(1.0, 2, 9.0, false));
        s.add(&d(0.5, 1, 9.1, true));
        assert_eq!((s.episode_return, s.length, s.start_hour), (1.5, 3, 9.0));
        assert!(s.terminated);
        assert_eq!((s.mean_abs_lateral_m(), s.mean_speed_mps()), (0.5, 4.0));
        assert_eq!(EpisodeStats::default().mean_speed_mps(), 0.0);
    }
}
