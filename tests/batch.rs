//! Many views from one process (`ashray render --orbit/--views/--camera all`): the
//! images equal those of separate runs, transforms.json follows the NeRF conventions,
//! shards split a job exactly, and a killed run resumes with only the missing views.
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn ashray() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ashray"))
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{cmd:?} failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn pixels(p: &Path) -> image::RgbImage {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8()
}

/// The files of `dir` ending in `ext`, sorted.
fn files(dir: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(ext))
        .collect();
    v.sort();
    v
}

/// The view indices of a --log file's lines that rendered (no error).
fn logged_views(p: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(p).unwrap_or_default();
    text.lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v.get("error").is_none())
        .map(|v| v["view"].as_u64().unwrap())
        .collect()
}

/// One view of an orbit, rendered alone in a new process from the pose its
/// transforms.json gives (read back with --views), is the very image the orbit run
/// wrote: the upload shared between views changes nothing, and the written pose is
/// the rendered one. On the GPU and on the CPU.
#[test]
fn an_orbit_view_equals_its_pose_rendered_alone() {
    for backend in [&[][..], &["--cpu"][..]] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        run(ashray()
            .args([
                "render",
                "builtin:spheres",
                "--orbit",
                "3",
                "--elevation",
                "10,35",
            ])
            .args(["--width", "48", "--height", "36", "--spp", "2"])
            .args(backend)
            .arg("-o")
            .arg(d.join("orbit/v_##.png"))
            .arg("--transforms")
            .arg(d.join("orbit/transforms.json")));
        assert_eq!(
            files(&d.join("orbit"), ".png"),
            ["v_00.png", "v_01.png", "v_02.png", "v_03.png", "v_04.png", "v_05.png"]
        );
        let t: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("orbit/transforms.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(t["frames"].as_array().unwrap().len(), 6);
        // View 4 alone, its pose from the transforms file.
        let frame = &t["frames"][4];
        assert_eq!(frame["file_path"], "v_04.png");
        let one = serde_json::json!({
            "fl_y": t["fl_y"], "h": t["h"], "w": t["w"],
            "frames": [{"transform_matrix": frame["transform_matrix"]}],
        });
        std::fs::write(d.join("one.json"), one.to_string()).unwrap();
        run(ashray()
            .args([
                "render",
                "builtin:spheres",
                "--width",
                "48",
                "--height",
                "36",
                "--spp",
                "2",
            ])
            .args(backend)
            .arg("--views")
            .arg(d.join("one.json"))
            .arg("-o")
            .arg(d.join("alone_#.png")));
        let (a, b) = (
            pixels(&d.join("orbit/v_04.png")),
            pixels(&d.join("alone_0.png")),
        );
        // The pose went through f64 text and back: allow the last bit of the camera,
        // not a different image.
        let differ = a
            .pixels()
            .zip(b.pixels())
            .filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| x.abs_diff(y) > 1))
            .count();
        assert!(differ <= 2, "{backend:?}: {differ} pixels differ");
        // And the views do differ from each other.
        assert_ne!(a, pixels(&d.join("orbit/v_01.png")));
    }
}

/// Writes a glTF scene of two small emissive octahedra (red and green) on black, off
/// the centre of their joint bounds, with no camera and no other light.
fn two_markers(dir: &Path) -> (PathBuf, [[f64; 3]; 2]) {
    let centres = [[0.7, 0.25, -0.3], [-0.5, -0.2, 0.45]];
    let r = 0.06f32;
    let mut bytes: Vec<u8> = Vec::new();
    for c in centres {
        for (axis, sign) in [
            (0, 1.0),
            (0, -1.0),
            (1, 1.0),
            (1, -1.0),
            (2, 1.0),
            (2, -1.0),
        ] {
            let mut p = [c[0] as f32, c[1] as f32, c[2] as f32];
            p[axis] += sign * r;
            for x in p {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    let idx: [u16; 24] = [
        0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5,
    ];
    let index_offset = bytes.len();
    for i in idx {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join("markers.bin"), &bytes).unwrap();
    let mut accessors = Vec::new();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    for (k, c) in centres.iter().enumerate() {
        let lo: Vec<f64> = c.iter().map(|x| x - r as f64).collect();
        let hi: Vec<f64> = c.iter().map(|x| x + r as f64).collect();
        accessors.push(
            serde_json::json!({"bufferView": 0, "byteOffset": 72 * k, "componentType": 5126,
            "count": 6, "type": "VEC3", "min": lo, "max": hi}),
        );
        meshes.push(serde_json::json!({"primitives": [{"attributes": {"POSITION": k}, "indices": 2, "material": k}]}));
        nodes.push(serde_json::json!({"mesh": k}));
    }
    accessors.push(
        serde_json::json!({"bufferView": 1, "componentType": 5123, "count": 24, "type": "SCALAR"}),
    );
    let gltf = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "markers.bin", "byteLength": bytes.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": index_offset},
            {"buffer": 0, "byteOffset": index_offset, "byteLength": 48}
        ],
        "accessors": accessors,
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}, "emissiveFactor": [1, 0, 0], "doubleSided": true},
            {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}, "emissiveFactor": [0, 1, 0], "doubleSided": true}
        ],
        "meshes": meshes,
        "nodes": nodes,
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0
    });
    let path = dir.join("markers.gltf");
    std::fs::write(&path, gltf.to_string()).unwrap();
    (path, centres)
}

/// The pixel a scene point `c` projects to in frame `fr` of transforms.json `t`:
/// through the inverse of `transform_matrix` (camera-to-world, 4 rows, OpenGL axes) and
/// the pinhole intrinsics (`fl_x`, `fl_y`, `cx`, `cy`, image y down).
fn project(t: &serde_json::Value, fr: &serde_json::Value, c: [f64; 3]) -> (f64, f64) {
    let f = |k: &str| t[k].as_f64().unwrap();
    let rows: Vec<Vec<f64>> = serde_json::from_value(fr["transform_matrix"].clone()).unwrap();
    let m = glam::DMat4::from_cols_array_2d(&std::array::from_fn(|i| {
        std::array::from_fn(|j| rows[i][j])
    }))
    .transpose();
    let p = m.inverse().transform_point3(glam::DVec3::from(c));
    assert!(p.z < 0.0, "the point is behind the camera: {p}");
    (
        f("cx") + f("fl_x") * p.x / -p.z,
        f("cy") - f("fl_y") * p.y / -p.z,
    )
}

/// The centroid of marker `k`'s pixels (marker 0 red, marker 1 green: its channel
/// bright, the other dark), pixel centres at half-integers; `None` when fewer than 4
/// pixels show it.
fn marker_centroid(img: &image::RgbImage, k: usize) -> Option<(f64, f64)> {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y, px) in img.enumerate_pixels() {
        let (on, off) = if k == 0 {
            (px[0], px[1])
        } else {
            (px[1], px[0])
        };
        if on > 128 && off < 64 {
            sx += x as f64 + 0.5;
            sy += y as f64 + 0.5;
            n += 1.0;
        }
    }
    (n >= 4.0).then(|| (sx / n, sy / n))
}

/// The conventions of transforms.json end to end: each marker's centre, taken through
/// the inverse of `transform_matrix` (camera-to-world, OpenGL axes) and the pinhole
/// intrinsics (`fl_x`, `fl_y`, `cx`, `cy`, image y down), lands on the centroid of the
/// marker's pixels in every orbit view. A transposed matrix, a flipped axis or a wrong
/// focal length moves it by many pixels.
#[test]
fn transforms_json_projects_scene_points_onto_their_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (scene, centres) = two_markers(d);
    run(ashray()
        .arg("render")
        .arg(&scene)
        .args(["--orbit", "5", "--elevation", "-25,40", "--fov", "50"])
        .args(["--width", "160", "--height", "120", "--spp", "1", "--cpu"])
        .arg("-o")
        .arg(d.join("out/m_###.png"))
        .arg("--transforms")
        .arg(d.join("out/transforms.json")));
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/transforms.json")).unwrap())
            .unwrap();
    let f = |k: &str| t[k].as_f64().unwrap();
    let fl_x = f("fl_x");
    assert_eq!((t["w"].as_u64(), t["h"].as_u64()), (Some(160), Some(120)));
    // camera_angle_x is the horizontal field of view of the same pinhole.
    assert!((2.0 * (0.5 * 160.0 / fl_x).atan() - f("camera_angle_x")).abs() < 1e-9);
    let frames = t["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 10);
    for fr in frames {
        let img = pixels(&d.join("out").join(fr["file_path"].as_str().unwrap()));
        for (k, c) in centres.iter().enumerate() {
            let want = project(&t, fr, *c);
            let got = marker_centroid(&img, k)
                .unwrap_or_else(|| panic!("{}: marker {k} not seen", fr["file_path"]));
            let err = ((got.0 - want.0).powi(2) + (got.1 - want.1).powi(2)).sqrt();
            assert!(
                err < 1.0,
                "{}: marker {k} at {got:?}, projected to {want:?} ({err:.2} px)",
                fr["file_path"]
            );
        }
    }
}

/// N shards run as separate processes render every view exactly once, and their
/// images are those of the unsharded run.
#[test]
fn shards_render_every_view_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let common = |c: &mut Command| {
        c.args([
            "render",
            "builtin:icosphere",
            "--orbit",
            "7",
            "--width",
            "24",
            "--height",
            "18",
        ])
        .args(["--spp", "1", "--cpu"]);
    };
    let mut all = ashray();
    common(&mut all);
    run(all.arg("-o").arg(d.join("all/#.png")));
    let mut seen = Vec::new();
    for i in 0..3 {
        let mut c = ashray();
        common(&mut c);
        let log = d.join(format!("shard{i}.jsonl"));
        run(c
            .arg("--shard")
            .arg(format!("{i}/3"))
            .arg("--log")
            .arg(&log)
            .arg("-o")
            .arg(d.join("sharded/#.png")));
        seen.extend(logged_views(&log));
    }
    seen.sort();
    assert_eq!(seen, (0..7).collect::<Vec<u64>>());
    assert_eq!(
        files(&d.join("sharded"), ".png"),
        files(&d.join("all"), ".png")
    );
    for name in files(&d.join("all"), ".png") {
        assert_eq!(
            pixels(&d.join("all").join(&name)),
            pixels(&d.join("sharded").join(&name)),
            "{name}"
        );
    }
    // The Slurm variables pick the same shard as --shard (ids from 1 here).
    let mut c = ashray();
    common(&mut c);
    let log = d.join("slurm.jsonl");
    run(c
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .arg("--log")
        .arg(&log)
        .arg("-o")
        .arg(d.join("slurm/#.png")));
    assert_eq!(logged_views(&log), [1, 4]);
}

/// A run killed with SIGKILL midway and started again with --skip-existing renders
/// only the views whose images are missing, and the set is then complete; no
/// half-written image is left by the kill (outputs are renamed into place whole).
#[test]
fn a_killed_run_resumes_with_only_the_missing_views() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let n = 12;
    let args = |c: &mut Command, log: &Path| {
        c.args(["render", "builtin:spheres", "--orbit", &n.to_string()])
            .args([
                "--width",
                "96",
                "--height",
                "72",
                "--spp",
                "4",
                "--cpu",
                "--skip-existing",
            ])
            .arg("--log")
            .arg(log)
            .arg("-o")
            .arg(d.join("out/#.png"));
    };
    let first_log = d.join("first.jsonl");
    let mut c = ashray();
    args(&mut c, &first_log);
    let mut child = c
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once three views are done (their log lines come after their renames).
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut lines = 0;
    let mut line = String::new();
    while lines < 3 {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "the run ended early");
        if line.contains("\"done\"") {
            lines += 1;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = files(&d.join("out"), ".png");
    assert!(before.len() >= 3 && before.len() < n, "{before:?}");
    // Whatever exists is a whole image, and nothing else is left in the folder.
    for f in &before {
        pixels(&d.join("out").join(f));
    }
    let mut left = files(&d.join("out"), "");
    left.retain(|f| f != "ashray-manifest.json");
    assert_eq!(left, before, "a temporary file was left");
    let second_log = d.join("second.jsonl");
    let mut c = ashray();
    args(&mut c, &second_log);
    let stderr = run(&mut c);
    assert!(stderr.contains("skipped"), "{stderr}");
    let rendered = logged_views(&second_log);
    assert_eq!(
        rendered.len(),
        n - before.len(),
        "{rendered:?} after {before:?}"
    );
    let after = files(&d.join("out"), ".png");
    assert_eq!(after.len(), n);
    for v in rendered {
        assert!(
            !before.contains(&format!("{v}.png")),
            "view {v} was rendered twice"
        );
    }
    // Resuming into the folder with other settings would mix images: refused, naming
    // what differs, and nothing is rendered.
    let out = ashray()
        .args(["render", "builtin:spheres", "--orbit", &n.to_string()])
        .args([
            "--width",
            "96",
            "--height",
            "72",
            "--spp",
            "8",
            "--cpu",
            "--skip-existing",
        ])
        .arg("-o")
        .arg(d.join("out/#.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("spp: 4 → 8") && stderr.contains("ashray-manifest.json"),
        "{stderr}"
    );
}

/// Bad many-view requests fail up front, naming the problem.
#[test]
fn bad_view_requests_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&[&str], &str); 5] = [
        (&["--orbit", "4", "-o", "same.png"], "put # (or {view}"),
        (
            &["--orbit", "4", "-o", "{camera}_#.png"],
            "unknown placeholder",
        ),
        (
            &["--orbit", "2", "--elevation", "90", "-o", "#.png"],
            "--elevation 90",
        ),
        (
            &["--orbit", "2", "--shard", "2/2", "-o", "#.png"],
            "--shard 2/2",
        ),
        (&["--views", "missing.json", "-o", "#.png"], "missing.json"),
    ];
    for (args, want) in cases {
        let out = ashray()
            .current_dir(d)
            .args([
                "render",
                "builtin:icosphere",
                "--cpu",
                "--width",
                "8",
                "--height",
                "8",
            ])
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}: exit 0");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(files(d, ".png").is_empty());
}

/// A job file of three tasks, one of them a missing file: the other two are rendered
/// (paths taken from the job file's folder, defaults merged into each task), the
/// failure is named, and the exit status says that a task failed. With --fail-fast
/// the task after the failure is not run. A typo in any task is found before the
/// first task renders.
#[test]
fn a_batch_job_renders_its_tasks_and_survives_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (markers, _) = two_markers(d);
    let job = serde_json::json!({
        "defaults": {"width": 20, "height": 16, "spp": 1, "cpu": true},
        "tasks": [
            {"scene": "builtin:icosphere", "orbit": 3, "output": "out/{scene}_#.png"},
            {"scene": "missing.glb", "output": "out/missing.png"},
            {"scene": markers.file_name().unwrap().to_str().unwrap(), "orbit": 2,
             "elevation": [10, 50], "output": "out/{scene}_##.png", "spp": 2}
        ]
    });
    std::fs::write(d.join("job.json"), job.to_string()).unwrap();
    // Started from another folder: the job's paths are its own folder's.
    let elsewhere = tempfile::tempdir().unwrap();
    let out = ashray()
        .current_dir(elsewhere.path())
        .arg("batch")
        .arg(d.join("job.json"))
        .arg("--json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("missing.glb"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        files(&d.join("out"), ".png"),
        [
            "icosphere_0.png",
            "icosphere_1.png",
            "icosphere_2.png",
            "markers_00.png",
            "markers_01.png",
            "markers_02.png",
            "markers_03.png"
        ]
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let tasks = summary["tasks"].as_array().unwrap();
    let ok: Vec<bool> = tasks.iter().map(|t| t["ok"].as_bool().unwrap()).collect();
    assert_eq!(ok, [true, false, true]);
    assert_eq!(tasks[2]["summary"]["rendered"], 4);
    assert_eq!(summary["failed"], 1);
    assert!(files(elsewhere.path(), "").is_empty());

    // The same job in TOML.
    std::fs::remove_dir_all(d.join("out")).unwrap();
    let toml = r#"
[defaults]
width = 20
height = 16
spp = 1
cpu = true

[[tasks]]
scene = "builtin:icosphere"
orbit = 3
output = "out/{scene}_#.png"
"#;
    std::fs::write(d.join("job.toml"), toml).unwrap();
    run(ashray().arg("batch").arg(d.join("job.toml")));
    assert_eq!(files(&d.join("out"), ".png").len(), 3);

    // --fail-fast: the third task is not run.
    std::fs::remove_dir_all(d.join("out")).unwrap();
    let out = ashray()
        .arg("batch")
        .arg(d.join("job.json"))
        .arg("--fail-fast")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(files(&d.join("out"), ".png").len(), 3);

    // A typo in the last task stops the job before anything renders.
    std::fs::remove_dir_all(d.join("out")).unwrap();
    let bad = serde_json::json!({"tasks": [
        {"scene": "builtin:icosphere", "output": "out/a.png", "cpu": true},
        {"scene": "builtin:icosphere", "output": "out/b.png", "spp-per-pixel": 4}
    ]});
    std::fs::write(d.join("bad.json"), bad.to_string()).unwrap();
    let out = ashray()
        .arg("batch")
        .arg(d.join("bad.json"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("task 1") && stderr.contains("spp-per-pixel"),
        "{stderr}"
    );
    assert!(!d.join("out").exists());
}

/// The two markers, with marker 0 animated: a LINEAR translation channel from 0 at
/// t = 1 s to −0.8 along X at t = 3 s.
fn animated_markers(dir: &Path) -> (PathBuf, [[f64; 3]; 2]) {
    let (path, centres) = two_markers(dir);
    let mut bytes = Vec::new();
    for t in [1.0f32, 3.0] {
        bytes.extend_from_slice(&t.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 0.0, -0.8, 0.0, 0.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(dir.join("anim.bin"), &bytes).unwrap();
    let mut g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    g["buffers"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"uri": "anim.bin", "byteLength": 32}));
    let views = g["bufferViews"].as_array_mut().unwrap();
    views.push(serde_json::json!({"buffer": 1, "byteOffset": 0, "byteLength": 8}));
    views.push(serde_json::json!({"buffer": 1, "byteOffset": 8, "byteLength": 24}));
    let acc = g["accessors"].as_array_mut().unwrap();
    acc.push(serde_json::json!({"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [1.0], "max": [3.0]}));
    acc.push(
        serde_json::json!({"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"}),
    );
    g["animations"] = serde_json::json!([{
        "samplers": [{"input": 3, "output": 4, "interpolation": "LINEAR"}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]
    }]);
    let path = dir.join("animated.gltf");
    std::fs::write(&path, g.to_string()).unwrap();
    (path, centres)
}

/// `d/view.json`: one fixed view of the markers, from +Z.
fn front_view(d: &Path) {
    std::fs::write(
        d.join("view.json"),
        r#"{"views": [{"eye": [0.1, 0.0, 3.0], "center": [0.1, 0.0, 0.0], "fov": 50}]}"#,
    )
    .unwrap();
}

/// glTF animation end to end: `--fps 2` over a clip from 1 s to 3 s gives frames 0..4
/// (# = the frame number) at 1, 1.5, … 3 s, and in each the animated marker is where
/// LINEAR interpolation puts it (its pixels' centroid against the projection through
/// transforms.json, whose frames carry the time); the still marker stays.
#[test]
fn animation_frames_show_the_interpolated_pose() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (scene, centres) = animated_markers(d);
    front_view(d);
    let stderr = run(ashray()
        .arg("render")
        .arg(&scene)
        .args([
            "--fps", "2", "--width", "160", "--height", "120", "--spp", "1", "--cpu",
        ])
        .arg("--views")
        .arg(d.join("view.json"))
        .arg("-o")
        .arg(d.join("anim/f_##.png"))
        .arg("--transforms")
        .arg(d.join("anim/transforms.json")));
    assert!(!stderr.contains("rest pose"), "{stderr}");
    assert_eq!(
        files(&d.join("anim"), ".png"),
        ["f_00.png", "f_01.png", "f_02.png", "f_03.png", "f_04.png"]
    );
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("anim/transforms.json")).unwrap())
            .unwrap();
    for (k, fr) in t["frames"].as_array().unwrap().iter().enumerate() {
        let time = fr["time"].as_f64().unwrap();
        assert!((time - (1.0 + 0.5 * k as f64)).abs() < 1e-6, "{time}");
        let img = pixels(&d.join("anim").join(fr["file_path"].as_str().unwrap()));
        let shift = -0.8 * (time - 1.0) / 2.0;
        for (marker, c) in centres.iter().enumerate() {
            let c = if marker == 0 {
                [c[0] + shift, c[1], c[2]]
            } else {
                *c
            };
            let want = project(&t, fr, c);
            let got = marker_centroid(&img, marker)
                .unwrap_or_else(|| panic!("frame {k}: marker {marker} not seen"));
            let err = ((got.0 - want.0).powi(2) + (got.1 - want.1).powi(2)).sqrt();
            assert!(
                err < 1.0,
                "frame {k}: marker {marker} {err:.2} px from {want:?}"
            );
        }
    }
    // Without a frame option the file renders in its rest pose, and says so.
    let stderr = run(ashray()
        .arg("render")
        .arg(&scene)
        .args([
            "--width", "16", "--height", "12", "--spp", "1", "--cpu", "-o",
        ])
        .arg(d.join("rest.png")));
    assert!(stderr.contains("rest pose"), "{stderr}");
    // A file without animations refuses the frame options.
    let (still, _) = two_markers(d);
    let out = ashray()
        .arg("render")
        .arg(&still)
        .args(["--fps", "24", "--cpu", "-o"])
        .arg(d.join("x_#.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("has none"),
        "{stderr}"
    );
}

/// After the first frame only the animated marker's placement moves: each later frame
/// refits the top-level BVH and updates the device's buffers in place (the summary
/// counts them), and every refitted frame is the very image of that time rendered
/// alone, flattened and uploaded anew (metric: identical PNG pixels). GPU path.
#[test]
fn refitted_animation_frames_equal_frames_built_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (scene, _) = animated_markers(d);
    front_view(d);
    let common = |cmd: &mut Command| {
        cmd.arg("render")
            .arg(&scene)
            .args(["--width", "96", "--height", "72", "--spp", "2", "--json"])
            .arg("--views")
            .arg(d.join("view.json"));
    };
    let mut cmd = ashray();
    common(&mut cmd);
    let out = cmd
        .args(["--fps", "2", "-o"])
        .arg(d.join("run/f_#.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["rendered"], 5, "{summary}");
    assert_eq!(summary["frames_built"], 1, "{summary}");
    assert_eq!(summary["frames_refitted"], 4, "{summary}");
    for (k, t) in ["1.5", "2.5", "3"].iter().enumerate() {
        let frame = [1, 3, 4][k];
        let mut cmd = ashray();
        common(&mut cmd);
        let out = cmd
            .args(["--times", t, "-o"])
            .arg(d.join(format!("alone_{frame}.png")))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let alone: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(alone["frames_built"], 1, "{alone}");
        let a = pixels(&d.join(format!("run/f_{frame}.png")));
        let b = pixels(&d.join(format!("alone_{frame}.png")));
        let differing = a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count();
        assert_eq!(
            differing, 0,
            "frame {frame} (t = {t} s): {differing} pixels differ"
        );
    }
    // The frames do show motion.
    assert_ne!(
        pixels(&d.join("run/f_0.png")),
        pixels(&d.join("run/f_4.png"))
    );

    // A real model with textures: CesiumMilkTruck's wheels turn (rotation channels
    // under a parent node). Later frames reuse the first frame's decoded textures and
    // refit; frame 6 of each of two orbit views (t = 0.25 s at 24 fps) equals that
    // time rendered alone, byte for byte. (At this size the turned wheels look alike:
    // the motion itself is shown by the markers above.)
    let truck = ashray::sample_models::path("gltf/CesiumMilkTruck/glTF-Binary/CesiumMilkTruck.glb");
    let truck_run = |frames: &[&str], out: &str| -> serde_json::Value {
        let out = ashray()
            .arg("render")
            .arg(&truck)
            .args([
                "--orbit", "2", "--width", "64", "--height", "48", "--spp", "1",
            ])
            .args(frames)
            .args(["--json", "-o"])
            .arg(d.join(out))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let run = truck_run(&["--frames", "0..6"], "truck/f_###.png");
    assert_eq!(
        (&run["frames_built"], &run["frames_refitted"]),
        (&serde_json::json!(1), &serde_json::json!(6)),
        "{run}"
    );
    truck_run(&["--times", "0.25"], "truck/alone_#.png");
    for (frame, alone) in [("f_012.png", "alone_0.png"), ("f_013.png", "alone_1.png")] {
        let (a, b) = (d.join("truck").join(frame), d.join("truck").join(alone));
        assert_eq!(
            std::fs::read(&a).unwrap(),
            std::fs::read(&b).unwrap(),
            "{} differs from {}",
            a.display(),
            b.display()
        );
    }
}

// ---- AOVs in the many-view loop ----

/// The box's half extents (2 × 1 × 0.5: no two sides alike, so a swapped or flipped
/// axis moves its surface) and its node's matrix (a rotation about a skew axis and a
/// translation, so a transposed matrix moves it too).
const BOX_HALF: [f64; 3] = [1.0, 0.5, 0.25];

fn box_node() -> glam::DMat4 {
    glam::DMat4::from_rotation_translation(
        glam::DQuat::from_axis_angle(glam::DVec3::new(1.0, 2.0, 0.5).normalize(), 0.7),
        glam::DVec3::new(0.4, -0.3, 0.6),
    )
}

/// Writes a glTF file of the box placed by [`box_node`]'s `matrix`, with no light (the
/// loader adds its headlight) and, with `cameras`, two camera nodes: 0 on +Z looking
/// down −Z, 1 on +X looking down −X.
fn box_gltf(dir: &Path, cameras: bool) -> PathBuf {
    let h = BOX_HALF.map(|x| x as f32);
    let mut bytes: Vec<u8> = Vec::new();
    for k in 0..8 {
        let sign = |bit: usize| if k >> bit & 1 == 1 { 1.0 } else { -1.0 };
        for (axis, half) in h.iter().enumerate() {
            bytes.extend_from_slice(&(sign(axis) * half).to_le_bytes());
        }
    }
    // Two triangles per face; vertex k has bit `axis` set on the + side.
    let faces: [[u16; 4]; 6] = [
        [0, 2, 6, 4],
        [1, 5, 7, 3],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 6, 7, 5],
    ];
    for f in faces {
        for i in [f[0], f[1], f[2], f[0], f[2], f[3]] {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
    }
    std::fs::write(dir.join("box.bin"), &bytes).unwrap();
    let mut nodes = vec![serde_json::json!({"mesh": 0, "matrix": box_node().to_cols_array()})];
    let mut scene_nodes = vec![0];
    if cameras {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        nodes.push(serde_json::json!({"camera": 0, "translation": [0.2, 0.4, 5.0]}));
        nodes.push(
            serde_json::json!({"camera": 0, "translation": [5.0, 0.1, 0.3],
                                       "rotation": [0.0, s, 0.0, s]}),
        );
        scene_nodes.extend([1, 2]);
    }
    let gltf = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "box.bin", "byteLength": bytes.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 96},
            {"buffer": 0, "byteOffset": 96, "byteLength": 72}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
             "min": h.map(|x| -x), "max": h},
            {"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"}
        ],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.2, 1]},
                       "doubleSided": true}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
        "cameras": [{"type": "perspective",
                     "perspective": {"yfov": 0.8, "aspectRatio": 1.3333333, "znear": 0.01}}],
        "nodes": nodes,
        "scenes": [{"nodes": scene_nodes}],
        "scene": 0
    });
    let path = dir.join("box.gltf");
    std::fs::write(&path, gltf.to_string()).unwrap();
    path
}

/// The channels of an OpenEXR file by name, every sample as f64 (u32 ids convert
/// exactly).
fn exr_channels(path: &Path) -> std::collections::BTreeMap<String, Vec<f64>> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(image.layer_data.len(), 1, "{}: one part", path.display());
    image.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| {
            let v: Vec<f64> = match &c.sample_data {
                FlatSamples::F16(s) => s.iter().map(|x| x.to_f64()).collect(),
                FlatSamples::F32(s) => s.iter().map(|&x| x as f64).collect(),
                FlatSamples::U32(s) => s.iter().map(|&x| x as f64).collect(),
            };
            (c.name.to_string(), v)
        })
        .collect()
}

/// The distance from `p` (the file's coordinates) to the surface of the box: the
/// closed-form signed distance of an axis-aligned box, in the box's own frame.
fn distance_to_box(p: glam::DVec3) -> f64 {
    let q = box_node().inverse().transform_point3(p).abs() - glam::DVec3::from(BOX_HALF);
    let outside = q.max(glam::DVec3::ZERO).length();
    let inside = q.max_element().min(0.0);
    (outside + inside).abs()
}

/// Renders 8 orbit views of the box (4 elevations) at 64×48 with `--aov LIST` and
/// `--transforms`, on `backend`; returns the transforms.json read back.
fn box_orbit(d: &Path, backend: &[&str], aov: &str, out: &str) -> serde_json::Value {
    let scene = box_gltf(d, false);
    run(ashray()
        .arg("render")
        .arg(&scene)
        .args([
            "--orbit",
            "2",
            "--elevation",
            "-50,-10,25,65",
            "--fov",
            "40",
        ])
        .args(["--width", "64", "--height", "48", "--spp", "1"])
        .args(["--aov", aov])
        .args(backend)
        .arg("-o")
        .arg(d.join(out).join("rgb_###.png"))
        .arg("--transforms")
        .arg(d.join(out).join("transforms.json")));
    serde_json::from_str(&std::fs::read_to_string(d.join(out).join("transforms.json")).unwrap())
        .unwrap()
}

/// The depth AOV and transforms.json agree with the scene file end to end: every hit
/// pixel's centre, taken as a ray with `fl_x`, `fl_y`, `cx`, `cy` (OpenGL camera axes,
/// image y down) to its depth `Z` along −Z and through `transform_matrix` into the
/// world, lies on the surface of the box that the file's node matrix placed, within
/// 0.5 % of the box's smallest side (metric: the closed-form distance to the oriented
/// box, maximum over all hit pixels of 8 views at 4 elevations). A transposed matrix, a
/// flipped camera axis, a depth measured along the ray instead of the axis, or a
/// depth file of another view puts points far off the surface. On the GPU (with the
/// validation layer) and on the CPU.
#[test]
fn depth_aovs_and_transforms_json_put_every_hit_pixel_on_the_box() {
    for backend in [&["--validate"][..], &["--cpu"][..]] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let t = box_orbit(d, backend, "depth,mask", "out");
        let f = |k: &str| t[k].as_f64().unwrap();
        let (fl_x, fl_y, cx, cy) = (f("fl_x"), f("fl_y"), f("cx"), f("cy"));
        let frames = t["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 8);
        let mut tested = 0;
        for fr in frames {
            let name = fr["file_path"].as_str().unwrap();
            let depth_file = fr["depth_file_path"]
                .as_str()
                .unwrap_or_else(|| panic!("{name}: no depth_file_path"));
            assert_eq!(depth_file, name.replace(".png", ".aov.exr"));
            let c = exr_channels(&d.join("out").join(depth_file));
            let (z, mask) = (&c["Z"], &c["mask"]);
            let rows: Vec<Vec<f64>> =
                serde_json::from_value(fr["transform_matrix"].clone()).unwrap();
            let m = glam::DMat4::from_cols_array_2d(&std::array::from_fn(|i| {
                std::array::from_fn(|j| rows[i][j])
            }))
            .transpose();
            let mut hits = 0;
            let mut worst = (0.0f64, 0, 0);
            for y in 0..48 {
                for x in 0..64 {
                    let i = y * 64 + x;
                    if mask[i] == 0.0 {
                        assert_eq!(z[i], f64::INFINITY, "{name} ({x}, {y}): a miss's depth");
                        continue;
                    }
                    let depth = z[i];
                    assert!(depth.is_finite() && depth > 0.0, "{name}: Z = {depth}");
                    let camera = glam::DVec3::new(
                        (x as f64 + 0.5 - cx) / fl_x * depth,
                        -(y as f64 + 0.5 - cy) / fl_y * depth,
                        -depth,
                    );
                    let err = distance_to_box(m.transform_point3(camera));
                    if err > worst.0 {
                        worst = (err, x, y);
                    }
                    hits += 1;
                }
            }
            assert!(
                worst.0 < 0.005 * 2.0 * BOX_HALF[2],
                "{backend:?} {name}: pixel ({}, {}) lands {:.4} off the box",
                worst.1,
                worst.2,
                worst.0
            );
            // The box fills a good part of each view: many pixels were tested.
            assert!(hits >= 150, "{name}: only {hits} hit pixels");
            tested += hits;
        }
        assert!(tested >= 2000, "{tested} pixels tested");
    }
}

/// A view rendered by the many-view loop (`--camera all`: the upload shared between
/// views, camera 0 first) has the very AOV file that the single-image path writes for
/// that camera alone: every channel of `--aov all`, sample for sample (metric: exact
/// equality; both run the same pipeline on the same flattened scene). On the GPU with
/// the validation layer.
#[test]
fn a_loop_view_has_the_aovs_of_the_same_view_rendered_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = box_gltf(d, true);
    let common = |c: &mut Command| {
        c.arg("render")
            .arg(&scene)
            .args(["--width", "64", "--height", "48", "--spp", "1"])
            .args(["--aov", "all", "--validate"]);
    };
    let mut alone = ashray();
    common(&mut alone);
    run(alone.arg("-o").arg(d.join("alone.png")));
    let mut many = ashray();
    common(&mut many);
    run(many
        .args(["--camera", "all"])
        .arg("-o")
        .arg(d.join("many_#.png")));
    let one = exr_channels(&d.join("alone.aov.exr"));
    let looped = exr_channels(&d.join("many_0.aov.exr"));
    assert_eq!(one.len(), 14, "{:?}", one.keys());
    assert_eq!(
        one.keys().collect::<Vec<_>>(),
        looped.keys().collect::<Vec<_>>()
    );
    for (name, samples) in &one {
        let differ = samples
            .iter()
            .zip(&looped[name])
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(differ, 0, "{name}: {differ} samples differ");
    }
    assert!(one["mask"].contains(&1.0), "the box is in view");
    // The second camera sees something else.
    assert_ne!(one["Z"], exr_channels(&d.join("many_1.aov.exr"))["Z"]);
}

/// The loop's AOVs on the GPU (validation layer on) and on the CPU reference agree for
/// every view and channel of `--aov all`. Bounds, as for single images (docs/aov.md):
/// the same hit (instance, material, mask) at ≥ 99.5 % of pixels; where the hit is the
/// same, Z, distance and P to 1e-5 relative (1e-5 absolute near 0), N to 1e-4, albedo
/// to 1/255.
#[test]
fn gpu_and_cpu_aovs_agree_in_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tg = box_orbit(d, &["--validate"], "all", "gpu");
    let tc = box_orbit(d, &["--cpu"], "all", "cpu");
    // The same poses and files, whichever backend.
    assert_eq!(tg["frames"], tc["frames"]);
    let mut hits = 0;
    for fr in tg["frames"].as_array().unwrap() {
        let name = fr["depth_file_path"].as_str().unwrap();
        let g = exr_channels(&d.join("gpu").join(name));
        let c = exr_channels(&d.join("cpu").join(name));
        assert_eq!(g.len(), 14);
        let n = g["mask"].len();
        let same_hit: Vec<bool> = (0..n)
            .map(|i| {
                ["instance", "material", "mask"]
                    .iter()
                    .all(|k| g[*k][i] == c[*k][i])
            })
            .collect();
        let differ = same_hit.iter().filter(|s| !**s).count();
        assert!(
            differ * 200 <= n,
            "{name}: {differ} of {n} pixels hit something else"
        );
        for (channel, samples) in &g {
            let tol = match channel.split('.').next().unwrap() {
                "Z" | "distance" | "P" => 1e-5,
                "N" => 1e-4,
                "Albedo" => 1.0 / 255.0,
                _ => 0.0,
            };
            for i in (0..n).filter(|&i| same_hit[i]) {
                let (a, b) = (samples[i], c[channel][i]);
                let ok = a == b || (a - b).abs() <= tol * a.abs().max(1.0);
                assert!(ok, "{name} {channel} pixel {i}: GPU {a}, CPU {b}");
            }
        }
        hits += g["mask"].iter().filter(|&&m| m == 1.0).count();
    }
    assert!(hits >= 2000, "{hits} hit pixels compared");
}

/// --skip-existing with AOVs: a view is done only when its image and its AOV file both
/// exist, so deleting either renders that view again (and only it); the manifest
/// records the AOV set, so resuming with another set, or with none, is refused.
#[test]
fn skip_existing_counts_the_aov_file_as_part_of_a_view() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = |c: &mut Command, aov: Option<&str>, log: &Path| {
        c.args(["render", "builtin:spheres", "--orbit", "4"])
            .args(["--width", "24", "--height", "18", "--spp", "1", "--cpu"])
            .arg("--skip-existing")
            .args(aov.map(|a| ["--aov", a]).into_iter().flatten())
            .arg("--log")
            .arg(log)
            .arg("-o")
            .arg(d.join("out/#.png"));
    };
    let first = d.join("first.jsonl");
    run({
        let mut c = ashray();
        args(&mut c, Some("depth"), &first);
        c
    }
    .stdout(Stdio::null()));
    assert_eq!(logged_views(&first), [0, 1, 2, 3]);
    // Each log line names the view's AOV file.
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(&first)
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(line["aov"], d.join("out/0.aov.exr").to_str().unwrap());
    assert_eq!(files(&d.join("out"), ".aov.exr").len(), 4);
    std::fs::remove_file(d.join("out/1.aov.exr")).unwrap();
    std::fs::remove_file(d.join("out/2.png")).unwrap();
    let second = d.join("second.jsonl");
    let stderr = run({
        let mut c = ashray();
        args(&mut c, Some("depth"), &second);
        c
    }
    .stdout(Stdio::null()));
    assert!(stderr.contains("2 of 4 views skipped"), "{stderr}");
    assert_eq!(logged_views(&second), [1, 2]);
    assert_eq!(files(&d.join("out"), ".aov.exr").len(), 4);
    assert_eq!(files(&d.join("out"), ".png").len(), 4);
    // Another AOV set, or none, would mix: refused, naming the difference.
    for (aov, want) in [
        (Some("depth,normal"), "aov: \"depth\" → \"depth,normal\""),
        (None, "aov: \"depth\" → null"),
    ] {
        let mut c = ashray();
        args(&mut c, aov, &d.join("third.jsonl"));
        let out = c.output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{aov:?}: {stderr}");
        assert!(stderr.contains(want), "{aov:?}: {stderr}");
    }
}

/// An `.exr` output pattern holds each view's AOVs in the view's own file (R, G, B and
/// the AOV channels; no `.aov.exr` beside it), and transforms.json's `depth_file_path`
/// is then the image itself. Run as an `ashray batch` job whose task gives `aov`.
#[test]
fn an_exr_pattern_holds_the_aov_layers_and_batch_tasks_take_aov() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let job = serde_json::json!({
        "defaults": {"width": 24, "height": 18, "spp": 1},
        "tasks": [{"scene": "builtin:spheres", "orbit": 3, "aov": "depth,instance",
                   "output": "out/v_#.exr", "transforms": "out/transforms.json"}]
    });
    std::fs::write(d.join("job.json"), job.to_string()).unwrap();
    run(ashray()
        .arg("batch")
        .arg(d.join("job.json"))
        .arg("--validate")
        .stdout(Stdio::null()));
    assert_eq!(
        files(&d.join("out"), ".exr"),
        ["v_0.exr", "v_1.exr", "v_2.exr"]
    );
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/transforms.json")).unwrap())
            .unwrap();
    for fr in t["frames"].as_array().unwrap() {
        assert_eq!(fr["depth_file_path"], fr["file_path"]);
        let c = exr_channels(&d.join("out").join(fr["file_path"].as_str().unwrap()));
        assert_eq!(
            c.keys().collect::<Vec<_>>(),
            ["B", "G", "R", "Z", "instance"],
            "{}",
            fr["file_path"]
        );
        assert!(c["instance"].iter().any(|&i| i > 0.0));
        assert!(c["R"].iter().any(|&r| r > 0.0));
    }
}

/// `ashray batch --device 0,0`: two workers (here two Vulkan devices on the one GPU
/// lavapipe offers) take the tasks from one queue. Every task renders once, both
/// workers take some, a bad task fails alone, the images are byte for byte those of
/// the same job on one device, and the validation layer stays silent on both.
#[test]
fn several_devices_take_tasks_from_one_queue() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tasks: Vec<serde_json::Value> = ["icosphere", "cornell", "spheres", "icosphere"]
        .iter()
        .enumerate()
        .map(|(k, s)| {
            serde_json::json!({"scene": format!("builtin:{s}"), "orbit": 2,
                               "output": format!("OUT/t{k}_{{scene}}_#.png")})
        })
        .chain([serde_json::json!({"scene": "missing.glb", "output": "OUT/missing.png"})])
        .collect();
    let job = |out: &str| {
        serde_json::json!({
            "defaults": {"width": 24, "height": 18, "spp": 1},
            "tasks": tasks,
        })
        .to_string()
        .replace("OUT", out)
    };
    std::fs::write(d.join("two.json"), job("two")).unwrap();
    std::fs::write(d.join("one.json"), job("one")).unwrap();
    let batch = |file: &str, device: &str| {
        let out = ashray()
            .arg("batch")
            .arg(d.join(file))
            .args(["--json", "--validate", "--device", device])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!stderr.contains("VUID"), "{stderr}");
        let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        summary
    };
    let two = batch("two.json", "0,0");
    let results = two["tasks"].as_array().unwrap();
    assert_eq!(results.len(), 5, "{two}");
    assert_eq!(two["failed"], 1, "{two}");
    assert_eq!(two["devices"].as_array().unwrap().len(), 2, "{two}");
    let mut workers: Vec<u64> = results
        .iter()
        .map(|t| t["worker"].as_u64().unwrap())
        .collect();
    workers.sort();
    workers.dedup();
    assert_eq!(workers, [0, 1], "one worker took every task: {two}");
    for t in results.iter().filter(|t| t["ok"] == true) {
        assert_eq!(t["summary"]["rendered"], 2, "{t}");
    }
    batch("one.json", "0");
    let (a, b) = (files(&d.join("two"), ".png"), files(&d.join("one"), ".png"));
    assert_eq!(a.len(), 8);
    assert_eq!(a, b);
    for f in &a {
        assert_eq!(
            std::fs::read(d.join("two").join(f)).unwrap(),
            std::fs::read(d.join("one").join(f)).unwrap(),
            "{f} differs between one device and two"
        );
    }
    // One render runs on one device: a list is refused with what to do instead.
    let out = ashray()
        .args(["render", "--device", "all", "-o"])
        .arg(d.join("x.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("ashray batch") && stderr.contains("--shard"),
        "{stderr}"
    );
}
