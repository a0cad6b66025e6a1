//! One PPO minibatch update of a recurrent actor-critic: the taped pass with hand-written
//! backpropagation through time gives the losses, gradients and updated parameters of the same
//! update run through candle's autograd graph.

use candle_core::{DType, Device, Tensor};
use candle_nn::VarMap;
use inhand_learners::distributions;
use inhand_learners::optim::{vars_with_prefix, Adam, ParamGroup};
use inhand_learners::ppo::{ppo_loss, ppo_step_with, Batch};
use inhand_learners::{Config, NetworkKind};
use inhand_nn::nets::{ActorCritic, Hidden, NetSpec, StdKind};

const STEPS: usize = 7;
const BATCH: usize = 3;
const INPUT: usize = 5;
const ACTIONS: usize = 2;
const GRU: usize = 6;

fn net(varmap: &VarMap) -> ActorCritic {
    let spec = NetSpec {
        input_dim: INPUT,
        action_dim: ACTIONS,
        kind: NetworkKind::Gru,
        hidden: vec![8],
        gru_hidden: GRU,
        post_gru: vec![4],
        std: StdKind::StateIndependent,
        with_critic: true,
    };
    ActorCritic::new(spec, varmap, &Device::Cpu, 3, -0.5).unwrap()
}

fn optim(varmap: &VarMap, cfg: &Config) -> Adam {
    Adam::new(
        vec![
            ParamGroup::new(
                cfg.ppo.actor_lr,
                vars_with_prefix(varmap, "actor.").unwrap(),
            )
            .unwrap(),
            ParamGroup::new(
                cfg.ppo.critic_lr,
                vars_with_prefix(varmap, "critic.").unwrap(),
            )
            .unwrap(),
        ],
        cfg.update.adam_beta1,
        cfg.update.adam_beta2,
        cfg.update.adam_eps,
        cfg.update.max_grad_norm,
    )
}

fn wave(n: usize, freq: f32, scale: f32) -> Vec<f32> {
    (0..n).map(|i| (i as f32 * freq).sin() * scale).collect()
}

/// 3 sequences × 7 steps with episode starts in the middle, from non-zero rollout-start states;
/// the old log-probabilities are `net`'s own, moved by up to ±0.4 so that some ratios clip.
fn batch(net: &ActorCritic) -> Batch {
    let dev = Device::Cpu;
    let rows = STEPS * BATCH;
    let t = |v: Vec<f32>, shape: &[usize]| Tensor::from_vec(v, shape, &dev).unwrap();
    let mut keep = vec![1.0f32; rows];
    for (step, seq) in [(2, 0), (4, 1), (5, 0), (0, 2)] {
        keep[step * BATCH + seq] = 0.0;
    }
    let mut b = Batch {
        x: t(wave(rows * INPUT, 0.37, 1.2), &[rows, INPUT]),
        actions: t(wave(rows * ACTIONS, 0.83, 0.9), &[rows, ACTIONS]),
        old_logp: t(vec![0.0; rows], &[rows]),
        advantages: t(wave(rows, 0.61, 1.0), &[rows]),
        returns: t(wave(rows, 0.29, 2.0), &[rows]),
        steps: STEPS,
        batch: BATCH,
        keep: Some(t(keep, &[STEPS, BATCH, 1])),
        h0: Hidden {
            actor: Some(t(wave(BATCH * GRU, 0.47, 0.7), &[BATCH, GRU])),
            critic: Some(t(wave(BATCH * GRU, 0.19, 0.7), &[BATCH, GRU])),
        },
    };
    let (out, _) = net
        .forward(&b.x, STEPS, BATCH, b.keep.as_ref(), &b.h0)
        .unwrap();
    let logp = distributions::log_prob(&b.actions, &out.mean, &out.log_std).unwrap();
    // Detached: rollout data, not a function of the parameters.
    b.old_logp = (logp.detach() + t(wave(rows, 1.3, 0.4), &[rows])).unwrap();
    b
}

fn max_rel(a: &Tensor, b: &Tensor) -> f32 {
    let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let b = b.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let scale = b.iter().fold(1e-6f32, |m, v| m.max(v.abs()));
    a.iter()
        .zip(&b)
        .fold(0.0, |m, (x, y)| m.max((x - y).abs() / scale))
}

fn config() -> Config {
    // A loss that uses every term (value and entropy coefficients non-zero).
    Config::default()
        .with_overrides(&[
            "ppo.value_coef=0.5",
            "ppo.entropy_coef=0.01",
            "ppo.clip=0.2",
        ])
        .unwrap()
}

#[test]
fn taped_recurrent_update_matches_candle_autograd() {
    let cfg = config();
    let varmap = VarMap::new();
    let net = net(&varmap);
    let b = batch(&net);

    let taped = net
        .forward_train(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)
        .unwrap();
    let graph = net
        .forward_train_graph(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)
        .unwrap();
    let (l_taped, l_graph) = (
        ppo_loss(&taped.out, &cfg, &b).unwrap(),
        ppo_loss(&graph.out, &cfg, &b).unwrap(),
    );
    let scalar = |t: &Tensor| t.to_scalar::<f32>().unwrap();
    for (name, x, y) in [
        ("total", &l_taped.total, &l_graph.total),
        ("policy", &l_taped.policy, &l_graph.policy),
        ("value", &l_taped.value, &l_graph.value),
    ] {
        let (x, y) = (scalar(x), scalar(y));
        assert!(
            (x - y).abs() <= 1e-5 * y.abs().max(1.0),
            "{name} loss {x} vs {y}"
        );
    }
    let clipped = |l: &inhand_learners::ppo::PpoLoss| {
        let r = l.ratio.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        r.iter().filter(|v| (*v - 1.0).abs() > 0.2).count()
    };
    let n = clipped(&l_graph);
    assert!(
        n > 0 && n < STEPS * BATCH,
        "the batch should clip some ratios ({n})"
    );

    let g_taped = taped.backward(&l_taped.total).unwrap();
    let g_graph = graph.backward(&l_graph.total).unwrap();
    let data = varmap.data().lock().unwrap();
    assert!(data.len() >= 20, "actor and critic parameters");
    for (name, var) in data.iter() {
        let (x, y) = (g_taped.get(var), g_graph.get(var));
        let (Some(x), Some(y)) = (x, y) else {
            panic!("the gradient of {name} is missing");
        };
        let d = max_rel(x, y);
        assert!(d < 1e-4, "gradient of {name} differs by {d}");
    }
}

#[test]
fn taped_recurrent_step_updates_like_candle_autograd() {
    let cfg = config();
    let (va, vb) = (VarMap::new(), VarMap::new());
    let (net_a, net_b) = (net(&va), net(&vb));
    let b = batch(&net_a);
    let (mut opt_a, mut opt_b) = (optim(&va, &cfg), optim(&vb, &cfg));
    for _ in 0..2 {
        let pass = net_a
            .forward_train(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)
            .unwrap();
        let sa = ppo_step_with(pass, &mut opt_a, &cfg, &b).unwrap();
        let pass = net_b
            .forward_train_graph(&b.x, b.steps, b.batch, b.keep.as_ref(), &b.h0)
            .unwrap();
        let sb = ppo_step_with(pass, &mut opt_b, &cfg, &b).unwrap();
        for (x, y) in [
            (sa.policy_loss, sb.policy_loss),
            (sa.value_loss, sb.value_loss),
            (sa.grad_norm, sb.grad_norm),
            (sa.approx_kl, sb.approx_kl),
        ] {
            assert!(
                (x - y).abs() <= 1e-4 * y.abs().max(1e-2),
                "{sa:?} vs {sb:?}"
            );
        }
    }
    let data_b = vb.data().lock().unwrap();
    for (name, a) in va.data().lock().unwrap().iter() {
        let d = (a.as_tensor() - data_b[name].as_tensor())
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_dtype(DType::F32)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        // Two Adam steps of lr ≤ 1e-3 each: the parameters moved by ~2e-3; they agree far closer.
        assert!(d < 2e-6, "{name} differs by {d} after two updates");
    }
}
