//! MJCF fixed tendons: springs become couplings, ranges become tendon limits (both when a
//! tendon has both), the limits survive an export, and bad tendons are errors naming the line.

use inhand_assets::mjcf::scene_to_mjcf;
use inhand_assets::{scene_from_mjcf, MjcfImportOptions};
use inhand_core::scene::{Scene, TendonTerm};

fn model(tendons: &str) -> String {
    format!(
        r#"<mujoco model="tendons">
  <worldbody>
    <body name="a"><joint name="ja" type="hinge" axis="0 1 0"/>
      <geom type="sphere" size="0.05" mass="0.1"/>
      <body name="b" pos="0.1 0 0"><joint name="jb" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.05" mass="0.1"/>
        <body name="c" pos="0.1 0 0"><joint name="jc" type="slide" axis="1 0 0"/>
          <geom type="sphere" size="0.05" mass="0.1"/></body></body></body>
  </worldbody>
  <tendon>
{tendons}
  </tendon>
</mujoco>"#
    )
}

fn import(tendons: &str) -> Result<Scene, String> {
    scene_from_mjcf(&model(tendons), &MjcfImportOptions::default(), None).map_err(|e| e.to_string())
}

#[test]
fn a_spring_and_a_range_make_a_coupling_and_a_limit_of_one_name() {
    let scene = import(
        r#"<fixed name="t" stiffness="4" range="-0.1 0.2">
             <joint joint="ja" coef="2"/><joint joint="jb" coef="-1"/></fixed>"#,
    )
    .unwrap();
    assert_eq!(scene.couplings.len(), 1);
    assert_eq!(scene.couplings[0].name, "t");
    assert_eq!(scene.tendon_limits.len(), 1);
    assert_eq!(scene.tendon_limits[0].name, "t");
    assert_eq!(scene.tendon_limits[0].range, [-0.1, 0.2]);
    // MuJoCo's tendon names are unique: the export names the limit apart.
    let again = scene_from_mjcf(
        &scene_to_mjcf(&scene).unwrap(),
        &MjcfImportOptions::default(),
        None,
    )
    .unwrap();
    assert_eq!(again.couplings.len(), 1);
    assert_eq!(again.tendon_limits.len(), 1);
    assert_eq!(again.tendon_limits[0].name, "t/range");
    assert_eq!(again.tendon_limits[0].terms, scene.tendon_limits[0].terms);
}

#[test]
fn a_range_may_span_any_number_of_joints_of_either_kind() {
    let scene = import(
        r#"<fixed name="sum" range="0 0.5">
             <joint joint="ja"/><joint joint="jb" coef="0.5"/><joint joint="jc" coef="3"/></fixed>"#,
    )
    .unwrap();
    assert!(scene.couplings.is_empty());
    let terms = &scene.tendon_limits[0].terms;
    assert_eq!(
        terms,
        &[
            TendonTerm {
                joint: "ja".into(),
                coef: 1.0
            },
            TendonTerm {
                joint: "jb".into(),
                coef: 0.5
            },
            TendonTerm {
                joint: "jc".into(),
                coef: 3.0
            }
        ]
    );
}

#[test]
fn bad_tendons_are_errors_naming_the_line() {
    for (tendon, want) in [
        (
            r#"<fixed name="t" limited="true"><joint joint="ja"/></fixed>"#,
            "needs a range",
        ),
        (
            r#"<fixed name="t" range="1 -1"><joint joint="ja"/></fixed>"#,
            "lo <= hi",
        ),
        (
            r#"<fixed name="t" range="-1 1"><joint joint="nowhere"/></fixed>"#,
            "nowhere",
        ),
        (
            r#"<fixed name="t" range="-1 1"><joint joint="ja" coef="0"/></fixed>"#,
            "every coef is 0",
        ),
        (
            r#"<fixed name="t" range="-1 1"><joint joint="ja"/><joint joint="ja"/></fixed>"#,
            "each joint once",
        ),
        (
            r#"<fixed name="t" range="-1 1" frictionloss="0.1"><joint joint="ja"/></fixed>"#,
            "friction",
        ),
        (
            r#"<spatial name="s" range="0 1"><site site="x"/></spatial>"#,
            "spatial",
        ),
    ] {
        let err = import(tendon).expect_err(tendon);
        assert!(err.contains(want), "{tendon}: {err}");
        assert!(err.contains("line"), "{tendon}: {err}");
    }
}
