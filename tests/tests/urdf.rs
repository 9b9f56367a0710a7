//! `newheel urdf` as a user runs it: the shipped descriptions as URDF that
//! urdf-rs and (when installed) urdfdom's `check_urdf` accept, the live
//! configuration of a running robot, and clear errors.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use newheel_core::model::RobotModel;
use newheel_formats::description::RobotDescription;
use newheel_formats::urdf::{
    BASE_LINK, MOUNT_HEIGHT_PER_RADIUS, UrdfError, from_urdf, from_urdf_str, load_urdf, to_urdf,
    to_urdf_string,
};
use newheel_tests::net::{Hub, online, spawn_body, spawn_wheel, wait_status};
use newheel_tests::{bin, robot_file, run};
use urdf_rs::{JointType, Vec3};

const EXAMPLES: [&str; 3] = ["square4", "triangle3", "asym5"];

fn example(name: &str) -> RobotModel {
    RobotDescription::load_model(&robot_file(name)).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

fn chain(e: UrdfError) -> String {
    format!("{:#}", anyhow::Error::new(e))
}

/// `newheel urdf --robot <example>`'s stdout.
fn urdf_of(name: &str) -> String {
    let file = robot_file(name);
    let out = run("newheel", &["urdf", "--robot", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "newheel urdf --robot {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 URDF")
}

/// The `check_urdf` binary, if it is on PATH.
fn check_urdf() -> Option<PathBuf> {
    let out = Command::new("sh")
        .args(["-c", "command -v check_urdf"])
        .output()
        .ok()?;
    let path = String::from_utf8(out.stdout).ok()?;
    let path = path.trim();
    (out.status.success() && !path.is_empty()).then(|| PathBuf::from(path))
}

/// Runs `check_urdf` on `text` (written to a temporary file), or prints a
/// note when it is not installed.
fn assert_check_urdf_accepts(name: &str, text: &str) {
    let Some(tool) = check_urdf() else {
        eprintln!(
            "note: check_urdf is not installed (Debian: apt-get install liburdfdom-tools); \
             skipping urdfdom's check of {name}"
        );
        return;
    };
    // One folder per check: the tests run in parallel.
    let dir =
        std::env::temp_dir().join(format!("newheel-check-urdf-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{name}.urdf"));
    std::fs::write(&file, text).unwrap();
    let out = Command::new(&tool).arg(&file).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("Successfully Parsed XML"),
        "check_urdf refused {name}:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("check_urdf accepted {name}");
    let _ = std::fs::remove_file(&file);
    let _ = std::fs::remove_dir(&dir);
}

#[test]
fn every_example_is_urdf_with_its_wheels_at_their_mounts() {
    for name in EXAMPLES {
        let text = urdf_of(name);
        let robot = urdf_rs::read_from_string(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let desc = RobotDescription::load(&robot_file(name)).unwrap();
        let n = desc.wheels.len();
        assert_eq!(robot.name, desc.id, "{name}");
        assert_eq!(robot.links.len(), 1 + 2 * n, "{name}");
        assert_eq!(robot.joints.len(), 2 * n, "{name}");
        assert!(robot.links.iter().any(|l| l.name == "base_link"), "{name}");
        for w in &desc.wheels {
            let link = |s: &str| {
                robot
                    .links
                    .iter()
                    .any(|l| l.name == format!("{}_{s}", w.id))
            };
            assert!(link("steer_link") && link("wheel_link"), "{name} {}", w.id);
            let joint = |s: &str| {
                robot
                    .joints
                    .iter()
                    .find(|j| j.name == format!("{}_{s}", w.id))
                    .unwrap_or_else(|| panic!("{name}: no {}_{s}", w.id))
            };
            let steer = joint("steer_joint");
            assert_eq!(steer.parent.link, "base_link");
            assert_eq!(steer.child.link, format!("{}_steer_link", w.id));
            let [x, y, z] = *steer.origin.xyz;
            assert!(
                (x - w.x).abs() < 1e-9 && (y - w.y).abs() < 1e-9 && z == 0.0,
                "{name} {}: origin {x} {y} {z}",
                w.id
            );
            assert!(
                (steer.origin.rpy[2] - w.yaw).abs() < 1e-9,
                "{name} {}",
                w.id
            );
            assert_eq!(*steer.axis.xyz, [0.0, 0.0, 1.0]);
            let drive = joint("drive_joint");
            assert_eq!(drive.parent.link, format!("{}_steer_link", w.id));
            assert_eq!(drive.child.link, format!("{}_wheel_link", w.id));
            assert_eq!(*drive.axis.xyz, [0.0, 1.0, 0.0]);
            if let Some([lo, hi]) = w.steer_limits {
                assert_eq!(steer.joint_type, JointType::Revolute);
                assert_eq!((steer.limit.lower, steer.limit.upper), (lo, hi));
            } else {
                assert_eq!(steer.joint_type, JointType::Continuous);
            }
        }
        // And back: the same wheels.
        let model = newheel_formats::urdf::from_urdf(&robot).unwrap();
        assert_eq!(model.len(), n, "{name}");
        assert_check_urdf_accepts(name, &text);
    }
}

#[test]
fn exactly_one_source_and_local_errors_exit_2() {
    let square = robot_file("square4");
    for args in [
        vec!["urdf"],
        vec!["urdf", "r1", "--robot", square.to_str().unwrap()],
        vec!["urdf", "--robot", "/nonexistent/robot.toml"],
    ] {
        let out = run("newheel", &args);
        assert_eq!(out.status.code(), Some(2), "newheel {args:?}");
        assert!(out.stdout.is_empty(), "newheel {args:?}");
        assert!(!out.stderr.is_empty(), "newheel {args:?}");
    }
    let out = run("newheel", &["urdf", "--robot", "/nonexistent/robot.toml"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("cannot read /nonexistent/robot.toml"),
        "{stderr}"
    );
}

async fn newheel(hub: &Hub, args: &[&str]) -> std::process::Output {
    let mut cmd = tokio::process::Command::new(bin("newheel"));
    cmd.args(args)
        .args(["-e", &hub.endpoint])
        .kill_on_drop(true);
    tokio::time::timeout(Duration::from_secs(60), cmd.output())
        .await
        .unwrap_or_else(|_| panic!("newheel {args:?} hung"))
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_live_configuration_of_a_running_robot() {
    let hub = Hub::start().await;
    let body = spawn_body(&hub, "ru").await;
    let mounts = [
        ("f", 0.35, 0.0, 0.0),
        ("l", -0.2, 0.3, 0.5),
        ("r", -0.2, -0.3, 0.0),
    ];
    let mut wheels = Vec::new();
    for (id, x, y, yaw) in mounts {
        wheels.push(spawn_wheel(&hub, id, "ru", (x, y, yaw)).await);
    }
    wait_status(&hub.session, "ru", "3 wheels", |st| online(st).len() == 3).await;

    let out = newheel(&hub, &["urdf", "ru"]).await;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.starts_with("<!-- newheel urdf: the live configuration of robot ru"),
        "{stdout}"
    );
    let robot = urdf_rs::read_from_string(&stdout).unwrap();
    assert_eq!(robot.name, "ru");
    assert_eq!((robot.links.len(), robot.joints.len()), (7, 6));
    for (id, x, y, yaw) in mounts {
        let steer = robot
            .joints
            .iter()
            .find(|j| j.name == format!("{id}_steer_joint"))
            .unwrap();
        assert_eq!(*steer.origin.xyz, [x, y, 0.0], "{id}");
        assert_eq!(steer.origin.rpy[2], yaw, "{id}");
    }
    assert_check_urdf_accepts("live", &stdout);

    // A robot nobody runs: exit status 1 and a clear message.
    let out = newheel(&hub, &["urdf", "nobody", "--timeout", "0.5"]).await;
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no status from robot nobody"), "{stderr}");
    for w in wheels {
        w.stop().await;
    }
    body.stop().await;
}

// The library's conventions and errors (newheel_formats::urdf).

#[test]
fn structure_follows_the_convention() {
    let m = example("asym5");
    let u = to_urdf(&m).unwrap();
    assert_eq!(u.name, "r5");
    assert_eq!(u.links.len(), 1 + 2 * m.len());
    assert_eq!(u.joints.len(), 2 * m.len());
    assert_eq!(u.links[0].name, BASE_LINK);
    let r_max = 0.12;
    let ground = -MOUNT_HEIGHT_PER_RADIUS * r_max;
    for w in m.wheels() {
        let id = w.id.as_str();
        let steer = u
            .joints
            .iter()
            .find(|j| j.name == format!("{id}_steer_joint"))
            .unwrap();
        let drive = u
            .joints
            .iter()
            .find(|j| j.name == format!("{id}_drive_joint"))
            .unwrap();
        assert_eq!(steer.parent.link, "base_link");
        assert_eq!(steer.child.link, format!("{id}_steer_link"));
        assert_eq!(drive.parent.link, format!("{id}_steer_link"));
        assert_eq!(drive.child.link, format!("{id}_wheel_link"));
        assert_eq!(*steer.origin.xyz, [w.mount.x, w.mount.y, 0.0]);
        assert_eq!(*steer.origin.rpy, [0.0, 0.0, w.mount.yaw]);
        let expected = if w.limits.steer_limits.is_some() {
            JointType::Revolute
        } else {
            JointType::Continuous
        };
        assert_eq!(steer.joint_type, expected, "{id}");
        assert_eq!(drive.joint_type, JointType::Continuous);
        // Every wheel touches the ground, whatever its radius.
        assert!(close(drive.origin.xyz[2] - w.limits.radius, ground), "{id}");
        assert!(close(
            drive.limit.velocity * w.limits.radius,
            w.limits.max_speed
        ));
    }
    let limited = u
        .joints
        .iter()
        .find(|j| j.name == "rear_left_steer_joint")
        .unwrap();
    assert_eq!((limited.limit.lower, limited.limit.upper), (-2.0, 2.0));
}

#[test]
fn inertias_are_physically_valid() {
    for name in EXAMPLES {
        for link in to_urdf(&example(name)).unwrap().links {
            let i = &link.inertial.inertia;
            let (a, b, c) = (i.ixx, i.iyy, i.izz);
            assert!(link.inertial.mass.value > 0.0, "{name} {}", link.name);
            assert!(a > 0.0 && b > 0.0 && c > 0.0, "{name} {}", link.name);
            assert!(
                a + b >= c && b + c >= a && a + c >= b,
                "{name} {}",
                link.name
            );
        }
    }
}

#[test]
fn single_wheel_and_passive_caster_round_trip() {
    let text =
        "id = \"one\"\n[[wheels]]\nid = \"c\"\nx = 0.0\ny = 0.0\nradius = 0.05\npassive = true\n";
    let m = RobotDescription::parse(text, "mem")
        .unwrap()
        .to_model("mem")
        .unwrap();
    let u = to_urdf(&m).unwrap();
    assert!(u.links[0].inertial.inertia.izz > 0.0);
    assert!(u.joints.iter().all(|j| j.limit.effort == 0.0));
    let back = from_urdf(&u).unwrap();
    assert!(back.wheels()[0].limits.passive);
    assert_eq!(back.wheels()[0].limits.radius, 0.05);
}

#[test]
fn a_leading_xml_comment_is_accepted() {
    let text = to_urdf_string(&example("triangle3")).unwrap();
    let commented = format!("<!-- exported by newheel -->\n{text}");
    assert_eq!(from_urdf_str(&commented).unwrap().len(), 3);
}

#[test]
fn errors_name_what_is_missing_or_wrong() {
    let good = to_urdf(&example("square4")).unwrap();

    let mut u = good.clone();
    u.joints.retain(|j| j.name != "w2_drive_joint");
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(e.contains("no joint named w2_drive_joint"), "{e}");

    let mut u = good.clone();
    u.links.retain(|l| l.name != "base_link");
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(e.contains("no link named base_link"), "{e}");

    let mut u = good.clone();
    u.joints
        .iter_mut()
        .for_each(|j| j.name = j.name.replace("_steer_joint", "_yaw"));
    assert!(matches!(from_urdf(&u), Err(UrdfError::NoWheels)));

    let mut u = good.clone();
    u.name = "r/1".to_owned();
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(e.contains("robot name \"r/1\"") && e.contains('/'), "{e}");

    let mut u = good.clone();
    u.joints[0].axis.xyz = Vec3([1.0, 0.0, 0.0]);
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(e.contains("joint w1_steer_joint: axis"), "{e}");

    let mut u = good.clone();
    u.joints[1].joint_type = JointType::Fixed;
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(
        e.contains("joint w1_drive_joint: type fixed, expected continuous"),
        "{e}"
    );

    let mut u = good.clone();
    u.joints[1].limit.velocity = 0.0;
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(
        e.contains("joint w1_drive_joint: limit velocity = 0"),
        "{e}"
    );

    let mut u = good.clone();
    u.links[0].inertial.mass.value = 0.0;
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(e.contains("link base_link: mass 0 kg"), "{e}");

    let mut u = good.clone();
    for l in &mut u.links {
        if l.name == "w3_wheel_link" {
            l.visual.clear();
            l.collision.clear();
        }
    }
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(
        e.contains("no cylinder collision or visual in link w3_wheel_link"),
        "{e}"
    );

    let mut u = good.clone();
    u.joints[2].origin.xyz = Vec3([0.3, 0.3, 0.0]);
    let e = chain(from_urdf(&u).unwrap_err());
    assert!(
        e.contains("inconsistent robot model") && e.contains("one spot"),
        "{e}"
    );

    let e = chain(from_urdf_str("<robot name=\"x\"><link></robot>").unwrap_err());
    assert!(e.starts_with("not a valid URDF document"), "{e}");

    let e = chain(load_urdf(Path::new("/nonexistent/robot.urdf")).unwrap_err());
    assert!(e.starts_with("cannot read /nonexistent/robot.urdf"), "{e}");
}

#[test]
fn load_urdf_names_the_file() {
    let dir = std::env::temp_dir().join(format!("newheel-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.urdf");
    std::fs::write(&good, to_urdf_string(&example("square4")).unwrap()).unwrap();
    assert_eq!(load_urdf(&good).unwrap().len(), 4);
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"r1\"/>").unwrap();
    let e = chain(load_urdf(&bad).unwrap_err());
    assert!(e.starts_with(&format!("{}: ", bad.display())), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
