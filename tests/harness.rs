//! End-to-end tests of `bench run`, `bench eval` and `bench report` (issue 4, section 8), on
//! the smoke preset with a short-episode copy of the ring scenario so that runs take seconds.

mod common;
use common::{assert_same_csvs, bench, read, run_ok, short_ring, smoke_run};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn three_algorithms_two_seeds_write_every_file_and_column_then_eval_and_report() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("e2e");
    run_ok(&mut smoke_run(
        &agents::Algo::ALL.map(|a| a.to_string()).join(","),
        2,
        200,
        &scenario,
        &out,
        &["--jobs", "2"],
    ));

    let run_toml: toml::Table = toml::from_str(&read(&out.join("run.toml"))).unwrap();
    let prov = run_toml["provenance"].as_table().unwrap();
    for key in ["git_revision", "tch_version", "libtorch_version", "command"] {
        assert!(prov.contains_key(key), "run.toml provenance lacks {key}");
    }
    let plan = run_toml["plan"].as_table().unwrap();
    assert_eq!(plan["threads_per_job"].as_integer(), Some(1));
    assert_eq!(
        plan["jobs"].as_array().unwrap().len(),
        2 * agents::Algo::ALL.len()
    );
    let sc = plan["scenarios"]["ring-short"].as_table().unwrap();
    assert!(sc["text"].as_str().unwrap().contains("max_steps = 60"));
    for algo in &agents::Algo::ALL.map(|a| a.to_string()) {
        assert!(
            plan["agents"][algo]["train"].is_table(),
            "run.toml lacks {algo}'s config"
        );
    }

    for algo in &agents::Algo::ALL.map(|a| a.to_string()) {
        for seed in 0..2 {
            let dir = out.join(format!("{algo}/seed-{seed}"));
            let curve = read(&dir.join("curve.csv"));
            assert_eq!(
                curve.lines().next().unwrap(),
                "env_step,wall_time_s,episode,return,length,mean_abs_lateral_error_m,terminated"
            );
            let curve_rows = rows(&curve);
            assert!(!curve_rows.is_empty(), "{algo}/{seed}: no finished episode");
            for (i, r) in curve_rows.iter().enumerate() {
                assert_eq!(r[2], i.to_string(), "episodes are numbered in order");
                assert!(r[3].parse::<f64>().unwrap().is_finite());
                let len: u64 = r[4].parse().unwrap();
                assert!((1..=60).contains(&len), "episode length {len}");
                assert!(r[6] == "0" || r[6] == "1");
            }
            let eval = read(&dir.join("eval.csv"));
            assert_eq!(
                eval.lines().next().unwrap(),
                "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m,\
                 completed,speed_mean_mps,stalled"
            );
            let eval_rows = rows(&eval);
            // One evaluation after 100 steps, one at the end (200).
            assert_eq!(eval_rows.len(), 2, "{algo}/{seed}: {eval}");
            assert_eq!(eval_rows[1][0], "200");
            assert_eq!(eval_rows[1][1], "2", "smoke evaluates 2 episodes");
            // The counts' meaning is checked against single episodes below (`bench eval`).
            for k in [6, 8] {
                eval_rows[1][k].parse::<u32>().unwrap();
            }
            let train = read(&dir.join("train.csv"));
            assert_eq!(
                train.lines().next().unwrap(),
                "update,env_step,loss_model,loss_recon,loss_reward,loss_kl,loss_actor,\
                 loss_critic1,loss_critic2,value_mean,entropy"
            );
            let train_rows = rows(&train);
            assert!(train_rows.len() >= 2, "{algo}/{seed}: {train}");
            let last = train_rows.last().unwrap();
            assert!(last[2].parse::<f64>().unwrap().is_finite(), "loss_model");
            // Columns an algorithm lacks stay empty: Dreamer has one critic, SLAC no value.
            match algo.as_str() {
                "dreamer" | "dreamerv3" => assert_eq!(last[8], "", "{algo} has no second critic"),
                "slac" => assert_eq!(last[9], "", "slac reports no value_mean"),
                _ => assert!(last[8].parse::<f64>().is_ok(), "lvm has two critics"),
            }
            // Issue 17: building the scenario counts in the job's time split.
            let harness: serde_json::Value =
                serde_json::from_str(&read(&dir.join("checkpoint/harness.json"))).unwrap();
            let time = &harness["time"];
            let build = time["build_s"].as_f64().expect("time.build_s");
            assert!(build > 0.0, "{time}");
            assert!(time["total_s"].as_f64().unwrap() >= build, "{time}");
            assert!(dir.join("checkpoint/agent/config.toml").is_file());
            let recon = image::open(dir.join("recon.png")).unwrap().to_rgb8();
            // A 150-pixel label margin, then 10 frames 6 pixels apart; a 34-pixel header of
            // frame indices, then the rows (issue 17: labelled rows).
            assert_eq!(recon.width(), 150 + 10 * 70 - 6);
            assert_eq!(
                recon.height(),
                34 + 3 * 70 - 6,
                "real, reconstruction, open loop"
            );
        }
    }

    let eval = run_ok(bench().args(["eval", "--episodes", "2", "--run"]).arg(&out));
    let table = String::from_utf8_lossy(&eval.stdout);
    assert!(table.contains("slac/seed-1"), "{table}");
    for algo in &agents::Algo::ALL.map(|a| a.to_string()) {
        check_reeval_against_its_episodes(&out.join(format!("{algo}/seed-0")));
    }

    run_ok(bench().arg("report").arg(&out));
    let summary = read(&out.join("summary.csv"));
    for algo in [
        "lvm",
        "dreamer",
        "slac",
        "lane-follow-controller",
        "random-policy",
    ] {
        assert!(
            summary.contains(&format!("ring-short,{algo},final_return")),
            "{summary}"
        );
    }
    let md = read(&out.join("summary.md"));
    assert!(md.contains("**Evaluation protocol.**"), "{md}");
    check_table_ii(&md, &summary);
    let svg = read(&out.join("curves.svg"));
    assert!(
        svg.contains("evaluation return") && svg.contains("lvm"),
        "svg lacks its text"
    );
    let png = image::open(out.join("curves.png")).unwrap().to_rgb8();
    // The caption band must hold dark (text) pixels: the embedded font rendered.
    let dark = (0..png.width())
        .flat_map(|x| (0..30).map(move |y| (x, y)))
        .filter(|&(x, y)| png.get_pixel(x, y).0.iter().all(|&c| c < 100))
        .count();
    assert!(
        dark > 50,
        "no caption text in curves.png ({dark} dark pixels)"
    );
}

/// `reeval.csv`'s one row is the aggregate of `reeval-episodes.csv`'s rows, computed here by
/// hand: episodes, returns and lateral errors (mean, population std), episodes that reached
/// the time limit (`completed`), stalls, mean speed.
fn check_reeval_against_its_episodes(job: &Path) {
    let reeval = read(&job.join("reeval.csv"));
    let r = &rows(&reeval)[0];
    assert_eq!(rows(&reeval).len(), 1, "{reeval}");
    assert_eq!(r[0], "200");
    let episodes = read(&job.join("reeval-episodes.csv"));
    let ep = rows(&episodes);
    assert_eq!(r[1], ep.len().to_string(), "{episodes}");
    assert_eq!(ep.len(), 2, "{episodes}");
    let col = |k: usize| -> Vec<f64> { ep.iter().map(|e| e[k].parse().unwrap()).collect() };
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let std = |x: &[f64]| {
        let m = mean(x);
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    };
    let close = |field: &str, want: f64| {
        let got: f64 = field.parse().unwrap();
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{}: {got} against {want} by hand\n{reeval}\n{episodes}",
            job.display()
        );
    };
    close(&r[2], mean(&col(2)));
    close(&r[3], std(&col(2)));
    close(&r[4], mean(&col(3)));
    close(&r[5], std(&col(3)));
    close(&r[7], mean(&col(4)));
    let ended = |how: &str| ep.iter().filter(|e| e[6] == how).count().to_string();
    assert_eq!(r[6], ended("time_limit"), "completed\n{reeval}\n{episodes}");
    assert_eq!(r[8], ended("stall"), "stalled\n{reeval}\n{episodes}");
    for e in &ep {
        assert!(
            ["time_limit", "stall", "road_edge_or_collision"].contains(&e[6].as_str()),
            "{episodes}"
        );
        // The short ring's time limit is 60 steps: an episode it ended lasted them all.
        if e[6] == "time_limit" {
            assert_eq!(e[1], "60", "{episodes}");
        }
        let hour: f64 = e[5].parse().unwrap();
        assert!((0.0..24.0).contains(&hour), "start hour {hour}");
    }
}

/// The Table II block of `summary.md`: the paper's row verbatim, and ours holding the IQM of
/// each algorithm's final lateral error from `summary.csv`, to 3 decimals.
fn check_table_ii(md: &str, summary: &str) {
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let iqm = header.iter().position(|h| *h == "iqm").unwrap();
    let cell = |algo: &str| {
        let row = summary
            .lines()
            .find(|l| l.starts_with(&format!("ring-short,{algo},final_lateral_error_m,")))
            .unwrap_or_else(|| panic!("{algo} in {summary}"));
        let x: f64 = row.split(',').nth(iqm).unwrap().parse().unwrap();
        format!("{x:.3}")
    };
    let lines: Vec<&str> = md.lines().collect();
    let at = lines
        .iter()
        .position(|l| *l == "| | LVM | Dreamer | SLAC |")
        .unwrap_or_else(|| panic!("no Table II header in {md}"));
    assert_eq!(lines[at + 1], "|---|---|---|---|");
    assert_eq!(
        lines[at + 2],
        "| Error [m], paper (Webots ring) | 0.196 | 0.316 | 0.872 |"
    );
    assert_eq!(
        lines[at + 3],
        format!(
            "| Error [m], this run (`ring-short`) | {} | {} | {} |",
            cell("lvm"),
            cell("dreamer"),
            cell("slac")
        )
    );
}

#[test]
fn report_statistics_match_hand_computed_values() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("stats");
    run_ok(&mut smoke_run("lvm", 5, 1, &scenario, &out, &[]));
    // Replace each seed's evaluations by hand-made ones: final returns 4, 100, 1, 3, 2.
    let finals = [4.0, 100.0, 1.0, 3.0, 2.0];
    for (seed, r) in finals.iter().enumerate() {
        let text = format!(
            "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m\n\
             100,2,0,0,1,0\n{},2,{r},0,0.5,0\n",
            100 + 100 * seed
        );
        std::fs::write(out.join(format!("lvm/seed-{seed}/eval.csv")), text).unwrap();
    }
    run_ok(bench().arg("report").args(["--threshold", "2.5"]).arg(&out));
    let summary = read(&out.join("summary.csv"));
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let row: Vec<String> = summary
        .lines()
        .find(|l| l.starts_with("ring-short,lvm,final_return,"))
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let f = |name: &str| row[col(name)].parse::<f64>().unwrap();
    assert_eq!(f("seeds"), 5.0);
    assert_eq!(f("mean"), 22.0);
    // Sample std of 1, 2, 3, 4, 100.
    let std = ((21f64.powi(2) + 20f64.powi(2) + 19f64.powi(2) + 18f64.powi(2) + 78f64.powi(2))
        / 4.0)
        .sqrt();
    assert!((f("std") - std).abs() < 1e-9);
    // IQM: drop 1 and 100, mean of 2, 3, 4.
    assert_eq!(f("iqm"), 3.0);
    assert!(f("mean_ci_low") < 22.0 && 22.0 < f("mean_ci_high"));
    assert!(f("iqm_ci_low") <= 3.0 && 3.0 <= f("iqm_ci_high"));
    assert!(f("iqm_ci_low") >= 1.0 && f("iqm_ci_high") <= 100.0);
    // Threshold 2.5 is reached at the final point by seeds with 4, 100, 3 (env steps 100+100·seed):
    // seeds 0, 1, 3 -> steps 100, 200, 400; median 200.
    assert_eq!(f("seeds_reaching_threshold"), 3.0);
    assert_eq!(f("median_steps_to_threshold"), 200.0);
    let lat: Vec<String> = summary
        .lines()
        .find(|l| l.starts_with("ring-short,lvm,final_lateral_error_m,"))
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    assert_eq!(lat[col("iqm")], "0.5");
    // Each seed's final evaluation gets its own row; columns this old eval.csv lacks read "–".
    let md = read(&out.join("summary.md"));
    assert!(
        md.contains("| lvm | 1 | 200 | 100.0 | 0.500 | – | – | – |"),
        "{md}"
    );
}

/// Issue 17: a job without `eval.csv` and a NaN in another's are named in `summary.md`
/// and on stderr (file and column), instead of a silently shorter table and a bare "–".
#[test]
fn report_names_jobs_left_out_and_non_finite_values() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("left-out");
    run_ok(&mut smoke_run("lvm", 2, 1, &scenario, &out, &[]));
    std::fs::remove_file(out.join("lvm/seed-1/eval.csv")).unwrap();
    let eval = out.join("lvm/seed-0/eval.csv");
    let text = read(&eval);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<&str> = lines[1].split(',').collect();
    fields[2] = "NaN";
    lines[1] = fields.join(",");
    std::fs::write(&eval, format!("{}\n", lines.join("\n"))).unwrap();

    let report = run_ok(bench().arg("report").arg(&out));
    let stderr = String::from_utf8_lossy(&report.stderr);
    assert!(
        stderr.contains("lvm/seed-1") && stderr.contains("no eval.csv"),
        "{stderr}"
    );
    assert!(
        stderr.contains("seed-0/eval.csv: column `return_mean` is not a finite number"),
        "{stderr}"
    );
    let md = read(&out.join("summary.md"));
    assert!(md.contains("- `lvm/seed-1`: no eval.csv"), "{md}");
    assert!(
        md.contains(
            "seed-0/eval.csv: column `return_mean` is not a finite number (NaN or ±inf) on line 2"
        ),
        "{md}"
    );
    assert!(
        md.contains("| lvm | 0 | "),
        "seed 0 is still reported: {md}"
    );
}

#[test]
fn sigkilled_run_resumed_ends_with_the_same_csvs_as_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = tmp.path().join("whole");
    let killed = tmp.path().join("killed");
    run_ok(&mut smoke_run("lvm", 1, 400, &scenario, &whole, &[]));

    let mut child = smoke_run("lvm", 1, 400, &scenario, &killed, &[])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let marker = killed.join("lvm/seed-0/checkpoint/harness.json");
    let start = Instant::now();
    while !marker.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Kill only once a row exists past the checkpoint, so that resuming must cut it off.
    let curve = killed.join("lvm/seed-0/curve.csv");
    let checkpointed_bytes = |text: &str| -> Option<u64> {
        let v: serde_json::Value = serde_json::from_str(text).ok()?;
        v["csv"]["curve"].as_u64()
    };
    loop {
        let recorded = std::fs::read_to_string(&marker)
            .ok()
            .and_then(|t| checkpointed_bytes(&t));
        let on_disk = std::fs::metadata(&curve).map_or(0, |m| m.len());
        if recorded.is_some_and(|r| on_disk > r) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no row after the checkpoint"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // The worker notices its parent's death on its stdin and exits; give it a moment.
    std::thread::sleep(Duration::from_millis(500));
    let at_kill = read(&marker);
    assert!(
        at_kill.contains("\"finished\": false"),
        "killed too late: {at_kill}"
    );
    assert!(
        std::fs::metadata(&curve).unwrap().len() > checkpointed_bytes(&at_kill).unwrap(),
        "curve.csv should hold rows written after the checkpoint"
    );

    // Without --resume an existing directory is refused...
    let refused = smoke_run("lvm", 1, 400, &scenario, &killed, &[])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("already exists"));
    // ... with it, the job continues from its checkpoint.
    run_ok(&mut smoke_run(
        "lvm",
        1,
        400,
        &scenario,
        &killed,
        &["--resume"],
    ));
    assert_same_csvs(&whole, &killed, &["lvm/seed-0"]);
    // Resuming a finished run does nothing and keeps the files.
    run_ok(&mut smoke_run(
        "lvm",
        1,
        400,
        &scenario,
        &killed,
        &["--resume"],
    ));
    assert_same_csvs(&whole, &killed, &["lvm/seed-0"]);
}

#[test]
fn same_command_twice_and_jobs_1_versus_2_give_identical_csvs() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    run_ok(&mut smoke_run(
        "dreamer,slac",
        1,
        200,
        &scenario,
        &a,
        &["--jobs", "1"],
    ));
    run_ok(&mut smoke_run(
        "dreamer,slac",
        1,
        200,
        &scenario,
        &b,
        &["--jobs", "2"],
    ));
    run_ok(&mut smoke_run(
        "dreamer,slac",
        1,
        200,
        &scenario,
        &c,
        &["--jobs", "2"],
    ));
    let jobs = ["dreamer/seed-0", "slac/seed-0"];
    assert_same_csvs(&a, &b, &jobs);
    assert_same_csvs(&b, &c, &jobs);
}

#[test]
fn bad_flag_unknown_algorithm_bad_override_and_existing_directory_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let fails_with = |mut cmd: Command, needles: &[&str]| {
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success(), "{cmd:?} succeeded");
        for n in needles {
            assert!(err.contains(n), "{cmd:?}: stderr lacks `{n}`:\n{err}");
        }
    };
    let out = tmp.path().join("x");
    fails_with(
        smoke_run("lvm", 1, 10, &scenario, &out, &["--bogus"]),
        &["--bogus"],
    );
    fails_with(
        smoke_run("lvm,ppo", 1, 10, &scenario, &out, &[]),
        &["unknown algorithm", "ppo"],
    );
    fails_with(
        smoke_run("lvm", 1, 10, &scenario, &out, &["--set", "run.eval_evry=5"]),
        &["run.eval_evry"],
    );
    fails_with(
        smoke_run("lvm", 1, 10, &scenario, &out, &["--set", "model.detr=5"]),
        &["model.detr"],
    );
    assert!(!out.exists(), "a failed run must not leave its directory");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    fails_with(
        smoke_run("lvm", 1, 10, &scenario, &out, &[]),
        &["already exists", "--resume"],
    );
    assert_eq!(read(&out.join("keep.txt")), "mine", "never overwritten");
    // --dry-run lists the jobs and writes nothing.
    let dry = tmp.path().join("dry");
    let listed = run_ok(&mut smoke_run(
        "lvm,slac",
        2,
        10,
        &scenario,
        &dry,
        &["--dry-run"],
    ));
    let text = String::from_utf8_lossy(&listed.stdout);
    assert!(
        text.contains("4 jobs") && text.contains("slac/seed-1"),
        "{text}"
    );
    assert!(!dry.exists());
}

/// Issue 19: `run.obs = "state"` trains LVM on the state vector (MLP encoder and decoder, no
/// pixels), and SLAC, which needs images, is refused before any job starts.
#[test]
fn state_observations_train_lvm_without_pixels_and_slac_refuses_them() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("state");
    let state = ["--set", "run.obs=state"];
    run_ok(&mut smoke_run("lvm", 1, 300, &scenario, &out, &state));
    assert!(read(&out.join("run.toml")).contains("obs = \"state\""));
    let job = out.join("lvm/seed-0");
    let train = rows(&read(&job.join("train.csv")));
    // Column 3 is loss_recon: a state of 8 values, not 64×64×3 pixels, and it is learned.
    let recon: Vec<f64> = train.iter().map(|r| r[3].parse().unwrap()).collect();
    assert!(
        recon.len() >= 3 && recon.iter().all(|x| x.is_finite()),
        "{recon:?}"
    );
    assert!(recon[0] < 50.0, "recon loss {} is not a state's", recon[0]);
    assert!(
        recon.last().unwrap() < &recon[0],
        "the state reconstruction did not improve: {recon:?}"
    );
    let eval = rows(&read(&job.join("eval.csv")));
    assert!(!eval.is_empty() && eval.iter().all(|r| r[2].parse::<f64>().is_ok()));
    // An image run of the same job reconstructs 12,288 pixel values.
    let image = tmp.path().join("image");
    run_ok(&mut smoke_run("lvm", 1, 120, &scenario, &image, &[]));
    let image_recon: f64 = rows(&read(&image.join("lvm/seed-0/train.csv")))[0][3]
        .parse()
        .unwrap();
    assert!(
        image_recon > 10.0 * recon[0],
        "{image_recon} vs {}",
        recon[0]
    );

    let refused = smoke_run(
        "lvm,slac",
        1,
        10,
        &scenario,
        &tmp.path().join("slac"),
        &state,
    )
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        err.contains("run.obs=state") && err.contains("slac learns from camera images"),
        "{err}"
    );
    assert!(!tmp.path().join("slac").exists());
}
