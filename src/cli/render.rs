//! `inhand render`: PNGs of what the paper's two RGBD cameras see in a task's initial state,
//! and of the point cloud and voxels built from them, on any compiled backend; with
//! `--policy CKPT`, an animated GIF of the checkpoint's rollouts (`super::render_policy`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use image::{Rgb, RgbImage};
use inhand::core::geometry::camera::{render_points, Camera, CameraConfig, Paint, RgbdImage};
use inhand::core::geometry::cloud::{
    observation, scene_cloud, AugmentConfig, CloudConfig, GoalCloud,
};
use inhand::core::glam::DVec3;
use inhand::core::kinematics::body_poses;
use inhand::envs::parse_hand_task;
use inhand::tasks::vision_rig::{paper_anchor, VisionRig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::envs::{make_hand_env, preset_task_config, Preset};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Hand task and objects (`up@cube`, `up@egad:8`, `down-table@daily:4`, ...).
    #[arg(long, default_value = "up@cube")]
    pub task: String,
    /// Physics backend (default: the checkpoint's with --policy, else the first compiled in).
    #[arg(long)]
    pub backend: Option<String>,
    /// Seed of the environment reset (object, pose, goal) and of the cloud sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory for the PNGs (or `rollout.gif`).
    #[arg(long, default_value = "render")]
    pub out: PathBuf,
    /// Instead of the cameras' PNGs: `rollout.gif`, this checkpoint's mean actions from a
    /// third-person camera on its own task settings (evaluation rules: success ends an
    /// episode), the goal drawn as a green copy of the object beside the hand, the rotation
    /// error as a bar (green within θ̄), a green frame on success.
    #[arg(long, value_name = "CKPT")]
    pub policy: Option<PathBuf>,
    /// With --policy: episodes to record.
    #[arg(long, default_value_t = 2)]
    pub episodes: usize,
    /// With --policy: one GIF frame every this many control steps.
    #[arg(long, default_value_t = 2)]
    pub frame_every: usize,
    /// With --policy: which goals (as `inhand eval --protocol`).
    #[arg(long, value_enum, default_value = "train")]
    pub protocol: super::eval::Protocol,
    /// With --policy: the success threshold θ̄, rad.
    #[arg(long, default_value_t = 0.4)]
    pub success_threshold_rad: f64,
    /// Camera image width and height, pixels.
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    /// Vertical field of view of the two cameras, rad.
    #[arg(long, default_value_t = 0.4)]
    pub fov_rad: f64,
    /// Cloud settings as JSON (`CloudConfig`: points, crop box, goal position, voxel size,
    /// augmentations, depth noise); default: the paper's, without augmentation.
    #[arg(long, value_name = "FILE")]
    pub cloud_config: Option<PathBuf>,
    /// Apply the paper's augmentations (p = 0.4 each) to the pictured cloud (a
    /// `--cloud-config` file's own `augment` settings always apply).
    #[arg(long)]
    pub augment: bool,
    /// How the object is coloured: `solid` (one colour) or `six_directions` (a cube's six
    /// faces in six colours; `task.points.object_paint`).
    #[arg(long, default_value = "solid", value_parser = parse_paint)]
    pub object_paint: Paint,
}

fn parse_paint(name: &str) -> Result<Paint, String> {
    serde_json::from_value(serde_json::Value::String(name.to_string()))
        .map_err(|_| format!("unknown paint `{name}` (solid or six_directions)"))
}

pub fn render(args: RenderArgs) -> anyhow::Result<()> {
    if let Some(policy) = &args.policy {
        return super::render_policy::render_policy(&args, policy);
    }
    let backend = args
        .backend
        .clone()
        .unwrap_or_else(|| inhand::backends::default_backend().to_string());
    let template = CameraConfig {
        width_px: args.width,
        height_px: args.height,
        vertical_fov_rad: args.fov_rad,
        ..CameraConfig::default()
    };
    Camera::new(template.clone())?; // bad sizes fail before the env is built
    let mut cloud_config = match &args.cloud_config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str::<CloudConfig>(&text)
                .with_context(|| format!("parsing {}", path.display()))?
        }
        None => CloudConfig::default(),
    };
    if args.cloud_config.is_none() && !args.augment {
        cloud_config.augment = AugmentConfig::off();
    }
    cloud_config.validate()?;

    let (_, objects, _) = parse_hand_task(&args.task)?;
    let config = preset_task_config(&args.task, Preset::Default)?;
    let env = make_hand_env(&args.task, &backend, 1, args.seed, config)?;
    let instance = &env.instances()[0];
    let sim = instance.simulator();
    let scene = sim.scene();
    let object_body = *sim
        .layout()
        .free_bodies
        .first()
        .context("the task scene has no free object")?;
    let meshes = objects.visual_meshes()?;
    let mesh = meshes
        .get(env.object_of(0))
        .context("object index outside the object set")?;
    let mut rig = VisionRig::paper(scene, Some((object_body, mesh)), &template)?;
    rig.model.set_body_paint(object_body, args.object_paint)?;
    let t = Instant::now();
    let poses = body_poses(scene, &sim.state())?;
    let images = rig.render(&poses)?;
    let render_s = t.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    for (i, image) in images.iter().enumerate() {
        save(
            &rgb_picture(image),
            &args.out.join(format!("camera{i}_rgb.png")),
        )?;
        save(
            &depth_picture(image),
            &args.out.join(format!("camera{i}_depth.png")),
        )?;
    }

    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let t = Instant::now();
    let scene_points = scene_cloud(&rig.cameras, &images, &cloud_config, &mut rng)?;
    let colour = rig
        .model
        .body_colour(object_body)
        .unwrap_or([0.8, 0.2, 0.2]);
    let goal = GoalCloud::sample(mesh, cloud_config.goal_points, colour, &mut rng)?
        .with_paint(args.object_paint);
    let obs = observation(
        scene_points,
        &goal,
        instance.goal(),
        &cloud_config,
        &mut rng,
    )?;
    let cloud_s = t.elapsed().as_secs_f64();

    let viewer = third_view(paper_anchor(scene), &cloud_config, args.width, args.height)?;
    let cloud_img = render_points(&viewer, &obs.cloud.points_m, &obs.cloud.rgb, 0.0012)?;
    save(&rgb_picture(&cloud_img), &args.out.join("cloud.png"))?;
    let centres: Vec<[f32; 3]> = (0..obs.voxels.len())
        .map(|i| obs.voxels.centre_m(i))
        .collect();
    let colours: Vec<[f32; 3]> = (0..obs.voxels.len())
        .map(|i| {
            let f = obs.voxels.feature_row(i);
            [f[0], f[1], f[2]]
        })
        .collect();
    let voxel_img = render_points(&viewer, &centres, &colours, 0.5 * cloud_config.voxel_m)?;
    save(&rgb_picture(&voxel_img), &args.out.join("voxels.png"))?;

    let goal_voxels = (0..obs.voxels.len())
        .filter(|&i| obs.voxels.feature_row(i)[4] > 0.5)
        .count();
    println!(
        "{} on {}: {} cameras {}x{} ({} and {} pixels hit) in {:.1} ms; cloud {} points ({} goal), \
         {} voxels of {} mm ({} goal) in {:.1} ms; augmentations {:?}; wrote {}",
        args.task,
        sim.backend_name(),
        images.len(),
        args.width,
        args.height,
        images[0].hits(),
        images.get(1).map_or(0, |i| i.hits()),
        render_s * 1e3,
        obs.cloud.len(),
        obs.cloud.goal.iter().filter(|&&g| g).count(),
        obs.voxels.len(),
        cloud_config.voxel_m * 1e3,
        goal_voxels,
        cloud_s * 1e3,
        obs.applied,
        args.out.display()
    );
    if images.iter().all(|i| i.hits() == 0) {
        bail!("the cameras saw nothing: check the task's scene and the camera settings");
    }
    Ok(())
}

/// A viewpoint off the fingertips' side that shows the hand, the object and the goal cloud.
fn third_view(
    anchor: [f64; 3],
    cloud: &CloudConfig,
    width_px: u32,
    height_px: u32,
) -> anyhow::Result<Camera> {
    let a = DVec3::from_array(anchor);
    let goal = DVec3::from_array(cloud.goal_position_m);
    let focus = (a + DVec3::new(0.0, 0.0, 0.05)).lerp(goal, 0.5);
    Ok(Camera::new(CameraConfig {
        position_m: (focus + DVec3::new(0.5, 0.12, 0.3)).to_array(),
        focus_m: focus.to_array(),
        up: [0.0, 0.0, 1.0],
        width_px,
        height_px,
        vertical_fov_rad: 0.75,
        max_depth_m: 3.0,
    })?)
}

fn rgb_picture(image: &RgbdImage) -> RgbImage {
    RgbImage::from_fn(image.width_px, image.height_px, |u, v| {
        Rgb(image.rgb[image.index(u, v)])
    })
}

/// Depth colour-mapped from near (yellow) to far (dark blue) over the image's own range;
/// black where nothing was hit.
fn depth_picture(image: &RgbdImage) -> RgbImage {
    let valid = image.depth_m.iter().copied().filter(|&d| d > 0.0);
    let lo = valid.clone().fold(f32::INFINITY, f32::min);
    let hi = valid.fold(0.0f32, f32::max);
    let span = (hi - lo).max(1e-6);
    RgbImage::from_fn(image.width_px, image.height_px, |u, v| {
        let d = image.depth_m[image.index(u, v)];
        if d <= 0.0 {
            return Rgb([0, 0, 0]);
        }
        Rgb(colour_map(1.0 - (d - lo) / span))
    })
}

/// A perceptually ordered map of `x` in `[0, 1]` (dark blue → teal → green → yellow).
fn colour_map(x: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.07, 0.04, 0.33],
        [0.2, 0.32, 0.55],
        [0.13, 0.57, 0.55],
        [0.37, 0.79, 0.38],
        [0.99, 0.91, 0.14],
    ];
    let x = x.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    std::array::from_fn(|c| ((STOPS[i][c] * (1.0 - f) + STOPS[i + 1][c] * f) * 255.0).round() as u8)
}

fn save(img: &RgbImage, path: &Path) -> anyhow::Result<()> {
    inhand::assets::objects::render::save_png(img, path)
        .with_context(|| format!("writing {}", path.display()))
}
