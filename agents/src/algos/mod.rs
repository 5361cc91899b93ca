//! The registry: every algorithm, once. Each line names an algorithm's variant, its name (in
//! `--algo`, file names and the config's `algo` key) and its sections type, which implements
//! [`Algorithm`] in the module of the same name (`algos/<module>.rs`). From this list come
//! [`Algo`] and [`Algo::ALL`], the names, the arms of [`AlgoConfig`] and the factory's
//! dispatch ([`AlgoConfig::sections`]); nothing else in the crate lists the algorithms.

use crate::algorithm::{name_enum, Algorithm};
use serde::{Deserialize, Serialize};

macro_rules! registry {
    ($($(#[$attr:meta])* $variant:ident: $name:literal => $module:ident::$sections:ident,)+) => {
        $($(#[$attr])* pub mod $module;)+

        /// An algorithm, by the name the command line and the files give it.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
        pub enum Algo {
            $($(#[$attr])* #[serde(rename = $name)] $variant,)+
        }

        /// How many algorithms the registry holds.
        const COUNT: usize = {
            let n = 0;
            $($(#[$attr])* let n = n + 1;)+
            n
        };

        impl Algo {
            /// Every algorithm, in the registry's order.
            pub const ALL: [Algo; COUNT] = [$($(#[$attr])* Algo::$variant,)+];
        }

        name_enum!(Algo, $($(#[$attr])* $variant => $name),+);

        /// One algorithm's own sections, tagged by `algo`. In `run.toml` and a checkpoint's
        /// `config.toml` the tag and the sections sit at the top level beside the shared
        /// settings (`algo = "lvm"`, `[model]`, `[lvm]`), as they always have; each sections
        /// type refuses a section that does not belong to its algorithm.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "algo")]
        pub enum AlgoConfig {
            $($(#[$attr])* #[serde(rename = $name)] $variant($module::$sections),)+
        }

        impl AlgoConfig {
            pub fn algo(&self) -> Algo {
                match self {
                    $($(#[$attr])* AlgoConfig::$variant(_) => Algo::$variant,)+
                }
            }

            /// The paper-size sections of `algo`.
            pub fn paper(algo: Algo) -> AlgoConfig {
                match algo {
                    $($(#[$attr])* Algo::$variant => {
                        AlgoConfig::$variant(<$module::$sections as Algorithm>::paper())
                    })+
                }
            }

            /// The algorithm behind the sections: presets, validation, building its agent.
            pub fn sections(&self) -> &dyn Algorithm {
                match self {
                    $($(#[$attr])* AlgoConfig::$variant(s) => s,)+
                }
            }

            pub fn sections_mut(&mut self) -> &mut dyn Algorithm {
                match self {
                    $($(#[$attr])* AlgoConfig::$variant(s) => s,)+
                }
            }
        }
    };
}

registry! {
    Lvm: "lvm" => lvm::Lvm,
    Dreamer: "dreamer" => dreamer::Dreamer,
    Slac: "slac" => slac::Slac,
    DreamerV3: "dreamerv3" => dreamerv3::DreamerV3,
    #[cfg(test)]
    Toy: "toy" => toy::Toy,
}

impl AlgoConfig {
    /// The RSSM and imagination settings of a world-model algorithm (LVM, Dreamer).
    pub fn world_model(
        &self,
    ) -> Option<(
        &crate::rssm::RssmConfig,
        &crate::imagination::ImaginationConfig,
    )> {
        self.sections().world_model()
    }
}
