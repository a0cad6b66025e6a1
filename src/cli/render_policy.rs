//! `inhand render --policy CKPT`: an animated GIF of a checkpoint's rollouts from a
//! third-person camera, the goal orientation shown as a second copy of the object beside the
//! hand, and a bar for the remaining rotation error (green once within θ̄).

use std::path::Path;

use anyhow::{bail, Context};
use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, Rgba, RgbaImage};
use inhand::core::geometry::camera::{Camera, CameraConfig, VisualModel};
use inhand::core::glam::DVec3;
use inhand::core::kinematics::body_poses;
use inhand::core::math::{rotation_distance_rad, Pose};
use inhand::core::scene::{Body, Joint};
use inhand::core::{Scene, SimState};
use inhand::envs::parse_hand_task;
use inhand::tasks::vision_rig::paper_anchor;
use inhand_learners::checkpoint::{self, load_agent, read_meta};
use inhand_tasks::state_bank::BankState;
use inhand_tasks::HandVecEnv;

use super::envs::{make_hand_env, Preset};
use super::eval::{agent_policy, evaluation_task_config, reached_goals};
use super::learn::resolve_task_config;
use super::render::RenderArgs;

/// Colour of the goal copy of the object.
const GOAL_RGB: [f32; 3] = [0.2, 0.75, 0.35];
/// Where the goal copy of the object is drawn, from the camera anchor (the palm's centre at
/// the hand base's height): beside the hand, clear of the fingers.
const GOAL_OFFSET_M: DVec3 = DVec3::new(0.0, -0.14, 0.1);
/// Background where the camera sees nothing.
const BACKGROUND: [u8; 3] = [236, 238, 242];
/// Frames a finished episode's last picture is held for.
const HOLD_FRAMES: usize = 8;
/// Most control steps one GIF covers (≈ 2 min at 30 Hz): a bound on memory and file size.
const MAX_STEPS: usize = 4_000;

pub fn render_policy(args: &RenderArgs, policy: &Path) -> anyhow::Result<()> {
    if args.episodes == 0 || args.frame_every == 0 {
        bail!("--episodes and --frame-every must be ≥ 1");
    }
    let threshold = args.success_threshold_rad;
    if !(threshold > 0.0 && threshold < std::f64::consts::PI) {
        bail!("--success-threshold-rad {threshold}: it must lie in (0, π) rad");
    }
    let path = checkpoint::resolve(policy)?;
    let meta = read_meta(&path)?;
    let task = meta.task.clone();
    let backend = args
        .backend
        .clone()
        .or(meta.backend.clone())
        .unwrap_or_else(|| inhand::backends::default_backend().to_string());
    let saved = resolve_task_config(&task, Preset::Default, Some(&meta.task_config), None, &[])?
        .with_context(|| format!("{}: `{task}` is not a hand task", path.display()))?;
    let reached = reached_goals(&meta.env_state);
    let config = evaluation_task_config(saved, args.protocol, reached.as_ref(), threshold);
    let mut env = make_hand_env(&task, &backend, 1, args.seed, config)?;
    env.set_record_final_states(true);
    let device = inhand_learners::device::default_device()?;
    let spec = inhand::core::env::VecEnv::spec(&env).clone();
    let (agent, _) = load_agent(&path, &spec, &device)?;
    let space = spec.space(&agent.space_name)?;

    let (_, objects, _) = parse_hand_task(&task)?;
    let meshes = objects.visual_meshes()?;
    let scene = env.instances()[0].simulator().scene().clone();
    let object_body = *env.instances()[0]
        .simulator()
        .layout()
        .free_bodies
        .first()
        .context("the task scene has no free object")?;
    let anchor = glam_vec(paper_anchor(&scene));
    let goal_position = anchor + GOAL_OFFSET_M;
    let goal_pose_at = |goal| Pose::new(goal_position, goal);
    let camera = rollout_camera(anchor, goal_position, args.width, args.height)?;
    let control_period_s = scene.options.control_period_s();

    let (low, high) = (spec.action_low.clone(), spec.action_high.clone());
    let mut failure = None;
    let mut frames = Vec::new();
    let (mut episodes, mut successes, mut steps) = (0usize, 0usize, 0usize);
    {
        let mut act = agent_policy(&agent, 1, &low, &high, &mut failure)?;
        let mut actions = vec![0.0f32; spec.action_dim];
        let mut starts = vec![true];
        let mut model = None;
        env.reset_with_seed(args.seed)?;
        while episodes < args.episodes && steps < MAX_STEPS {
            // The object (and its goal copy) may change at every reset.
            if starts[0] {
                model = Some(goal_scene_model(&scene, object_body, &env, &meshes)?);
            }
            let view = model
                .as_ref()
                .context("a model is built at every episode start")?;
            if steps % args.frame_every == 0 {
                let state = env.instances()[0].simulator().state();
                let goal = goal_pose_at(env.instances()[0].goal());
                frames.push(frame_with_goal(
                    view, &camera, &scene, &state, goal, threshold, false,
                )?);
            }
            let obs = inhand::core::env::VecEnv::observations(&env, space).to_vec();
            use inhand_tasks::evaluation::EvalPolicy as _;
            act.act(&obs, &starts, &mut actions);
            let goal = env.instances()[0].goal();
            env.step_actions(&actions)?;
            steps += 1;
            let outcome = env.outcomes()[0];
            starts[0] = outcome.terminated || outcome.truncated;
            if starts[0] {
                episodes += 1;
                // The env has already reset: picture the success from its recorded end state.
                if let Some((_, end)) = env.take_final_states().pop() {
                    successes += 1;
                    let state = end_state(env.instances()[0].simulator().state(), &end);
                    let picture = frame_with_goal(
                        view,
                        &camera,
                        &scene,
                        &state,
                        goal_pose_at(goal),
                        threshold,
                        true,
                    )?;
                    frames.extend(std::iter::repeat_n(picture, HOLD_FRAMES));
                }
            }
        }
    }
    if let Some(e) = failure {
        return Err(e.context(format!("policy {}", path.display())));
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let gif = args.out.join("rollout.gif");
    let frame_ms = (control_period_s * args.frame_every as f64 * 1e3).round() as u32;
    write_gif(&gif, frames.len(), frames.into_iter(), frame_ms)?;
    println!(
        "{} on {task} ({backend}): {episodes} episodes, {successes} reached θ̄ = {threshold} rad, {steps} control steps; wrote {}",
        path.display(),
        gif.display()
    );
    Ok(())
}

fn glam_vec(v: [f64; 3]) -> DVec3 {
    DVec3::from_array(v)
}

/// A camera off the fingertips' side, looking between the hand and the goal copy.
fn rollout_camera(
    anchor: DVec3,
    goal: DVec3,
    width_px: u32,
    height_px: u32,
) -> anyhow::Result<Camera> {
    let focus = (anchor + DVec3::new(0.0, 0.0, 0.02)).lerp(goal, 0.4);
    Ok(Camera::new(CameraConfig {
        position_m: (focus + DVec3::new(0.36, 0.08, 0.2)).to_array(),
        focus_m: focus.to_array(),
        up: [0.0, 0.0, 1.0],
        width_px,
        height_px,
        vertical_fov_rad: 0.8,
        max_depth_m: 3.0,
    })?)
}

/// The task scene plus a copy of the object named `goal` (no joint, drawn at the goal pose),
/// with the current object's visual mesh on both.
fn goal_scene_model(
    scene: &Scene,
    object_body: usize,
    env: &HandVecEnv,
    meshes: &[inhand::core::geometry::TriMesh],
) -> anyhow::Result<VisualModel> {
    let mut with_goal = scene.clone();
    let object = &scene.bodies[object_body];
    with_goal.bodies.push(Body {
        name: "goal".into(),
        parent: None,
        pose_in_parent: Pose::default(),
        joint: Joint::Fixed,
        geoms: object.geoms.clone(),
        inertial: object.inertial.clone(),
        sites: Vec::new(),
    });
    let goal_body = with_goal.bodies.len() - 1;
    let mut model = VisualModel::new(&with_goal)?;
    let mesh = meshes
        .get(env.object_of(0))
        .context("object index outside the object set")?;
    model.set_body_mesh(object_body, mesh, None)?;
    model.set_body_mesh(goal_body, mesh, Some(GOAL_RGB))?;
    Ok(model)
}

/// `template` (the state after the reset) with the joints and object pose of a recorded end.
fn end_state(mut template: SimState, end: &BankState) -> SimState {
    template.joint_positions_rad = end.joint_positions_rad.clone();
    if let Some(body) = template.free_bodies.first_mut() {
        body.pose = end.object_pose();
    }
    template
}

/// One picture: the scene at `state`, the goal copy at `goal`, a bar along the bottom whose
/// length is the object's rotation error (full width = π), green within θ̄, and a green
/// frame around a success.
fn frame_with_goal(
    model: &VisualModel,
    camera: &Camera,
    scene: &Scene,
    state: &SimState,
    goal: Pose,
    threshold_rad: f64,
    success: bool,
) -> anyhow::Result<RgbaImage> {
    let mut poses = body_poses(scene, state)?;
    let object = state
        .free_bodies
        .first()
        .map(|b| b.pose.rotation)
        .unwrap_or_default();
    let error_rad = rotation_distance_rad(object, goal.rotation);
    poses.push(goal);
    let image = model.render(camera, &poses)?;
    let (w, h) = (image.width_px, image.height_px);
    let mut out = RgbaImage::from_fn(w, h, |u, v| {
        let i = image.index(u, v);
        let [r, g, b] = if image.depth_m[i] > 0.0 {
            image.rgb[i]
        } else {
            BACKGROUND
        };
        Rgba([r, g, b, 255])
    });
    let bar = ((error_rad / std::f64::consts::PI).clamp(0.0, 1.0) * f64::from(w)) as u32;
    let colour = if error_rad <= threshold_rad {
        Rgba([40, 190, 80, 255])
    } else {
        Rgba([230, 130, 30, 255])
    };
    for v in h.saturating_sub(6)..h {
        for u in 0..w {
            out.put_pixel(
                u,
                v,
                if u < bar {
                    colour
                } else {
                    Rgba([30, 30, 30, 255])
                },
            );
        }
    }
    if success {
        for v in 0..h {
            for u in 0..w {
                if u < 4 || v < 4 || u + 4 >= w {
                    out.put_pixel(u, v, Rgba([40, 190, 80, 255]));
                }
            }
        }
    }
    Ok(out)
}

/// Writes the frames as a looping GIF, atomically (a temporary file renamed into place).
fn write_gif(
    path: &Path,
    count: usize,
    frames: impl Iterator<Item = RgbaImage>,
    frame_ms: u32,
) -> anyhow::Result<()> {
    if count == 0 {
        bail!("no frames to write");
    }
    let delay = Delay::from_numer_denom_ms(frame_ms.max(10), 1);
    inhand::core::atomic_file::write_with(path, |w| {
        let mut encoder = GifEncoder::new_with_speed(w, 10);
        encoder.set_repeat(Repeat::Infinite).map_err(image_io)?;
        encoder
            .encode_frames(frames.map(|f| Frame::from_parts(f, 0, 0, delay)))
            .map_err(image_io)
    })
    .with_context(|| format!("writing {}", path.display()))
}

/// An encoder's error as the I/O error it carries (or wraps).
fn image_io(e: image::ImageError) -> std::io::Error {
    match e {
        image::ImageError::IoError(e) => e,
        other => std::io::Error::other(other),
    }
}
