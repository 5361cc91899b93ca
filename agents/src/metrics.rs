//! What a `train` call reports: one list of metric names ([`with_metric_names!`]) from which
//! the [`Metrics`] struct, its column names, its values in column order and its running mean
//! are all generated, so that adding a metric is one word in one place. The harness builds
//! its `train.csv` row from the same list.

/// Calls the macro `$then` with every metric name, in `train.csv`'s column order:
/// `$then! { loss_model, loss_recon, ... }`. The one list of the metrics; each consumer
/// (the struct below, the harness's `train.csv` row) is generated from it. Columns are only
/// ever appended, so a new metric goes at the end.
#[macro_export]
macro_rules! with_metric_names {
    ($then:ident) => {
        $then! {
            loss_model,
            loss_recon,
            loss_reward,
            loss_kl,
            loss_actor,
            loss_critic1,
            loss_critic2,
            value_mean,
            entropy,
        }
    };
}

macro_rules! define_metrics {
    ($($name:ident),* $(,)?) => {
        /// How many metrics there are (`train.csv` columns after `update,env_step`).
        pub const COUNT: usize = [$(stringify!($name)),*].len();

        /// Losses and statistics of a `train` call, averaged over its updates. Names match
        /// the columns of `train.csv`; an algorithm leaves out what it does not have (`None`).
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct Metrics {
            pub updates: usize,
            $(pub $name: Option<f64>,)*
        }

        impl Metrics {
            /// The `train.csv` columns, in order.
            pub const COLUMNS: [&'static str; COUNT] = [$(stringify!($name)),*];

            /// The metrics of `updates` updates from their values in [`Metrics::COLUMNS`]
            /// order (the inverse of [`Metrics::values`]).
            pub fn from_values(updates: usize, values: [Option<f64>; COUNT]) -> Metrics {
                let [$($name),*] = values;
                Metrics { updates, $($name),* }
            }

            /// The values in [`Metrics::COLUMNS`] order.
            pub fn values(&self) -> [Option<f64>; COUNT] {
                [$(self.$name),*]
            }

            /// Running mean: folds one update's metrics into `self` (which holds
            /// `self.updates`).
            pub fn accumulate(&mut self, one: &Metrics) {
                let n = self.updates as f64;
                let mix = |acc: &mut Option<f64>, x: Option<f64>| {
                    if let Some(x) = x {
                        *acc = Some(acc.map_or(x, |a| (a * n + x) / (n + 1.0)));
                    }
                };
                $(mix(&mut self.$name, one.$name);)*
                self.updates += 1;
            }
        }
    };
}

with_metric_names!(define_metrics);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_values_and_running_mean_follow_one_list() {
        assert_eq!(COUNT, 9);
        assert_eq!(Metrics::COLUMNS[0], "loss_model");
        assert_eq!(Metrics::COLUMNS[8], "entropy");
        let one = |x: f64| Metrics {
            updates: 1,
            loss_model: Some(x),
            entropy: Some(10.0 * x),
            ..Default::default()
        };
        let mut m = Metrics::default();
        for x in [1.0, 2.0, 6.0] {
            m.accumulate(&one(x));
        }
        assert_eq!(m.updates, 3);
        let v = m.values();
        assert_eq!(v[0], Some(3.0));
        assert_eq!(v[8], Some(30.0));
        // A metric no update produced stays absent, never 0.
        assert_eq!(v[1], None);
    }
}
