//! `bench scenarios list|show|validate`.

use anyhow::Result;
use sim::scenario;
use std::path::PathBuf;

#[derive(clap::Subcommand, Debug)]
pub enum ScenariosCmd {
    /// The registered scenarios, one line each.
    List,
    /// Print a scenario file as loaded (name, id or path).
    Show { name: String },
    /// Parse and validate scenario files; exits non-zero on the first invalid one.
    Validate {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

pub fn run(cmd: ScenariosCmd) -> Result<()> {
    match cmd {
        ScenariosCmd::List => {
            for name in scenario::registered_names() {
                match scenario::load(&name) {
                    Ok(l) => println!(
                        "{name:<16} {:<19} {}",
                        l.scenario.id, l.scenario.description
                    ),
                    Err(e) => println!("{name:<16} {:<19} {e}", "INVALID"),
                }
            }
        }
        ScenariosCmd::Show { name } => {
            let l = scenario::load(&name)?;
            println!("# source: {}\n# sha256: {}", l.source, l.digest());
            print!("{}", l.text);
        }
        ScenariosCmd::Validate { files } => {
            let mut bad = 0;
            for f in &files {
                match scenario::load_file(f) {
                    Ok(l) => println!("ok       {} ({})", f.display(), l.scenario.id),
                    Err(e) => {
                        bad += 1;
                        eprintln!("invalid  {e}");
                    }
                }
            }
            anyhow::ensure!(
                bad == 0,
                "{bad} of {} scenario file(s) invalid",
                files.len()
            );
        }
    }
    Ok(())
}
