//! Agents: replay, RSSM world model, imagination learner (Dreamer, LVM), SLAC.
