//! `inhand render` writes the camera, cloud and voxel pictures on every compiled backend and
//! refuses bad settings cleanly.

mod cli_support;

use cli_support::{fails, ok, scratch};
use inhand::backends::compiled_backends;

const PICTURES: [&str; 6] = [
    "camera0_rgb.png",
    "camera0_depth.png",
    "camera1_rgb.png",
    "camera1_depth.png",
    "cloud.png",
    "voxels.png",
];

#[test]
fn render_writes_every_picture_on_every_backend() {
    for backend in compiled_backends() {
        let dir = scratch(&format!("render-{backend}"));
        let text = ok(
            &dir,
            &[
                "render",
                "--task",
                "up@cube",
                "--backend",
                backend,
                "--seed",
                "3",
                "--width",
                "96",
                "--height",
                "72",
                "--out",
                "pics",
                "--augment",
            ],
        );
        assert!(text.contains("voxels of 3 mm"), "{text}");
        for name in PICTURES {
            let img = image::open(dir.join("pics").join(name))
                .unwrap_or_else(|e| panic!("{backend}: {name}: {e}"))
                .to_rgb8();
            assert_eq!(img.dimensions(), (96, 72), "{name}");
            let lit = img.pixels().filter(|p| p.0 != [0, 0, 0]).count();
            assert!(lit > 50, "{backend}: {name} is nearly empty ({lit} pixels)");
        }
    }
}

#[test]
fn render_refuses_bad_settings() {
    let dir = scratch("render-bad");
    let err = fails(&dir, &["render", "--width", "0"]);
    assert!(err.contains("width_px"), "{err}");
    std::fs::write(dir.join("cloud.json"), r#"{"voxel_size": 0.003}"#).unwrap();
    let err = fails(&dir, &["render", "--cloud-config", "cloud.json"]);
    assert!(err.contains("unknown field"), "{err}");
    std::fs::write(dir.join("cloud.json"), r#"{"voxel_m": -1.0}"#).unwrap();
    let err = fails(&dir, &["render", "--cloud-config", "cloud.json"]);
    assert!(err.contains("voxel_m"), "{err}");
    let err = fails(&dir, &["render", "--backend", "bullet"]);
    assert!(err.contains("unknown backend"), "{err}");
}

#[test]
fn render_policy_writes_a_gif_of_the_rollout_with_the_goal_on_every_backend() {
    let policy = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube");
    for backend in compiled_backends() {
        let dir = scratch(&format!("render-policy-{backend}"));
        let text = ok(
            &dir,
            &[
                "render",
                "--policy",
                policy.to_str().unwrap(),
                "--backend",
                backend,
                "--episodes",
                "1",
                "--width",
                "80",
                "--height",
                "60",
                "--out",
                "gif",
            ],
        );
        assert!(text.contains("1 episodes"), "{text}");
        let file = std::fs::File::open(dir.join("gif/rollout.gif")).expect("the GIF exists");
        use image::AnimationDecoder as _;
        let frames = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file))
            .expect("a GIF")
            .into_frames()
            .collect_frames()
            .expect("frames decode");
        assert!(frames.len() >= 3, "{} frames", frames.len());
        let first = frames[0].buffer();
        assert_eq!(first.dimensions(), (80, 60));
        // The goal copy of the object is drawn green, the cube red.
        let green = first
            .pixels()
            .filter(|p| p.0[1] > 120 && p.0[0] < 100 && p.0[2] < 120)
            .count();
        let red = first
            .pixels()
            .filter(|p| p.0[0] > 120 && p.0[1] < 80 && p.0[2] < 80)
            .count();
        assert!(
            green > 10 && red > 10,
            "{backend}: green {green}, red {red}"
        );
    }
}

#[test]
fn render_policy_refuses_bad_settings() {
    let dir = scratch("render-policy-bad");
    let err = fails(&dir, &["render", "--policy", "no-such-run"]);
    assert!(err.contains("no-such-run"), "{err}");
    let policy = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube");
    let err = fails(
        &dir,
        &[
            "render",
            "--policy",
            policy.to_str().unwrap(),
            "--episodes",
            "0",
        ],
    );
    assert!(err.contains("--episodes"), "{err}");
}
