//! Harnesses of the file readers: URDF, MJCF, OBJ/STL meshes, the object cache.

use super::*;

// ---------------------------------------------------------------------------------------------
// URDF

pub(super) struct UrdfHarness {
    options: UrdfImportOptions,
}

impl UrdfHarness {
    pub(super) fn new() -> Self {
        Self {
            options: UrdfImportOptions::default(),
        }
    }
}

/// Stands in for the CLI's mesh loader (read, scale, decompose) without files or V-HACD: a
/// small convex cylinder scaled like the real loader scales a mesh.
fn fake_mesh_loader(
    _path: &Path,
    scale: inhand_core::glam::DVec3,
) -> Result<Vec<ConvexMesh>, String> {
    let mut hull = cylinder_hull(0.01, 0.02, 8);
    for v in &mut hull.vertices_m {
        *v *= scale;
    }
    Ok(vec![hull])
}

const URDF_SNIPPETS: [&str; 5] = [
    r#"<?xml version="1.0"?>
<robot name="r">
  <link name="a"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="b"><inertial><origin xyz="0 0 0.01" rpy="0 0 0"/><mass value="0.1"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 0.05" rpy="0.1 0.2 0.3"/><geometry><cylinder radius="0.02" length="0.1"/></geometry></collision>
    <collision><geometry><mesh filename="meshes/part.obj" scale="1 1 1"/></geometry></collision></link>
  <link name="c"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1.5" effort="2" velocity="3"/><dynamics damping="0.1" friction="0.2"/></joint>
  <joint name="k" type="continuous"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/>
    <mimic joint="j" multiplier="0.5" offset="0.1"/></joint>
</robot>"#,
    r#"<robot name="w"><link name="base"/><link name="arm"><inertial><mass value="1"/>
<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
<collision><geometry><box size="0.2 0.1 0.05"/></geometry></collision></link>
<joint name="weld" type="fixed"><parent link="base"/><child link="arm"/></joint></robot>"#,
    r#"<robot name="chain"><link name="l0"/><link name="l1"/><link name="l2"/>
<joint name="a" type="revolute"><parent link="l0"/><child link="l1"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="0.5" effort="0" velocity="1"/></joint>
<joint name="b" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/><mimic joint="a"/></joint></robot>"#,
    r#"<robot name="gripper"><link name="palm"/><link name="left"/><link name="right"/>
<joint name="l" type="prismatic"><parent link="palm"/><child link="left"/><origin xyz="0.03 0 0"/><axis xyz="1 0 0"/><limit lower="-0.02" upper="0.02" effort="20" velocity="0.1"/><dynamics damping="0.5" friction="0.05"/></joint>
<joint name="r" type="prismatic"><parent link="palm"/><child link="right"/><origin xyz="-0.03 0 0"/><axis xyz="-1 0 0"/><limit lower="-0.02" upper="0.02" effort="20" velocity="0.1"/><mimic joint="l" multiplier="1"/></joint></robot>"#,
    r#"<robot name="rooted"><link name="world"><collision><geometry><box size="1 1 0.1"/></geometry></collision></link><link name="base"/><link name="slider"/>
<joint name="w" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.3"/></joint>
<joint name="s" type="prismatic"><parent link="base"/><child link="slider"/><axis xyz="0 0 1"/><limit lower="0" upper="0.1" velocity="1"/></joint></robot>"#,
];

impl Harness for UrdfHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let mut seeds: Vec<Vec<u8>> = URDF_SNIPPETS
            .iter()
            .map(|s| s.as_bytes().to_vec())
            .collect();
        seeds.push(include_bytes!("../../../assets/tests/fixtures/humanoid_ball.urdf").to_vec());
        // Our own exports: the hand with its cube (a `floating` joint from the world) palm up,
        // and without one over the table.
        let hand = HandSceneConfig::palm_up_with_cube();
        let mut down = hand.clone();
        down.object = None;
        down.hand.mount = inhand_assets::HandMount::PalmDown;
        down.table = true;
        for config in [hand, down] {
            if let Ok(export) = scene_to_urdf(&hand_scene(&config)) {
                seeds.push(export.urdf.into_bytes());
            }
        }
        seeds
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "<link name=\"a\"/>",
            "<link name=\"b\"/>",
            "<link name=\"\"/>",
            "<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/></joint>",
            "<joint name=\"x\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint>",
            "<joint name=\"s\" type=\"spherical\"><parent link=\"a\"/><child link=\"b\"/><limit lower=\"0\" upper=\"9\"/></joint>",
            "<joint name=\"f\" type=\"floating\"><parent link=\"b\"/><child link=\"a\"/></joint>",
            "<mimic joint=\"j\"/>",
            "<mimic joint=\"k\" multiplier=\"nan\"/>",
            "<limit lower=\"nan\" upper=\"inf\"/>",
            "<axis xyz=\"0 0 0\"/>",
            "<axis xyz=\"nan 0 1\"/>",
            "<origin xyz=\"1e300 0 0\" rpy=\"nan 0 0\"/>",
            "<mass value=\"-1\"/>",
            "<inertia ixx=\"-1\" ixy=\"1e300\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"nan\"/>",
            "<mesh filename=\"m.stl\" scale=\"nan 0 -1\"/>",
            "<mesh filename=\"m.stl\" scale=\"1e300 1e300 1e300\"/>",
            "<box size=\"0 -1 nan\"/>",
            "<sphere radius=\"-1\"/>",
            "<cylinder radius=\"1e300\" length=\"nan\"/>",
            "<capsule radius=\"0.1\" length=\"-1\"/>",
            "type=\"prismatic\"",
            "type=\"floating\"",
            "type=\"continuous\"",
            "<robot>",
            "</robot>",
            "<!--",
            "-->",
            "<![CDATA[",
            "&amp;",
            "&#0;",
            "&bogus;",
            "<?xml version=\"1.0\"?>",
            "<!DOCTYPE r [<!ENTITY e \"eeeeeeeeee\">]>",
            "xyz=\"1 2\"",
            "rpy=\"1 2 3 4\"",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let loader: &MeshLoader = &fake_mesh_loader;
        let scene = attempt!(scene_from_urdf(&text(input), &self.options, Some(loader)));
        // What a user's URDF goes through next: the layout every backend builds, and export.
        let _layout = ModelLayout::new(&scene);
        let _ = scene.rest_poses();
        let _ = scene_to_urdf(&scene);
        Outcome::Ok
    }
}

// ---------------------------------------------------------------------------------------------
// MJCF

pub(super) struct MjcfHarness {
    options: MjcfImportOptions,
}

impl MjcfHarness {
    pub(super) fn new() -> Self {
        Self {
            // No model directory: `<include>` is refused with its typed error instead of
            // reading files named by mutated input.
            options: MjcfImportOptions::default(),
        }
    }
}

/// Small models that reach the parts of the importer the exports and fixtures do not.
const MJCF_SNIPPETS: [&str; 2] = [
    r#"<mujoco model="m"><compiler angle="radian" autolimits="true"/>
<option timestep="0.001" gravity="0 0 -9.81"><flag filterparent="disable"/></option>
<default><default class="f"><joint damping="0.1" armature="0.01"/><geom type="capsule" size="0.01 0.02"/></default></default>
<worldbody><geom type="plane" size="1 1 0.1"/>
<body name="a" pos="0 0 0.2" euler="0.1 0.2 0.3" childclass="f"><joint name="ja" axis="0 0 1" range="-1 1"/>
<geom/><body name="b" pos="0 0 0.05" xyaxes="1 0 0 0 1 0"><joint name="jb" type="slide" axis="1 0 0" range="0 0.1"/>
<geom type="ellipsoid" size="0.01 0.02 0.03"/><site name="tip"/></body></body>
<body name="free" pos="0.3 0 0.1"><freejoint/><geom type="box" size="0.02 0.02 0.02" mass="0.1"/></body></worldbody>
<tendon><fixed name="t" stiffness="10"><joint joint="ja" coef="1"/><joint joint="jb" coef="-1"/></fixed></tendon>
<actuator><position joint="ja" kp="5" ctrlrange="-1 1" forcerange="-2 2"/><motor joint="jb" gear="2" ctrlrange="-1 1"/></actuator>
<contact><exclude body1="a" body2="free"/><pair geom1="x" geom2="y"/></contact></mujoco>"#,
    r#"<mujoco><asset><mesh name="tet" vertex="0 0 0 1 0 0 0 1 0 0 0 1" scale="0.05 0.05 0.05"/></asset>
<worldbody><body name="m" pos="0 0 0.1"><joint axis="0 1 0"/><inertial pos="0 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
<geom type="mesh" mesh="tet"/><geom type="cylinder" size="0.01 0.02" contype="0" conaffinity="0"/></body></worldbody></mujoco>"#,
];

impl Harness for MjcfHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let mut seeds: Vec<Vec<u8>> = MJCF_SNIPPETS
            .iter()
            .map(|s| s.as_bytes().to_vec())
            .collect();
        seeds.push(include_bytes!("../../../assets/tests/fixtures/mjcf_classes.xml").to_vec());
        seeds.push(include_bytes!("../../../assets/tests/fixtures/mjcf_arm.xml").to_vec());
        // Our own exports: the hand with its couplings and servos, palm up and over the table.
        let hand = HandSceneConfig::palm_up_with_cube();
        let mut down = hand.clone();
        down.hand.mount = inhand_assets::HandMount::PalmDown;
        down.table = true;
        for config in [hand, down] {
            if let Ok(text) = scene_to_mjcf(&hand_scene(&config)) {
                seeds.push(text.into_bytes());
            }
        }
        seeds
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "<body name=\"a\">",
            "</body>",
            "<joint type=\"ball\"/>",
            "<joint type=\"ball\" range=\"0 nan\" damping=\"-1\"/>",
            "<joint type=\"ball\" limited=\"true\" range=\"0 500\"/>",
            "<position joint=\"b\"/>",
            "<joint type=\"slide\" range=\"nan 1\"/>",
            "<freejoint/>",
            "<geom size=\"-1\"/>",
            "<geom type=\"mesh\" mesh=\"tet\"/>",
            "<geom fromto=\"0 0 0 0 0 0\"/>",
            "<inertial mass=\"0\" diaginertia=\"-1 0 0\"/>",
            "<default class=\"f\">",
            "</default>",
            "childclass=\"f\"",
            "class=\"missing\"",
            "<include file=\"x.xml\"/>",
            "<exclude body1=\"a\" body2=\"world\"/>",
            "<position joint=\"ja\" kp=\"1e300\"/>",
            "<fixed><joint joint=\"ja\" coef=\"0\"/></fixed>",
            "quat=\"0 0 0 0\"",
            "euler=\"1e300 0 0\"",
            "zaxis=\"0 0 0\"",
            "<compiler angle=\"degree\" eulerseq=\"zyz\"/>",
            "<option timestep=\"0\"/>",
            "<mujoco>",
            "</mujoco>",
            "<!--",
            "-->",
            "&amp;",
            "&bogus;",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let loader: &MeshLoader = &fake_mesh_loader;
        let scene = attempt!(scene_from_mjcf(&text(input), &self.options, Some(loader)));
        let _layout = ModelLayout::new(&scene);
        let _ = scene.rest_poses();
        let _ = scene_to_mjcf(&scene);
        Outcome::Ok
    }
}

// ---------------------------------------------------------------------------------------------
// Meshes

pub(super) struct MeshHarness;

fn cuboid_obj() -> Vec<u8> {
    let mut out = Vec::new();
    let _ = write_obj(
        &mut out,
        &TriMesh::cuboid(inhand_core::glam::DVec3::new(0.02, 0.03, 0.01)),
    );
    out
}

impl Harness for MeshHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let cube = TriMesh::cuboid(inhand_core::glam::DVec3::new(0.02, 0.03, 0.01));
        let mut stl = Vec::new();
        let _ = write_stl_binary(&mut stl, &cube);
        vec![
            tagged(0, cuboid_obj()),
            tagged(
                0,
                "# quad and relative indices\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
                 f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -2\ng part\nusemtl m\ns off\n",
            ),
            tagged(1, stl),
            tagged(
                1,
                "solid s\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   \
                 vertex 0 1 0\n  endloop\n endfacet\nendsolid s\n",
            ),
        ]
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        [
            "v ",
            "v 1 2 3\n",
            "v 1e300 0 0\n",
            "f ",
            "f 1 2 3\n",
            "f 1 1 1\n",
            "f -1 -2 -3\n",
            "f 0 1 2\n",
            "f 1//1 2//2 3//3\n",
            "f 4294967296 1 2\n",
            "f -9223372036854775808 1 2\n",
            "solid",
            "facet normal 0 0 0",
            "outer loop",
            "vertex 0 0 0\n",
            "endloop",
            "endfacet\n",
            "endsolid",
            "#",
            "\r\n",
            "\t",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let (tag, body) = split_tag(input);
        if tag % 2 == 0 {
            let mesh = attempt!(parse_obj(&text(body), "fuzz.obj"));
            // A mesh we read and write again must come back the same.
            let mut out = Vec::new();
            if let Err(e) = write_obj(&mut out, &mesh) {
                return Outcome::Lost(format!("write_obj failed: {e}"));
            }
            match parse_obj(&text(&out), "again.obj") {
                Ok(again) if again == mesh => Outcome::Ok,
                Ok(_) => Outcome::Lost("OBJ written and read back differs".into()),
                Err(e) => Outcome::Lost(format!("OBJ written by us does not read back: {e}")),
            }
        } else {
            let _mesh = attempt!(parse_stl(body, "fuzz.stl"));
            Outcome::Ok
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Object cache

pub(super) struct CacheHarness {
    cache: DiskCache,
    payloads: Vec<Vec<u8>>,
}

const CACHE_NS: &str = "fuzz";
const CACHE_KEY: [u8; 32] = [0x5a; 32];
/// Another object's key: its entries must never be read as `CACHE_KEY`'s.
const OTHER_KEY: [u8; 32] = [0xa5; 32];

impl CacheHarness {
    pub(super) fn new(scratch: &Path) -> Result<Self, String> {
        let cache = DiskCache::new(scratch.join("cache")).map_err(|e| e.to_string())?;
        let cube = TriMesh::cuboid(inhand_core::glam::DVec3::splat(0.02));
        let mut hulls = Encoder::default();
        hulls.hulls(&[
            cylinder_hull(0.01, 0.02, 6),
            ConvexMesh {
                vertices_m: cube.vertices_m.clone(),
                triangles: cube.triangles.clone(),
            },
        ]);
        let mut mesh = Encoder::default();
        mesh.f64(3.5);
        mesh.u32(7);
        mesh.mesh(&cube.vertices_m, &cube.triangles);
        let mut ok_summary = Encoder::default();
        ok_summary.u32(0);
        ok_summary.f64(2.25);
        ok_summary.u32(11);
        let mut err_summary = Encoder::default();
        err_summary.u32(1);
        err_summary.str("too thin");
        Ok(Self {
            cache,
            payloads: vec![hulls.0, mesh.0, ok_summary.0, err_summary.0],
        })
    }

    /// Decodes a payload every way the object builders do; whether any of them succeeded.
    fn decode(payload: &[u8]) -> bool {
        let mut any = false;
        let mut d = Decoder::new(payload);
        if let Some(hulls) = d.hulls() {
            any |= d.is_empty() && !hulls.is_empty();
        }
        let mut d = Decoder::new(payload);
        any |= matches!((d.f64(), d.u32(), d.mesh()), (Some(_), Some(_), Some(_)));
        any |= Decoder::new(payload).mesh().is_some();
        let mut d = Decoder::new(payload);
        any |= match d.u32() {
            Some(0) => d.f64().and(d.u32()).is_some(),
            Some(_) => d.str().is_some(),
            None => false,
        };
        any
    }
}

impl Harness for CacheHarness {
    fn seeds(&self) -> Vec<Vec<u8>> {
        let mut seeds = Vec::new();
        for p in &self.payloads {
            if self.cache.put(CACHE_NS, &CACHE_KEY, p).is_ok() {
                if let Ok(entry) = std::fs::read(self.cache.entry_path(CACHE_NS, &CACHE_KEY)) {
                    seeds.push(tagged(0, entry));
                }
            }
            seeds.push(tagged(1, p));
            seeds.push(tagged(2, p));
        }
        seeds
    }

    fn tokens(&self) -> Vec<Vec<u8>> {
        vec![
            b"INHCACH2".to_vec(),
            b"fuzz".to_vec(),
            OTHER_KEY.to_vec(),
            vec![0xff; 8],
            vec![0; 8],
            u32::MAX.to_le_bytes().to_vec(),
        ]
    }

    fn run(&mut self, input: &[u8]) -> Outcome {
        let (tag, body) = split_tag(input);
        let path = self.cache.entry_path(CACHE_NS, &CACHE_KEY);
        match tag % 3 {
            2 => {
                // Another key's valid entry swapped in: always a miss.
                if let Err(e) = self.cache.put(CACHE_NS, &OTHER_KEY, body) {
                    return Outcome::Error(format!("scratch: {e}"));
                }
                if let Err(e) = std::fs::copy(self.cache.entry_path(CACHE_NS, &OTHER_KEY), &path) {
                    return Outcome::Error(format!("scratch: {e}"));
                }
                if self.cache.get(CACHE_NS, &CACHE_KEY).is_some() {
                    return Outcome::Lost("another key's entry was read as this key's".into());
                }
                // The miss is rebuilt: stored again under this key, it reads back.
                match self.cache.put(CACHE_NS, &CACHE_KEY, body) {
                    Err(e) => Outcome::Error(format!("scratch: {e}")),
                    Ok(()) if self.cache.get(CACHE_NS, &CACHE_KEY).as_deref() == Some(body) => {
                        Outcome::Ok
                    }
                    Ok(()) => Outcome::Lost("a rebuilt cache entry does not read back".into()),
                }
            }
            0 => {
                // A damaged entry on disk: a miss, or a checksummed payload decoded.
                if let Some(dir) = path.parent() {
                    let _ = std::fs::create_dir_all(dir);
                }
                if let Err(e) = std::fs::write(&path, body) {
                    return Outcome::Error(format!("scratch: {e}"));
                }
                match self.cache.get(CACHE_NS, &CACHE_KEY) {
                    Some(payload) if Self::decode(&payload) => Outcome::Ok,
                    Some(_) => err("undecodable payload"),
                    None => err("cache miss"),
                }
            }
            _ => {
                // Any payload is stored and read back unchanged, then decoded.
                if let Err(e) = self.cache.put(CACHE_NS, &CACHE_KEY, body) {
                    return Outcome::Error(format!("scratch: {e}"));
                }
                match self.cache.get(CACHE_NS, &CACHE_KEY) {
                    Some(p) if p == body => {}
                    _ => return Outcome::Lost("a cache entry does not read back".into()),
                }
                if Self::decode(body) {
                    Outcome::Ok
                } else {
                    err("undecodable payload")
                }
            }
        }
    }
}
