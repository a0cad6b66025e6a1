//! Trains PPO on Pendulum-v1 and prints per-update timing and the evaluation return:
//! `cargo run --release -p inhand-learners --example pendulum_quick -- [mlp|gru] [env_steps] [key=value ...]`.

use candle_core::Device;
use inhand_core::env::VecEnv;
use inhand_learners::eval::evaluate;
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, Ppo};
use inhand_tasks::pendulum::PendulumVecEnv;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let network = args.first().cloned().unwrap_or_else(|| "mlp".into());
    let steps = args.get(1).cloned().unwrap_or_else(|| "100000".into());
    let mut overrides = vec![
        "seed=1".to_string(),
        "num_envs=16".into(),
        format!("total_env_steps={steps}"),
        format!("network.kind={network}"),
        "network.hidden=[64, 64]".into(),
        "network.gru_hidden=32".into(),
        "network.post_gru=[32]".into(),
        "update.rollout_steps=128".into(),
        "update.epochs=10".into(),
        "update.minibatches=8".into(),
        "ppo.clip=0.2".into(),
        "ppo.gamma=0.95".into(),
        "ppo.actor_lr=1e-3".into(),
        "ppo.critic_lr=1e-3".into(),
        "ppo.value_coef=0.5".into(),
        "ppo.reward_scale=0.1".into(),
        "network.init_log_std=-0.5".into(),
        "update.max_grad_norm=0.5".into(),
    ];
    overrides.extend(args.iter().skip(2).cloned());
    let cfg = Config::default().with_overrides(&overrides)?;
    let mut env = PendulumVecEnv::new(cfg.num_envs, cfg.seed)?;
    let mut ppo = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu)?;
    let summary = run(&mut ppo, &mut env, &RunOutput::default())?;
    for r in summary
        .rows
        .iter()
        .step_by((summary.rows.len() / 10).max(1))
    {
        println!(
            "update {:4} steps {:7} return {:8.1} sps {:6.0} {:?}",
            r.update, r.env_steps, r.mean_return, r.env_steps_per_s, r.extra
        );
    }
    let mut eval_env = PendulumVecEnv::new(16, 1000)?;
    let report = evaluate(&ppo.agent, &mut eval_env, 1000, 32)?;
    println!(
        "{network}: {:.1} s, eval return {:.1} ± {:.1}",
        summary.wall_s, report.return_mean, report.return_std
    );
    Ok(())
}
