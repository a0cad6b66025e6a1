//! Harnesses of the run-state readers: config files and `--set`, checkpoints, state banks.

use super::*;

// ---------------------------------------------------------------------------------------------
// Config files and `--set`

pub(super) struct ConfigHarness;

/// `key=value` for every leaf of a schema (the valid `--set` keys with their defaults).
fn leaf_overrides(value: &serde_json::Value, prefix: &str, out: &mut Vec<String>) {
    match value.as_object() {
        Some(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_overrides(v, &key, out);
            }
        }
        None => out.push(format!("{prefix}={value}")),
    }
}

const CONFIG_MODES: u8 = 3;

impl Harness for ConfigHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let mut seeds = Vec::new();
        for (i, toml) in [
            include_str!("../../../configs/up-cube-z.toml"),
            include_str!("../../../configs/up-egad8.toml"),
        ]
        .iter()
        .enumerate()
        {
            seeds.push(tagged(1 + CONFIG_MODES * (i as u8 % 4), toml));
        }
        seeds.push(tagged(
            1,
            "seed = 3\nnum_envs = 8\n[network]\nhidden = [64, 64]\nkind = \"gru\"\n\
             [update]\nrollout_steps = 16\n\
             [task.termination]\nmax_episode_steps = 100\n\
             [task.randomization]\nobservation_noise = 0.002\n",
        ));
        for (k, (kind, _)) in TaskKind::ALL.iter().enumerate() {
            let mut file = serde_json::to_value(Config::recommended_hand()).unwrap_or_default();
            if let (Some(map), Ok(task)) = (
                file.as_object_mut(),
                serde_json::to_value(TaskConfig::recommended(*kind)),
            ) {
                map.insert(TASK_TABLE.into(), task);
            }
            let text = serde_json::to_string_pretty(&file).unwrap_or_default();
            seeds.push(tagged(CONFIG_MODES * k as u8, text));
            let mut lines = Vec::new();
            leaf_overrides(&Config::schema(), "", &mut lines);
            leaf_overrides(&TaskConfig::schema(*kind), TASK_TABLE, &mut lines);
            seeds.push(tagged(2 + CONFIG_MODES * k as u8, lines.join("\n")));
        }
        seeds.push(tagged(
            2,
            "seed=3\nnetwork.hidden=[64,64]\nnetwork.kind=gru\ntask.termination.max_episode_steps=100\n\
             task.randomization.observation_noise=0.002\ntask.gravity_curriculum=null",
        ));
        seeds
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "[task]",
            "[task.goals]",
            "[[task]]",
            "task.",
            "a.b.c=1",
            "=",
            "==",
            "network.hidden=[]",
            "network.hidden=[0]",
            "network.hidden=[16384,16384,16384]",
            "num_envs=0",
            "num_envs=1e300",
            "update.minibatches=1000000",
            "\"epochs\": 1, \"epochs\": 2,",
            "network.kind=\"lstm\"",
            "task.kind=\"lift\"",
            "task.state_bank.path=\"/dev/null\"",
            "task.randomization=null",
            "task.randomization={}",
            "inf",
            "nan",
            "1979-05-27T07:32:00Z",
            "'''",
            "\"\"\"",
            "0x10",
            "1_000",
            "+1",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let (tag, body) = split_tag(input);
        let kind = TaskKind::ALL[(tag / CONFIG_MODES) as usize % TaskKind::ALL.len()].0;
        let body = text(body);
        let (cfg, task) = match tag % CONFIG_MODES {
            mode @ (0 | 1) => {
                let value = attempt!(parse_config_text(&body, mode == 1, "fuzz"));
                let cfg = attempt!(Config::default().with_table(&value));
                let task = attempt!(TaskConfig::recommended(kind)
                    .with_overrides(value.get(TASK_TABLE), &[] as &[&str]));
                (cfg, task)
            }
            _ => {
                let (task_lines, learner_lines): (Vec<&str>, Vec<&str>) = body
                    .lines()
                    .filter(|l| !l.trim().is_empty())
                    .partition(|l| l.starts_with("task."));
                let task_lines: Vec<&str> = task_lines.iter().map(|l| &l[5..]).collect();
                let cfg = attempt!(Config::default().with_overrides(&learner_lines));
                let task =
                    attempt!(TaskConfig::recommended(kind).with_overrides(None, &task_lines));
                (cfg, task)
            }
        };
        // What a run records (run_config.json, checkpoints) must read back as the same settings.
        let again = serde_json::to_value(&cfg)
            .map_err(|e| e.to_string())
            .and_then(|v| Config::from_value(v).map_err(|e| e.to_string()));
        match again {
            Ok(c) if c == cfg => {}
            Ok(_) => return Outcome::Lost("learner config changes through JSON".into()),
            Err(e) => return Outcome::Lost(format!("learner config does not read back: {e}")),
        }
        let task_again = serde_json::to_value(&task)
            .map_err(|e| e.to_string())
            .and_then(|v| {
                TaskConfig::recommended(kind)
                    .with_overrides(Some(&v), &[] as &[&str])
                    .map_err(|e| e.to_string())
            });
        match task_again {
            Ok(t) if t == task => Outcome::Ok,
            Ok(_) => Outcome::Lost("task config changes through JSON".into()),
            Err(e) => Outcome::Lost(format!("task config does not read back: {e}")),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Checkpoints

const CKPT_FILES: [&str; 3] = ["config.json", "model.safetensors", "optimizer.safetensors"];

pub(super) struct CheckpointHarness {
    dir: PathBuf,
    pristine: [Vec<u8>; 3],
    env: PendulumVecEnv,
    ppo: Ppo,
}

impl CheckpointHarness {
    pub(super) fn new(scratch: &Path) -> Result<Self, String> {
        let cfg = Config::default()
            .with_overrides(&[
                "num_envs=2",
                "network.hidden=[8, 8]",
                "update.rollout_steps=4",
                "total_env_steps=8",
                "network.normalize_observations=true",
                "ppo.normalize_values=true",
            ])
            .map_err(|e| e.to_string())?;
        let env = PendulumVecEnv::new(2, 0).map_err(|e| e.to_string())?;
        let mut ppo = Ppo::new(cfg, env.spec(), &Device::Cpu).map_err(|e| e.to_string())?;
        if let Some(norm) = ppo.agent.obs_norm.as_mut() {
            norm.update(&[0.1, -0.2, 0.3, 0.0, 0.5, 1.0]);
        }
        let saved = ppo
            .save(
                &scratch.join("seed"),
                &SaveContext {
                    task: "pendulum".into(),
                    ..Default::default()
                },
            )
            .map_err(|e| e.to_string())?;
        let read = |f: &str| std::fs::read(saved.join(f)).map_err(|e| format!("{f}: {e}"));
        let pristine = [
            read(CKPT_FILES[0])?,
            read(CKPT_FILES[1])?,
            read(CKPT_FILES[2])?,
        ];
        Ok(Self {
            dir: scratch.join("ckpt"),
            pristine,
            env,
            ppo,
        })
    }
}

impl Harness for CheckpointHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        (0..3u8)
            .flat_map(|f| {
                // Tag f: the file is damaged and config.json's checksum is left alone (must be
                // caught); tag f + 3: the checksum is updated to the damaged bytes (exercises the
                // safetensors and JSON readers behind it).
                let body = &self.pristine[f as usize];
                [tagged(f, body), tagged(f + 3, body)]
            })
            .collect()
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "\"dtype\":\"F64\"",
            "\"dtype\":\"BOOL\"",
            "\"shape\":[]",
            "\"shape\":[4294967295,4294967295]",
            "\"data_offsets\":[0,0]",
            "\"data_offsets\":[18446744073709551615,0]",
            "\"__metadata__\":{}",
            "\"hidden\":[16384,16384]",
            "\"role\":\"student\"",
            "\"checksums\":{}",
            "\"obs_norm\":null",
            "\"teacher\":\"../../\"",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let (tag, body) = split_tag(input);
        let file = (tag % 3) as usize;
        let rechecksum = (tag / 3) % 2 == 1;
        let mut files = self.pristine.clone();
        files[file] = body.to_vec();
        if rechecksum && file > 0 {
            if let Ok(mut meta) = serde_json::from_slice::<serde_json::Value>(&files[0]) {
                if let Some(map) = meta.get_mut("checksums").and_then(|c| c.as_object_mut()) {
                    map.insert(CKPT_FILES[file].into(), sha256_hex(body).into());
                }
                files[0] = serde_json::to_vec(&meta).unwrap_or_default();
            }
        }
        if let Err(e) = std::fs::create_dir_all(&self.dir) {
            return Outcome::Error(format!("scratch: {e}"));
        }
        for (name, bytes) in CKPT_FILES.iter().zip(&files) {
            if let Err(e) = std::fs::write(self.dir.join(name), bytes) {
                return Outcome::Error(format!("scratch: {e}"));
            }
        }
        let resolved = attempt!(checkpoint::resolve(&self.dir));
        let meta = attempt!(read_meta(&resolved));
        let (agent, _) = attempt!(load_agent(&resolved, self.env.spec(), &Device::Cpu));
        attempt!(load_optimizer(
            &resolved,
            &mut self.ppo.optim,
            meta.optimizer_steps
        ));
        // A checkpoint whose bytes differ from ours but passes every check must at least hold
        // a usable network: act once.
        let mut state = attempt!(agent.start(self.env.spec().num_envs));
        let mut inputs = Vec::new();
        agent.env_inputs(&self.env, &state, &mut inputs);
        attempt!(agent.act(&inputs, &mut state));
        let _ = meta.rng.restore();
        Outcome::Ok
    }
}

// ---------------------------------------------------------------------------------------------
// State banks

pub(super) struct BankHarness {
    names: Vec<String>,
    ranges: Vec<[f64; 2]>,
    actuators: usize,
}

impl BankHarness {
    pub(super) fn new() -> Self {
        let layout = ModelLayout::new(&hand_scene(&HandSceneConfig::palm_up_with_cube()));
        Self {
            names: layout.joint_names.clone(),
            ranges: layout.joint_ranges_rad.clone(),
            actuators: layout.actuator_joints.len(),
        }
    }

    fn to_bytes(bank: &StateBank) -> Result<Vec<u8>, String> {
        let dir = std::env::temp_dir().join(format!("inhand-fuzz-bank-{}", std::process::id()));
        let path = dir.join("bank.json");
        bank.save(&path).map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&path).map_err(|e| e.to_string());
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    }
}

impl Harness for BankHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let mut bank = StateBank::new(self.names.clone());
        for (object, shift) in [("cube", 0.0), ("egad_017", 0.01)] {
            for k in 0..2 {
                let q: Vec<f64> = self
                    .ranges
                    .iter()
                    .map(|r| r[0] + (r[1] - r[0]) * (0.3 + 0.1 * k as f64))
                    .collect();
                let pose =
                    Pose::from_position(inhand_core::glam::DVec3::new(0.07 + shift, 0.0, -0.06));
                let mut state = BankState::new(q, pose);
                if k == 1 {
                    state = state.with_targets(vec![0.1; self.actuators]);
                }
                let _ = bank.push(object, state);
            }
        }
        Self::to_bytes(&bank).into_iter().collect()
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "\"format\":\"inhand-state-bank\"",
            "\"version\":2",
            "\"objects\":{\"cube\":[]}",
            "\"cube\":[],\"cube\":[]",
            "\"actuator_targets_rad\":[]",
            "\"actuator_targets_rad\":null",
            "\"object_orientation_wxyz\":[0,0,0,0]",
            "\"object_orientation_wxyz\":[2,0,0,0]",
            "\"joint_positions_rad\":[1e30]",
            "\"joint_names\":[\"x\"]",
            "\"object_position_m\":[1e300,0,0]",
            "\"joint_names\":[]",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let bank = attempt!(StateBank::from_json(input, Path::new("fuzz-bank.json")));
        for (object, _) in bank.objects() {
            for state in bank.states(object) {
                let norm =
                    inhand_core::glam::DQuat::from_array(state.object_orientation_wxyz).length();
                if (norm - 1.0).abs() > 1e-6 {
                    return Outcome::Lost(format!("a non-unit orientation (norm {norm}) loaded"));
                }
            }
        }
        let checked = bank.check_hand(&self.names, &self.ranges, self.actuators);
        let bytes = match Self::to_bytes(&bank) {
            Ok(b) => b,
            Err(e) => return Outcome::Lost(format!("a loaded bank cannot be saved: {e}")),
        };
        match StateBank::from_json(&bytes, Path::new("again.json")) {
            Ok(again) if again == bank => {}
            Ok(_) => return Outcome::Lost("bank saved and loaded again differs".into()),
            Err(e) => return Outcome::Lost(format!("a saved bank does not load: {e}")),
        }
        attempt!(checked);
        Outcome::Ok
    }
}
