//! A plan and a job index → the job's context: its record, folder, agent config and scenario,
//! and from them its env and agent, set up one way for every process that trains or
//! evaluates a job (a `bench run` worker, `bench run-job`, `bench eval`).

use crate::run::actions::ActionMap;
use crate::run::plan::{Job, Plan};
use agents::config::AgentConfig;
use anyhow::{Context, Result};
use sim::env::Env;
use sim::DrivingEnv;
use std::path::{Path, PathBuf};

pub struct JobContext<'a> {
    pub plan: &'a Plan,
    pub job: Job,
    /// The job's folder in the run directory.
    pub dir: PathBuf,
    /// The agent config of the job's label, with the job's seed.
    pub cfg: AgentConfig,
    /// The job's scenario, from the text run.toml keeps.
    pub scenario: sim::Scenario,
}

impl<'a> JobContext<'a> {
    /// Job `index` of `plan`, whose run directory is `run_dir`.
    pub fn new(run_dir: &Path, plan: &'a Plan, index: usize) -> Result<JobContext<'a>> {
        let job = plan.job(index)?.clone();
        let dir = run_dir.join(&job.dir);
        let cfg = plan.agent_config(&job)?;
        let scenario = plan.scenario(&job)?;
        Ok(JobContext {
            plan,
            job,
            dir,
            cfg,
            scenario,
        })
    }

    /// The job's env (with its own camera) and the map from the agent's normalised actions to
    /// the env's.
    pub fn env(&self) -> Result<(DrivingEnv, ActionMap)> {
        let env = DrivingEnv::new(&self.scenario).context("creating the env")?;
        let map = ActionMap::new(&env.spec());
        Ok((env, map))
    }

    /// A new agent of the job's config, observing what the plan's harness gives it.
    pub fn agent(&self) -> agents::Result<Box<dyn agents::Agent>> {
        agents::build(
            &self.cfg,
            &crate::run::plan::obs_spec(self.plan.harness.obs),
            &agents::ActionSpec::default(),
        )
    }
}
