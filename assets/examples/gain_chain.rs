//! Times the servo-gain derivation on a generated chain of revolute links (issue 39: it had
//! grown with the cube of the chain depth).
//!
//! `cargo run --release -p inhand-assets --example gain_chain -- [links] [repeats]`
//! (default 200 links, 3 repeats); prints the best wall time of `scene_from_urdf`, which
//! derives every joint's gains from its configuration-dependent inertia.

use inhand_assets::urdf::{scene_from_urdf, UrdfImportOptions};
use std::time::Instant;

/// A URDF chain of `links` boxes joined by revolute joints about alternating axes.
fn chain(links: usize) -> String {
    let mut s = String::from("<robot name=\"chain\">\n");
    for i in 0..links {
        s += &format!(
            "<link name=\"l{i}\"><inertial><mass value=\"0.1\"/>\
             <origin xyz=\"0 0 0.01\"/>\
             <inertia ixx=\"1e-5\" iyy=\"1e-5\" izz=\"1e-5\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/>\
             </inertial></link>\n"
        );
        if i > 0 {
            let axis = ["1 0 0", "0 1 0", "0 0 1"][i % 3];
            s += &format!(
                "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/>\
                 <child link=\"l{i}\"/><origin xyz=\"0 0 0.02\"/><axis xyz=\"{axis}\"/>\
                 <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n",
                i - 1
            );
        }
    }
    s + "</robot>\n"
}

fn main() {
    let mut args = std::env::args().skip(1);
    let links: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200);
    let repeats: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(3);
    let text = chain(links);
    let options = UrdfImportOptions::default();
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let scene = match scene_from_urdf(&text, &options, None) {
            Ok(scene) => scene,
            Err(e) => {
                eprintln!("import failed: {e}");
                std::process::exit(1);
            }
        };
        best = best.min(start.elapsed().as_secs_f64());
        assert_eq!(scene.bodies.len(), links);
    }
    println!("{links}-link chain: scene_from_urdf (gain derivation included) best of {repeats}: {best:.4} s");
}
