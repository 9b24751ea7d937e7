//! The plan viewer export (`padgrip plan TASK --mcap FILE`): plan exp1 from
//! the command line, read the MCAP back with the `mcap` crate and check its
//! channels, schemas, frames, poses and scene against the plan and the
//! robot model; determinism; bad plans rejected with the item named. The
//! run log's 3D view (`padgrip execute --log`): frames, scene and force
//! arrows against the measured joints, the ground truth and the pads.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::support::cli::padgrip;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use padgrip::plan::file::{Plan, Pose};
use padgrip::plan::mcap::{self as viewer, Error};
use padgrip::robot::{Robot, Shape, Side};
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn robot() -> Robot {
    Robot::load(&root().join("robots/nao.yaml")).unwrap()
}

/// Plan exp1 into `dir` with `--mcap`; returns (plan path, mcap path).
fn plan_exp1(dir: &Path, mcap_name: &str) -> (PathBuf, PathBuf) {
    let plan = dir.join("exp1.plan.json");
    let mcap = dir.join(mcap_name);
    padgrip()
        .current_dir(root())
        .args(["plan", "tasks/exp1_horizontal.yaml", "-q", "-o"])
        .arg(&plan)
        .arg("--mcap")
        .arg(&mcap)
        .assert()
        .success();
    (plan, mcap)
}

struct Msg {
    topic: String,
    schema: String,
    encoding: String,
    log_time: u64,
    publish_time: u64,
    json: Value,
}

fn read_messages(bytes: &[u8]) -> Vec<Msg> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Msg {
                topic: m.channel.topic.clone(),
                schema: m.channel.schema.as_ref().unwrap().name.clone(),
                encoding: m.channel.message_encoding.clone(),
                log_time: m.log_time,
                publish_time: m.publish_time,
                json: serde_json::from_slice(&m.data).unwrap(),
            }
        })
        .collect()
}

fn stamp_ns(v: &Value) -> u64 {
    v["sec"].as_u64().unwrap() * 1_000_000_000 + v["nsec"].as_u64().unwrap()
}

fn iso(tr: &Value) -> Isometry3<f64> {
    let t = &tr["translation"];
    let r = &tr["rotation"];
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    Isometry3::from_parts(
        Translation3::new(f(t, "x"), f(t, "y"), f(t, "z")),
        UnitQuaternion::new_unchecked(Quaternion::new(f(r, "w"), f(r, "x"), f(r, "y"), f(r, "z"))),
    )
}

/// Largest coordinate difference between a transform and a plan pose
/// (position in m, quaternion components).
fn pose_diff(tr: &Value, p: &Pose) -> f64 {
    let t = &tr["translation"];
    let r = &tr["rotation"];
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    [
        f(t, "x") - p.position[0],
        f(t, "y") - p.position[1],
        f(t, "z") - p.position[2],
        f(r, "x") - p.quaternion.x,
        f(r, "y") - p.quaternion.y,
        f(r, "z") - p.quaternion.z,
        f(r, "w") - p.quaternion.w,
    ]
    .iter()
    .fold(0.0f64, |m, d| m.max(d.abs()))
}

fn iso_diff(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let dt = (a.translation.vector - b.translation.vector).amax();
    let dq = (a.rotation.coords - b.rotation.coords).amax();
    dt.max(dq)
}

fn transform<'a>(msg: &'a Value, child: &str) -> &'a Value {
    msg["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["child_frame_id"] == child)
        .unwrap_or_else(|| panic!("no transform for `{child}`"))
}

/// Every key of `msg` is a property of `schema`, every required property is
/// present, recursively through objects and arrays: the messages conform to
/// the schemas embedded next to them.
fn conforms(msg: &Value, schema: &Value, path: &str) {
    match msg {
        Value::Object(m) => {
            let props = schema["properties"]
                .as_object()
                .unwrap_or_else(|| panic!("{path}: schema has no properties"));
            for (k, v) in m {
                let s = props
                    .get(k)
                    .unwrap_or_else(|| panic!("{path}.{k}: not in the schema"));
                conforms(v, s, &format!("{path}.{k}"));
            }
            if let Some(req) = schema["required"].as_array() {
                for r in req {
                    assert!(
                        m.contains_key(r.as_str().unwrap()),
                        "{path}: required `{r}` missing"
                    );
                }
            }
        }
        Value::Array(a) => {
            assert!(types(schema).contains(&"array"), "{path}");
            for (i, v) in a.iter().enumerate() {
                conforms(v, &schema["items"], &format!("{path}[{i}]"));
            }
        }
        Value::Number(n) => {
            let ty = types(schema);
            assert!(
                ty.contains(&"number") || (ty.contains(&"integer") && (n.is_u64() || n.is_i64())),
                "{path}: {n} is not {ty:?}"
            );
        }
        Value::String(_) => assert!(types(schema).contains(&"string"), "{path}"),
        Value::Bool(_) => assert!(types(schema).contains(&"boolean"), "{path}"),
        Value::Null => assert!(types(schema).contains(&"null"), "{path}: null"),
    }
}

/// A schema's `type`, a name or a list of names.
fn types(schema: &Value) -> Vec<&str> {
    match &schema["type"] {
        Value::String(t) => vec![t.as_str()],
        Value::Array(a) => a.iter().filter_map(|t| t.as_str()).collect(),
        other => panic!("schema type {other}"),
    }
}

#[test]
fn exp1_mcap_matches_the_plan_and_is_deterministic() {
    let dir = crate::support::tempdir().unwrap();
    let (plan_path, mcap_path) = plan_exp1(dir.path(), "exp1.mcap");
    let plan = Plan::load(&plan_path).unwrap();
    let robot = robot();
    let bytes = std::fs::read(&mcap_path).unwrap();

    // Channels and schemas, from the summary section.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let channels: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let expect = |name: &str| (name.to_string(), "jsonschema".into(), "json".to_string());
    assert_eq!(
        channels,
        BTreeMap::from([
            ("/joint_states".into(), expect("padgrip.JointState")),
            ("/tf".into(), expect("foxglove.FrameTransforms")),
            ("/scene".into(), expect("foxglove.SceneUpdate")),
            (
                "/plan/force_reference".into(),
                expect("padgrip.ForceReference")
            ),
        ])
    );
    let schemas: BTreeMap<String, Value> = summary
        .schemas
        .values()
        .map(|s| (s.name.clone(), serde_json::from_slice(&s.data).unwrap()))
        .collect();
    for (name, s) in &schemas {
        assert_eq!(s["title"], name.as_str(), "schema title");
    }

    let msgs = read_messages(&bytes);
    let by_topic = |t: &str| msgs.iter().filter(|m| m.topic == t).collect::<Vec<_>>();
    let tf = by_topic("/tf");
    let js = by_topic("/joint_states");
    let scene = by_topic("/scene");
    let force = by_topic("/plan/force_reference");

    // Frames: as many /tf and /joint_states messages as frames emitted; the
    // frames contain every node time and are at most 1/30 s apart.
    let frames = viewer::frames(&plan).unwrap();
    assert_eq!(tf.len(), frames.len());
    assert_eq!(js.len(), frames.len());
    assert!(frames.len() > plan.nodes.len());
    let tf_times: Vec<u64> = tf.iter().map(|m| m.log_time).collect();
    for n in &plan.nodes {
        let ns = (n.t * 1e9).round() as u64;
        assert!(tf_times.contains(&ns), "node time {} s has no frame", n.t);
    }
    for w in tf_times.windows(2) {
        assert!(w[1] > w[0], "frames strictly ordered");
        assert!(
            w[1] - w[0] <= 1_000_000_000 / 30 + 1,
            "gap {} ns",
            w[1] - w[0]
        );
    }

    // Timestamps: non-decreasing in file order; the message stamp is the
    // log time is the publish time; conformance to the embedded schemas.
    for w in msgs.windows(2) {
        assert!(w[1].log_time >= w[0].log_time);
    }
    for m in &msgs {
        assert_eq!(m.encoding, "json");
        assert_eq!(m.publish_time, m.log_time);
        conforms(&m.json, &schemas[&m.schema], &m.topic);
        match m.topic.as_str() {
            "/tf" => {
                for t in m.json["transforms"].as_array().unwrap() {
                    assert_eq!(stamp_ns(&t["timestamp"]), m.log_time);
                    assert_eq!(t["parent_frame_id"], "torso");
                }
            }
            "/scene" => {
                for e in m.json["entities"].as_array().unwrap() {
                    assert_eq!(stamp_ns(&e["timestamp"]), m.log_time);
                }
            }
            _ => assert_eq!(stamp_ns(&m.json["timestamp"]), m.log_time),
        }
    }

    // The first left-pad transform is the plan's first left-pad pose.
    let first = &tf[0].json;
    assert!(pose_diff(transform(first, "l_pad_frame"), &plan.nodes[0].left_pad) < 1e-12);
    // At every node: joint state = q exactly; pads and box = the plan's
    // poses (the box rebuilt as centred between the pads, rotating with the
    // left pad, must reproduce the planner's) to 1e-12.
    for (k, n) in plan.nodes.iter().enumerate() {
        let ns = (n.t * 1e9).round() as u64;
        let i = tf_times.iter().position(|&t| t == ns).unwrap();
        let positions: Vec<f64> = js[i].json["position"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(positions, n.q, "node {k}");
        let m = &tf[i].json;
        for (frame, pose) in [
            ("l_pad_frame", &n.left_pad),
            ("r_pad_frame", &n.right_pad),
            ("box", &n.box_),
        ] {
            let d = pose_diff(transform(m, frame), pose);
            assert!(d < 1e-12, "node {k} {frame}: {d:e}");
        }
    }
    let names: Vec<&str> = js[0].json["name"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, robot.joint_names());

    // Between nodes: q is the straight line, and every frame is the FK of
    // it. Frame 1 lies in segment 0 at t = Δt/m: q = q0 + (t/Δt)(q1 − q0).
    let (q0, q1, dt) = (
        &plan.nodes[0].q,
        &plan.nodes[1].q,
        plan.nodes[1].t - plan.nodes[0].t,
    );
    let s = (tf_times[1] as f64 * 1e-9 - plan.nodes[0].t) / dt;
    assert!(s > 0.0 && s < 1.0);
    let q_mid: Vec<f64> = q0.iter().zip(q1).map(|(a, b)| a + s * (b - a)).collect();
    let got: Vec<f64> = js[1].json["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (g, e) in got.iter().zip(&q_mid) {
        assert!((g - e).abs() < 1e-9, "interpolated q {g} vs {e}");
    }
    let mut ws = robot.workspace();
    robot.fk(&got, &mut ws).unwrap();
    let links = viewer::drawn_links(&robot);
    for &l in &links {
        let name = &robot.tree.links[l].name;
        if l == robot.kin.base {
            continue;
        }
        let d = iso_diff(
            &iso(transform(&tf[1].json, name)),
            &robot.link_pose(&ws, l).unwrap(),
        );
        assert!(d < 1e-12, "{name}: {d:e}");
    }
    let d = iso_diff(
        &iso(transform(&tf[1].json, "l_pad_frame")),
        &robot.pad_pose(&ws, Side::Left),
    );
    assert!(d < 1e-12);

    // The scene: once, at t = 0, one entity per collision link + the box,
    // every entity framed by a published transform (or the display frame).
    assert_eq!(scene.len(), 1);
    assert_eq!(scene[0].log_time, 0);
    let entities = scene[0].json["entities"].as_array().unwrap();
    let ids: BTreeSet<&str> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
    let mut expected: BTreeSet<&str> = robot
        .tree
        .links
        .iter()
        .enumerate()
        .filter(|(i, l)| {
            robot.kin.is_evaluated(*i) && l.shapes.iter().any(|s| !matches!(s, Shape::Mesh { .. }))
        })
        .map(|(_, l)| l.name.as_str())
        .collect();
    expected.insert("box");
    assert_eq!(ids, expected);
    assert_eq!(entities.len(), expected.len());
    // Every collision pair's links are drawn.
    for l in [
        "LForeArm", "RForeArm", "l_wrist", "r_wrist", "l_pad", "r_pad", "LBicep", "RBicep",
        "torso", "Head",
    ] {
        assert!(ids.contains(l), "{l} not drawn");
    }
    let children: BTreeSet<&str> = first["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["child_frame_id"].as_str().unwrap())
        .collect();
    for e in entities {
        let f = e["frame_id"].as_str().unwrap();
        assert!(f == "torso" || children.contains(f), "entity frame {f}");
        assert_eq!(e["lifetime"]["sec"], 0);
        assert_eq!(e["lifetime"]["nsec"], 0);
        assert_eq!(e["frame_locked"], true);
    }
    let b = entities.iter().find(|e| e["id"] == "box").unwrap();
    assert_eq!(b["frame_id"], "box");
    let size = &b["cubes"][0]["size"];
    assert_eq!(
        [size["x"].as_f64(), size["y"].as_f64(), size["z"].as_f64()],
        plan.box_.size.map(Some)
    );
    // Shapes: a capsule a–b of radius r is a cylinder of length |b − a| and
    // diameter 2r centred at (a + b)/2 with its z axis along b − a, plus two
    // spheres of diameter 2r at a and b; a sphere (a = b) is one sphere.
    let mut capsules = 0;
    for &l in &links {
        let link = &robot.tree.links[l];
        let e = entities
            .iter()
            .find(|e| e["id"] == link.name.as_str())
            .unwrap();
        assert_eq!(e["frame_id"], link.name.as_str());
        let (mut ncyl, mut nsph, mut ncube) = (0, 0, 0);
        for s in &link.shapes {
            match s {
                Shape::Capsule { a, b, radius } if a != b => {
                    let c = &e["cylinders"][ncyl];
                    let len = (b - a).norm();
                    assert!((c["size"]["z"].as_f64().unwrap() - len).abs() < 1e-15);
                    assert!((c["size"]["x"].as_f64().unwrap() - 2.0 * radius).abs() < 1e-15);
                    let pose = iso(&serde_json::json!({
                        "translation": c["pose"]["position"],
                        "rotation": c["pose"]["orientation"],
                    }));
                    let mid = nalgebra::center(a, b);
                    assert!((pose.translation.vector - mid.coords).amax() < 1e-15);
                    let z = pose.rotation * nalgebra::Vector3::z();
                    assert!((z - (b - a) / len).amax() < 1e-12);
                    for (j, p) in [a, b].into_iter().enumerate() {
                        let sp = &e["spheres"][nsph + j];
                        let pos = &sp["pose"]["position"];
                        assert!((pos["x"].as_f64().unwrap() - p.x).abs() < 1e-15);
                        assert!((pos["z"].as_f64().unwrap() - p.z).abs() < 1e-15);
                        assert!((sp["size"]["y"].as_f64().unwrap() - 2.0 * radius).abs() < 1e-15);
                    }
                    ncyl += 1;
                    nsph += 2;
                    capsules += 1;
                }
                Shape::Capsule { .. } => nsph += 1,
                Shape::Cuboid { half_extents, .. } => {
                    let sz = &e["cubes"][ncube]["size"];
                    assert!((sz["y"].as_f64().unwrap() - 2.0 * half_extents.y).abs() < 1e-15);
                    ncube += 1;
                }
                Shape::Cylinder { half_length, .. } => {
                    let sz = &e["cylinders"][ncyl]["size"];
                    assert!((sz["z"].as_f64().unwrap() - 2.0 * half_length).abs() < 1e-15);
                    ncyl += 1;
                }
                Shape::Mesh { .. } => {}
            }
        }
        assert_eq!(
            e["cylinders"].as_array().unwrap().len(),
            ncyl,
            "{}",
            link.name
        );
        assert_eq!(
            e["spheres"].as_array().unwrap().len(),
            nsph,
            "{}",
            link.name
        );
        assert_eq!(e["cubes"].as_array().unwrap().len(), ncube, "{}", link.name);
    }
    assert!(capsules > 0, "the NAO model has capsules");

    // Force references: one per segment at its start, the plan's numbers.
    assert_eq!(force.len(), plan.segments.len());
    for (m, s) in force.iter().zip(&plan.segments) {
        assert_eq!(m.log_time, (plan.nodes[s.from].t * 1e9).round() as u64);
        assert_eq!(m.json["reference"].as_f64(), Some(s.force_reference));
        assert_eq!(m.json["exact"].as_f64(), Some(s.force_exact));
        assert_eq!(m.json["paper"].as_f64(), Some(s.force_paper));
        assert_eq!(m.json["from"].as_u64(), Some(s.from as u64));
    }

    // Determinism: a second run gives the same bytes; the library call on
    // the loaded plan gives them too (the plan file round-trips exactly).
    let (_, again) = plan_exp1(dir.path(), "again.mcap");
    assert!(std::fs::read(&again).unwrap() == bytes, "two runs differ");
    assert!(viewer::plan_mcap_bytes(&plan, &robot).unwrap() == bytes);
    // No temporary files left behind.
    let names: BTreeSet<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        BTreeSet::from([
            "exp1.plan.json".into(),
            "exp1.mcap".into(),
            "again.mcap".into()
        ])
    );
}

fn committed_plan() -> Plan {
    Plan::load(&root().join("plans/exp1_horizontal.plan.json")).unwrap()
}

#[test]
fn bad_plans_are_rejected_with_the_item_named() {
    let robot = robot();
    let dir = crate::support::tempdir().unwrap();
    let out = dir.path().join("bad.mcap");

    let mut p = committed_plan();
    p.joints[3] = "LKnee".into();
    match viewer::write_plan_mcap(&p, &robot, &out) {
        Err(e @ Error::Joint { index: 3, .. }) => assert!(e.to_string().contains("LKnee")),
        other => panic!("{other:?}"),
    }

    let mut p = committed_plan();
    p.nodes[5].t = p.nodes[4].t - 0.01;
    match viewer::write_plan_mcap(&p, &robot, &out) {
        Err(
            e @ Error::Node {
                node: 6,
                field: "t",
                ..
            },
        ) => {
            assert!(e.to_string().starts_with("node 6: t:"), "{e}")
        }
        other => panic!("{other:?}"),
    }

    let mut p = committed_plan();
    p.nodes[2].q[0] = f64::NAN;
    assert!(matches!(
        viewer::write_plan_mcap(&p, &robot, &out),
        Err(Error::Node {
            node: 3,
            field: "q",
            ..
        })
    ));

    let mut p = committed_plan();
    p.nodes.clear();
    assert!(matches!(
        viewer::write_plan_mcap(&p, &robot, &out),
        Err(Error::Empty)
    ));

    // Nothing written for any of them.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn frames_subdivide_each_segment_at_30_hz() {
    // Segment durations 0.1 s → ⌈3⌉ = 3 frames per segment (not 4 from the
    // floating-point 3.0000000000000004); 0.05 s → 2; 0 s → the node only.
    let mut p = committed_plan();
    p.nodes.truncate(4);
    p.segments.truncate(3);
    p.nodes[0].t = 0.0;
    p.nodes[1].t = 0.1;
    p.nodes[2].t = 0.15;
    p.nodes[3].t = 0.15;
    let f = viewer::frames(&p).unwrap();
    let nodes: Vec<Option<usize>> = f.iter().map(|f| f.node).collect();
    assert_eq!(
        nodes,
        [Some(0), None, None, Some(1), None, Some(2), Some(3)]
    );
    // t = 0.1/3 is a third of the way from q0 to q1.
    assert!((f[1].t - 0.1 / 3.0).abs() < 1e-15);
    for j in 0..p.joints.len() {
        let e = p.nodes[0].q[j] + (p.nodes[1].q[j] - p.nodes[0].q[j]) / 3.0;
        assert!((f[1].q[j] - e).abs() < 1e-15);
    }
    // The MCAP has exactly these frames.
    let bytes = viewer::plan_mcap_bytes(&p, &robot()).unwrap();
    let tf = read_messages(&bytes)
        .into_iter()
        .filter(|m| m.topic == "/tf")
        .count();
    assert_eq!(tf, 7);
}

/// Every message of `bytes` conforms to the schema embedded beside it.
fn all_conform(bytes: &[u8], msgs: &[Msg]) {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let schemas: BTreeMap<String, Value> = summary
        .schemas
        .values()
        .map(|s| (s.name.clone(), serde_json::from_slice(&s.data).unwrap()))
        .collect();
    for m in msgs {
        assert_eq!(schemas[&m.schema]["title"], m.schema.as_str());
        conforms(&m.json, &schemas[&m.schema], &m.topic);
    }
}

#[test]
fn the_run_log_plays_back_in_3d() {
    let bytes = crate::support::cli::run_log("exp3_lift_vertical.plan.json");
    let msgs = read_messages(&bytes);
    all_conform(&bytes, &msgs);
    let by_topic = |t: &str| msgs.iter().filter(|m| m.topic == t).collect::<Vec<_>>();
    let (tf, scene, forces) = (
        by_topic("/tf"),
        by_topic("/scene"),
        by_topic("/pads/forces"),
    );
    let (measured, truth) = (by_topic("/joints/measured"), by_topic("/truth"));
    let pads = [by_topic("/pads/left"), by_topic("/pads/right")];
    assert_eq!(tf[0].schema, "foxglove.FrameTransforms");
    assert_eq!(scene[0].schema, "foxglove.SceneUpdate");
    assert_eq!(forces[0].schema, "foxglove.SceneUpdate");
    // One frame set and one force update per control period.
    assert!(measured.len() > 300, "{} periods", measured.len());
    assert_eq!(tf.len(), measured.len());
    assert_eq!(forces.len(), measured.len());

    // The scene: once, at t = 0, every drawn link and the box.
    let robot = robot();
    let links = viewer::drawn_links(&robot);
    assert_eq!(scene.len(), 1);
    assert_eq!(scene[0].log_time, 0);
    let ids: BTreeSet<&str> = scene[0].json["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    for &l in &links {
        assert!(ids.contains(robot.tree.links[l].name.as_str()));
    }
    assert!(ids.contains("box"));

    // Every period: every drawn link but the base, both pads and the box.
    for m in &tf {
        let children: BTreeSet<&str> = m.json["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["child_frame_id"].as_str().unwrap())
            .collect();
        assert_eq!(children.len(), links.len() - 1 + 3, "at {} ns", m.log_time);
        for f in ["l_pad_frame", "r_pad_frame", "box", "LForeArm", "RForeArm"] {
            assert!(children.contains(f), "{f} at {} ns", m.log_time);
        }
    }
    // At a period mid-run the links are the forward kinematics of the
    // measured joints, and the box is the simulator's.
    let k = tf.len() / 2;
    assert_eq!(measured[k].log_time, tf[k].log_time);
    let q: Vec<f64> = measured[k].json["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut ws = robot.workspace();
    robot.fk(&q, &mut ws).unwrap();
    for &l in links.iter().filter(|&&l| l != robot.kin.base) {
        let name = &robot.tree.links[l].name;
        let d = iso_diff(
            &iso(transform(&tf[k].json, name)),
            &robot.link_pose(&ws, l).unwrap(),
        );
        assert!(d < 1e-12, "{name}: {d:e}");
    }
    let tr = truth.iter().find(|m| m.log_time == tf[k].log_time).unwrap();
    let b = transform(&tf[k].json, "box");
    for axis in ["x", "y", "z"] {
        assert_eq!(b["translation"][axis], tr.json["box_position"][axis]);
        assert_eq!(b["rotation"][axis], tr.json["box_orientation"][axis]);
    }

    // Force arrows: at the measured CoP along the pad normal, 0.01 m/N.
    let mut arrows = 0;
    for (i, m) in forces.iter().enumerate() {
        let entities = m.json["entities"].as_array().unwrap();
        assert_eq!(entities.len(), 2);
        for (side, e) in entities.iter().enumerate() {
            assert_eq!(e["frame_id"], ["l_pad_frame", "r_pad_frame"][side]);
            let p = &pads[side][i].json;
            assert_eq!(pads[side][i].log_time, m.log_time);
            let a = e["arrows"].as_array().unwrap();
            if p["in_contact"] == true {
                assert_eq!(a.len(), 1);
                let pose = iso(&serde_json::json!({
                    "translation": a[0]["pose"]["position"],
                    "rotation": a[0]["pose"]["orientation"],
                }));
                assert_eq!(pose.translation.x, p["cop"]["x"].as_f64().unwrap());
                assert_eq!(pose.translation.y, p["cop"]["y"].as_f64().unwrap());
                let dir = pose.rotation * nalgebra::Vector3::x();
                assert!((dir - nalgebra::Vector3::z()).amax() < 1e-12, "{dir}");
                let f = p["force"].as_f64().unwrap();
                assert!((a[0]["shaft_length"].as_f64().unwrap() - 0.01 * f).abs() < 1e-15);
                arrows += 1;
            } else {
                assert!(a.is_empty());
            }
        }
    }
    assert!(arrows > 300, "{arrows} arrows");
}

#[test]
fn a_run_log_that_cannot_be_created_names_its_path_once() {
    let dir = crate::support::tempdir().unwrap();
    let file = dir.path().join("not-a-directory");
    std::fs::write(&file, "x").unwrap();
    let e = padgrip::exec::log::RunLog::create(&file.join("run.mcap"))
        .err()
        .expect("a file as the parent directory is refused")
        .to_string();
    assert!(e.starts_with("run log "), "{e}");
    assert_eq!(e.matches("run.mcap").count(), 1, "{e}");
    // Nothing was created beside the file.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
