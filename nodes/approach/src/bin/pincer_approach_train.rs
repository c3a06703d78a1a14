//! pincer_approach_train: trains the approach policies (tabular Q-learning, LSPI) on the pinhole transition
//! model, saves them, draws their value functions and policies, and evaluates them on the model (optionally
//! a perturbed one: another camera height or step size than they were trained for).
use anyhow::{bail, Result};
use approach::mdp::{rollout, Mdp};
use approach::policy::{Learned, Policy, FORMAT};
use approach::{lspi, plot, qlearning, ACTIONS};
use clap::Parser;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "Trains the approach policies (Q-learning 100x36, LSPI 201x201) on the pinhole model; writes policies, PNGs and an evaluation")]
struct Cli {
    /// q, lspi or both
    #[arg(long, default_value = "both")]
    learner: String,
    /// directory for q.json / lspi.json
    #[arg(long, default_value = "config/policies")]
    out: PathBuf,
    /// directory for the value-function and policy PNGs
    #[arg(long, default_value = "out/approach")]
    png_dir: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Q-learning episodes
    #[arg(long, default_value_t = 20000)]
    iterations: usize,
    /// camera height above the object the model assumes, m
    #[arg(long, default_value_t = 0.35)]
    depth: f64,
    /// step of the hand, m
    #[arg(long, default_value_t = 0.01)]
    step: f64,
    /// goal tolerance, px (at least step_px / sqrt(2), or some starts cannot reach it with axis steps)
    #[arg(long, default_value_t = 10.0)]
    goal_px: f64,
    /// evaluation starts (random centroids in the image)
    #[arg(long, default_value_t = 1000)]
    eval_starts: usize,
    /// evaluate on a model with this camera height instead (perturbation experiment)
    #[arg(long)]
    eval_depth: Option<f64>,
    /// evaluate on a model with this step size instead
    #[arg(long)]
    eval_step: Option<f64>,
    /// evaluate on a model with this per-step noise, px
    #[arg(long, default_value_t = 0.0)]
    eval_noise: f64,
    /// only evaluate existing policy files (no training)
    #[arg(long)]
    eval_only: bool,
}

fn summary(name: &str, mdp: &Mdp, starts: &[(f64, f64)], mut act: impl FnMut((f64, f64)) -> approach::Action, seed: u64) -> serde_json::Value {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let eps: Vec<_> = starts.iter().map(|&s| rollout(mdp, s, &mut act, &mut rng)).collect();
    let ok: Vec<usize> = eps.iter().filter(|e| e.reached).map(|e| e.steps).collect();
    let mut sorted = ok.clone();
    sorted.sort();
    let q = |p: f64| sorted.get(((p * (sorted.len().max(1) - 1) as f64).round()) as usize).copied().unwrap_or(0);
    let rate = ok.len() as f64 / eps.len() as f64;
    println!("  {name:<8} success {:>6.2} % ({} of {}), steps median {} p95 {}", rate * 100.0, ok.len(), eps.len(), q(0.5), q(0.95));
    serde_json::json!({"policy": name, "success_rate": rate, "starts": eps.len(), "steps_median": q(0.5), "steps_p95": q(0.95)})
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if !["q", "lspi", "both"].contains(&cli.learner.as_str()) {
        bail!("--learner must be q, lspi or both");
    }
    if !(cli.depth > 0.0 && cli.step > 0.0 && cli.goal_px > 0.0) {
        bail!("--depth, --step and --goal-px must be positive");
    }
    let mut mdp = Mdp::pincer_default();
    mdp.model.depth_m = cli.depth;
    mdp.model.step_m = cli.step;
    mdp.goal_px = cli.goal_px;
    println!(
        "model: f = {} px, Z = {} m, step {} m = {:.2} px per step, goal {} px, {} steps max",
        mdp.model.fx,
        mdp.model.depth_m,
        mdp.model.step_m,
        mdp.model.step_px(),
        mdp.goal_px,
        mdp.max_steps
    );
    let mut policies = vec![];
    for kind in ["q", "lspi"] {
        if cli.learner != "both" && cli.learner != kind {
            continue;
        }
        let path = cli.out.join(format!("{kind}.json"));
        let p = if cli.eval_only {
            Policy::load(&path)?
        } else {
            let t0 = std::time::Instant::now();
            let learned = if kind == "q" {
                println!("training Q-learning: 100 x 36 bins, {} episodes, seed {}", cli.iterations, cli.seed);
                Learned::Q(qlearning::train(&mdp, qlearning::QParams { iterations: cli.iterations, seed: cli.seed, ..Default::default() }))
            } else {
                println!("training LSPI: 201 x 201 grid, afterstate basis [1, |x|, |y|, x^2, y^2, |x||y|], seed {}", cli.seed);
                let l = lspi::train(&mdp, lspi::LspiParams { seed: cli.seed, ..Default::default() });
                println!("  LSPI converged after {} policy iterations", l.iterations);
                Learned::Lspi(l)
            };
            let secs = t0.elapsed().as_secs_f64();
            println!("  trained in {secs:.3} s");
            let p = Policy { format: FORMAT.into(), mdp, learned, train_seconds: secs };
            p.save(&path)?;
            println!("  saved {}", path.display());
            plot::write_png(&cli.png_dir.join(format!("{kind}_value.png")), &plot::value_image(&p, 1.0)?)?;
            plot::write_png(&cli.png_dir.join(format!("{kind}_policy.png")), &plot::policy_image(&p, 20.0)?)?;
            println!("  pictures: {}/{kind}_value.png, {kind}_policy.png", cli.png_dir.display());
            p
        };
        policies.push((kind, p));
    }
    // evaluation on the (possibly perturbed) model
    let mut eval = mdp;
    if let Some(d) = cli.eval_depth {
        eval.model.depth_m = d;
    }
    if let Some(s) = cli.eval_step {
        eval.model.step_m = s;
    }
    eval.model.noise_px = cli.eval_noise;
    println!(
        "evaluation on the model with Z = {} m, step {} m ({:.2} px per step), noise {} px, {} random starts:",
        eval.model.depth_m,
        eval.model.step_m,
        eval.model.step_px(),
        eval.model.noise_px,
        cli.eval_starts
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cli.seed + 1000);
    let starts: Vec<_> = (0..cli.eval_starts).map(|_| eval.random_state(&mut rng)).collect();
    let mut results = vec![];
    for (name, p) in &policies {
        results.push(summary(name, &eval, &starts, |s| p.act(s), cli.seed));
    }
    let mut r2 = rand_chacha::ChaCha8Rng::seed_from_u64(cli.seed + 2000);
    results.push(summary("random", &eval, &starts, move |_| ACTIONS[r2.gen_range(0..4)], cli.seed));
    std::fs::create_dir_all(&cli.png_dir)?;
    let report = cli.png_dir.join("evaluation.json");
    std::fs::write(&report, serde_json::to_string_pretty(&serde_json::json!({"model": eval, "results": results}))?)?;
    println!("evaluation: {}", report.display());
    Ok(())
}
