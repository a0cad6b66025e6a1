//! Proof that the learners learn: PPO (MLP and GRU) solves Gymnasium's Pendulum-v1 (average
//! return ≥ −200 with the mean action), DAgger distils the MLP teacher into a student that sees
//! the noisy observation space, and equal seeds give equal numbers.
//!
//! Settings are sized for CI on 2 cores (small networks, longer rollouts); the paper's
//! hyperparameters stay the defaults for the hand.

use candle_core::Device;
use inhand_core::env::VecEnv;
use inhand_learners::eval::evaluate;
use inhand_learners::runner::{run, RunOutput};
use inhand_learners::{Config, Dagger, NetworkKind, Ppo};
use inhand_tasks::pendulum::PendulumVecEnv;

const SOLVED_RETURN: f64 = -200.0;

fn pendulum_config(network: NetworkKind, total_env_steps: u64) -> Config {
    // Recurrent PPO trains on whole sequences: fewer, longer minibatches.
    let per_network: &[&str] = match network {
        NetworkKind::Mlp => &[
            "ppo.gamma=0.98",
            "update.rollout_steps=128",
            "update.minibatches=8",
            "update.epochs=10",
        ],
        NetworkKind::Gru => &[
            "ppo.gamma=0.95",
            "update.rollout_steps=64",
            "update.minibatches=2",
            "update.epochs=8",
        ],
    };
    let cfg = Config::default()
        .with_overrides(&[
            "seed=1",
            "num_envs=16",
            &format!("total_env_steps={total_env_steps}"),
            &format!(
                "network.kind=\"{}\"",
                if network == NetworkKind::Gru {
                    "gru"
                } else {
                    "mlp"
                }
            ),
            "network.hidden=[64, 64]",
            "network.gru_hidden=32",
            "network.post_gru=[32]",
            "ppo.clip=0.2",
            "ppo.anneal_lr=true",
            "ppo.actor_lr=1e-3",
            "ppo.critic_lr=1e-3",
            "ppo.value_coef=0.5",
            "ppo.reward_scale=0.1",
            "network.init_log_std=-0.5",
            "update.max_grad_norm=0.5",
        ])
        .expect("valid test config");
    cfg.with_overrides(per_network).expect("valid test config")
}

fn train(cfg: &Config) -> (Ppo, PendulumVecEnv) {
    let mut env = PendulumVecEnv::new(cfg.num_envs, cfg.seed).unwrap();
    let mut ppo = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
    run(&mut ppo, &mut env, &RunOutput::default()).unwrap();
    (ppo, env)
}

#[test]
fn ppo_mlp_solves_pendulum_and_dagger_distils_it() {
    let cfg = pendulum_config(NetworkKind::Mlp, 300_000);
    let (teacher, _) = train(&cfg);
    let mut eval_env = PendulumVecEnv::new(16, 1000).unwrap();
    let t_report = evaluate(&teacher.agent, &mut eval_env, 1000, 32).unwrap();
    println!(
        "MLP teacher: {:.1} ± {:.1}",
        t_report.return_mean, t_report.return_std
    );
    assert!(
        t_report.return_mean >= SOLVED_RETURN,
        "MLP teacher return {}",
        t_report.return_mean
    );

    let student_cfg = cfg
        .with_overrides(&[
            "student.space=\"noisy\"",
            "total_env_steps=40000",
            "student.lr=1e-3",
            "update.rollout_steps=64",
            "update.epochs=4",
            "ppo.anneal_lr=false",
        ])
        .unwrap();
    let mut env = PendulumVecEnv::new(cfg.num_envs, 7).unwrap();
    let mut dagger = Dagger::new(student_cfg, env.spec(), teacher.agent, &Device::Cpu).unwrap();
    run(&mut dagger, &mut env, &RunOutput::default()).unwrap();
    let s_report = evaluate(&dagger.student, &mut eval_env, 1000, 32).unwrap();
    let t_report = evaluate(&dagger.teacher, &mut eval_env, 1000, 32).unwrap();
    println!(
        "DAgger student (noisy obs): {:.1} ± {:.1}",
        s_report.return_mean, s_report.return_std
    );
    // Returns are costs (negative): "≥ 90 % of the teacher" means at most 1/0.9 of its cost.
    assert!(
        s_report.return_mean >= t_report.return_mean / 0.9,
        "student {} vs teacher {}",
        s_report.return_mean,
        t_report.return_mean
    );
}

#[test]
fn ppo_gru_solves_pendulum() {
    let cfg = pendulum_config(NetworkKind::Gru, 150_000);
    let (ppo, _) = train(&cfg);
    let mut eval_env = PendulumVecEnv::new(16, 1000).unwrap();
    let report = evaluate(&ppo.agent, &mut eval_env, 1000, 32).unwrap();
    println!("GRU: {:.1} ± {:.1}", report.return_mean, report.return_std);
    assert!(
        report.return_mean >= SOLVED_RETURN,
        "GRU return {}",
        report.return_mean
    );
}

/// The hand recipe's additions (observation and value normalization, KL-adaptive learning
/// rate, log-std floor) on a problem solved in seconds: they must learn, not just run.
#[test]
fn normalized_kl_adaptive_ppo_solves_pendulum() {
    let cfg = pendulum_config(NetworkKind::Mlp, 300_000)
        .with_overrides(&[
            "network.normalize_observations=true",
            "ppo.normalize_values=true",
            "ppo.kl_target=0.02",
            "ppo.min_log_std=-2.0",
            "ppo.reward_scale=1.0",
        ])
        .unwrap();
    let (ppo, _) = train(&cfg);
    assert!(ppo.agent.obs_norm.as_ref().is_some_and(|n| n.count > 1e5));
    assert!(ppo.value_norm.as_ref().is_some_and(|n| n.std1() > 1.0));
    assert!(ppo.lr_scale != 1.0, "the learning rate never adapted");
    let mut eval_env = PendulumVecEnv::new(16, 1000).unwrap();
    let report = evaluate(&ppo.agent, &mut eval_env, 1000, 32).unwrap();
    println!(
        "normalized, KL-adaptive MLP: {:.1} ± {:.1} (lr × {:.3})",
        report.return_mean, report.return_std, ppo.lr_scale
    );
    assert!(
        report.return_mean >= SOLVED_RETURN,
        "normalized PPO return {}",
        report.return_mean
    );
}

#[test]
fn same_seed_same_losses() {
    for network in [NetworkKind::Mlp, NetworkKind::Gru] {
        let cfg = pendulum_config(network, 4 * 16 * 128);
        // Bit patterns, so that columns without a value (NaN) compare equal too.
        let bits = |row: &[f64]| row.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
        let runs: Vec<Vec<Vec<u64>>> = (0..2)
            .map(|_| {
                let mut env = PendulumVecEnv::new(cfg.num_envs, cfg.seed).unwrap();
                let mut ppo = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
                let s = run(&mut ppo, &mut env, &RunOutput::default()).unwrap();
                s.rows.iter().map(|r| bits(&r.extra)).collect()
            })
            .collect();
        assert!(runs[0].len() >= 4);
        assert_eq!(runs[0], runs[1], "{network:?}");
        let other = cfg.with_overrides(&["seed=2"]).unwrap();
        let mut env = PendulumVecEnv::new(other.num_envs, other.seed).unwrap();
        let mut ppo = Ppo::new(other, env.spec(), &Device::Cpu).unwrap();
        let s = run(&mut ppo, &mut env, &RunOutput::default()).unwrap();
        assert_ne!(bits(&s.rows[0].extra), runs[0][0]);
    }
}
