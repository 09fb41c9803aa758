//! The `ashray` binary end to end: a real render (validation on) and bad input, which
//! must give a clear error and a non-zero exit, never a panic.
use std::process::{Command, Output};

fn ashray(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ashray"))
        .args(args)
        .output()
        .expect("runs the binary")
}

/// A path that can never be written, even by root: its parent is a regular file.
fn unwritable(name: &str) -> String {
    format!("{}/Cargo.toml/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn out_path(name: &str) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-output");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).display().to_string()
}

/// Asserts success (showing stderr otherwise) and returns stdout.
fn assert_ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts a clean failure whose message contains every one of `needles`.
fn assert_fails(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success; stderr: {stderr}"
    );
    assert!(
        !stderr.contains("panicked"),
        "panic instead of an error: {stderr}"
    );
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks '{n}': {stderr}");
    }
}

#[test]
fn render_json_reports_everything_the_issue_lists() {
    let png = out_path("cli-render.png");
    let _ = std::fs::remove_file(&png);
    let out = ashray(&[
        "render",
        "builtin:spheres",
        "-o",
        &png,
        "--width",
        "48",
        "--height",
        "32",
        "--spp",
        "2",
        "--validate",
        "--json",
    ]);
    assert_ok(&out);
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    for key in [
        "device",
        "width",
        "height",
        "spp",
        "max_depth",
        "gpu_ms",
        "wall_ms",
        "rays",
        "mrays_per_s",
        "bvh",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    for key in ["nodes", "leaves", "depth", "sah_cost", "build_ms"] {
        assert!(v["bvh"].get(key).is_some(), "missing bvh.{key}");
    }
    assert_eq!(v["width"], 48);
    assert_eq!(v["rays"]["primary"], 48 * 32 * 2);
    assert!(v["rays"]["shadow"].as_u64().unwrap() > 0);
    assert!(v["rays"]["secondary"].as_u64().unwrap() > 0);
    assert!(v["gpu_ms"].as_f64().unwrap() > 0.0);
    assert_eq!(
        v["gpu_timing"], "timestamps",
        "lavapipe has compute timestamps"
    );
    assert_eq!(v["validation_messages"], 0);
    let img = image::open(&png).expect("a PNG was written").to_rgb8();
    assert_eq!(img.dimensions(), (48, 32));
}

/// A textured glTF scene with several samplers renders on the GPU with validation on,
/// and nothing on stderr mentions a missing device feature: texture lookups index the
/// image and sampler arrays by constants only, which every device supports.
#[test]
fn a_textured_scene_renders_without_any_device_feature() {
    let scene =
        ashray::sample_models::path("gltf/TextureSettingsTest/glTF-Binary/TextureSettingsTest.glb");
    let scene = scene.to_str().expect("a UTF-8 path");
    let png = out_path("cli-textured.png");
    let out = ashray(&[
        "render",
        scene,
        "-o",
        &png,
        "--width",
        "48",
        "--spp",
        "1",
        "--validate",
        "--json",
    ]);
    assert_ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("lacks") && !stderr.contains("DynamicIndexing"),
        "{stderr}"
    );
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert_eq!(v["validation_messages"], 0);
    let spec = &v["specialization"];
    let samplers = spec["texture_samplers"]
        .as_array()
        .expect("texture_samplers");
    assert_eq!(samplers.len() as u64, spec["textures"].as_u64().unwrap());
    assert!(spec["samplers"].as_u64().unwrap() > 1, "{spec}");
}

#[test]
fn cpu_render_writes_exr() {
    let exr = out_path("cli-render.exr");
    let out = ashray(&[
        "render", "--cpu", "-o", &exr, "--width", "16", "--height", "12", "--spp", "1",
    ]);
    assert_ok(&out);
    let img = image::open(&exr).unwrap().to_rgb32f();
    assert_eq!(img.dimensions(), (16, 12));
    // Linear HDR values, unclamped: all finite, and the lamp of the default scene
    // (emission 6) is brighter than 1, which an 8-bit format could not hold.
    assert!(img.pixels().all(|p| p.0.iter().all(|c| c.is_finite())));
    assert!(
        img.pixels().any(|p| p.0.iter().any(|&c| c > 1.0)),
        "no HDR value in the EXR"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("CPU reference") && stdout.contains("Mrays/s"),
        "{stdout}"
    );
}

#[test]
fn the_image_follows_the_cameras_aspect_ratio_where_a_side_is_left_open() {
    // Duck's camera has aspectRatio 1.5: --height 40 gives 60 wide; both sides given
    // win, with a warning that the ratio differs; a scene without one keeps 4:3.
    let duck = ashray::sample_models::path("gltf/Duck/glTF-Binary/Duck.glb");
    let duck = duck.to_str().expect("a UTF-8 path");
    let png = out_path("cli-aspect.png");
    let size = |args: &[&str]| {
        let mut all = vec!["render", "--cpu", "--spp", "1", "-o", &png];
        all.extend_from_slice(args);
        let out = ashray(&all);
        let stdout = assert_ok(&out);
        let img = image::open(&png).unwrap();
        (
            img.width(),
            img.height(),
            stdout,
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (w, h, _, _) = size(&[duck, "--height", "40"]);
    assert_eq!((w, h), (60, 40));
    let (w, h, _, err) = size(&[duck, "--width", "40", "--height", "40"]);
    assert_eq!((w, h), (40, 40));
    assert!(err.contains("aspect ratio 1.5 differs"), "{err}");
    let (w, h, _, _) = size(&["--width", "64"]);
    assert_eq!((w, h), (64, 48));
}

#[test]
fn bad_settings_are_clear_errors() {
    let png = out_path("cli-bad.png");
    let cases: &[(&[&str], &[&str])] = &[
        (&["--width", "0"], &["0x1", "invalid"]),
        (&["--height", "100000"], &["invalid", "16384"]),
        (&["--spp", "0"], &["spp 0"]),
        (&["--max-depth", "5000"], &["max depth"]),
        (&["--light-samples", "0"], &["light samples 0", "1..=1024"]),
        (&["--fov", "180"], &["invalid camera", "field of view"]),
        (
            &["builtin:nope"],
            &["unknown built-in scene 'nope'", "cornell"],
        ),
        (&["cornell"], &["builtin:cornell"]),
        (
            &["no/such/scene.gltf"],
            &["no/such/scene.gltf", "no such file"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec!["render", "-o", &png, "--cpu"];
        all.extend_from_slice(args);
        assert_fails(&ashray(&all), needles);
        // The same on the Vulkan path: rejected before any device work.
        all.retain(|a| *a != "--cpu");
        assert_fails(&ashray(&all), needles);
    }
}

#[test]
fn bad_outputs_are_clear_errors() {
    assert_fails(
        &ashray(&[
            "render",
            "--cpu",
            "-o",
            "picture.jpg",
            "--width",
            "8",
            "--height",
            "8",
        ]),
        &["picture.jpg", ".png"],
    );
    let bad = unwritable("x.png");
    assert_fails(
        &ashray(&[
            "render", "--cpu", "-o", &bad, "--width", "8", "--height", "8",
        ]),
        &[&bad],
    );
}

#[test]
fn no_vulkan_device_is_a_clear_error() {
    // Point the loader at a driver manifest that does not exist: no devices at all.
    let out = Command::new(env!("CARGO_BIN_EXE_ashray"))
        .args([
            "render",
            "-o",
            &out_path("cli-nodev.png"),
            "--width",
            "8",
            "--height",
            "8",
        ])
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .output()
        .unwrap();
    // What to install, how to diagnose the loader, and the way around Vulkan.
    assert_fails(
        &out,
        &[
            "no Vulkan",
            "apt-get install libvulkan1 mesa-vulkan-drivers",
            "VK_LOADER_DEBUG=driver",
            "--cpu",
        ],
    );
}

#[test]
fn render_help_names_gltf_files_and_the_scene_list() {
    let out = ashray(&["render", "--help"]);
    let help = assert_ok(&out);
    for needle in [".gltf", ".glb", "builtin:NAME", "ashray scenes"] {
        assert!(
            help.contains(needle),
            "render --help lacks '{needle}':\n{help}"
        );
    }
}

#[test]
fn a_cpu_driver_as_the_only_device_is_said_once_in_the_summary() {
    // lavapipe is the only Vulkan device on the test machines.
    let out = ashray(&[
        "render",
        "builtin:icosphere",
        "-o",
        &out_path("cli-cpu-driver.png"),
        "--width",
        "16",
        "--height",
        "12",
    ]);
    let stdout = assert_ok(&out);
    let notes: Vec<&str> = stdout.lines().filter(|l| l.starts_with("note")).collect();
    assert_eq!(notes.len(), 1, "one note expected:\n{stdout}");
    assert!(notes[0].contains("--cpu"), "{}", notes[0]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("--cpu"),
        "not a warning on stderr: {stderr}"
    );
    // The CPU reference itself has nothing to say about it.
    let out = ashray(&[
        "render",
        "builtin:icosphere",
        "--cpu",
        "-o",
        &out_path("cli-cpu-driver-cpu.png"),
        "--width",
        "16",
        "--height",
        "12",
    ]);
    let stdout = assert_ok(&out);
    assert!(!stdout.lines().any(|l| l.starts_with("note")), "{stdout}");
    let out = ashray(&[
        "render",
        "builtin:icosphere",
        "--json",
        "-o",
        &out_path("cli-cpu-driver.png"),
        "--width",
        "16",
        "--height",
        "12",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["cpu_driver_only"], true);
}

#[test]
fn verify_compares_the_device_with_the_cpu_reference() {
    let json = out_path("cli-verify.json");
    let out = ashray(&[
        "verify",
        "--scenes",
        "icosphere,spheres",
        "--width",
        "40",
        "--height",
        "30",
        "--spp",
        "1",
        "--validate",
        "--out",
        &out_path("cli-verify"),
        "--json",
        &json,
    ]);
    let stdout = assert_ok(&out);
    assert!(stdout.contains("all 2 scene(s) agree"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).unwrap()).expect("JSON results");
    let scenes = v["scenes"].as_array().unwrap();
    assert_eq!(scenes.len(), 2);
    for s in scenes {
        assert_eq!(s["agrees"], true, "{s}");
        assert_eq!(s["diff"]["pixels"], 40 * 30);
    }
    assert_eq!(v["validation_messages"], 0);
    // Bad input is an error naming it, not a panic.
    let out = ashray(&["verify", "--scenes", "no-such-scene.glb"]);
    assert_fails(&out, &["no-such-scene.glb"]);
}

#[test]
fn unknown_device_selector_lists_the_devices() {
    let out = ashray(&[
        "render",
        "--device",
        "no-such-gpu",
        "-o",
        &out_path("x.png"),
        "--width",
        "8",
        "--height",
        "8",
    ]);
    assert_fails(&out, &["no-such-gpu", "llvmpipe"]);
}

#[test]
fn scenes_and_devices_list() {
    let out = ashray(&["scenes"]);
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && s.contains("builtin:cornell") && s.contains("builtin:spheres"),
        "{s}"
    );
    let out = ashray(&["devices"]);
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && s.contains("llvmpipe") && s.contains("subgroup"),
        "{s}"
    );
    let out = ashray(&["devices", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.as_array().is_some_and(|a| !a.is_empty()));
}

#[test]
fn pipeline_cache_is_persisted_unless_disabled() {
    let cache_home =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-output/cache-home");
    let _ = std::fs::remove_dir_all(&cache_home);
    let run = |extra: &[&str]| {
        let mut args = vec![
            "render",
            "builtin:icosphere",
            "-o",
            "",
            "--width",
            "8",
            "--height",
            "8",
            "--json",
        ];
        let png = out_path("cli-cache.png");
        args[3] = &png;
        args.extend_from_slice(extra);
        let out = Command::new(env!("CARGO_BIN_EXE_ashray"))
            .args(&args)
            .env("XDG_CACHE_HOME", &cache_home)
            .output()
            .unwrap();
        assert_ok(&out);
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    run(&["--no-cache"]);
    assert!(
        !cache_home.join("ashray").exists(),
        "--no-cache must not write the cache"
    );
    let v = run(&[]);
    let files: Vec<_> = std::fs::read_dir(cache_home.join("ashray"))
        .expect("cache folder written")
        .collect();
    assert_eq!(files.len(), 1, "one cache file per device and driver");
    // --explain's data is in --json too.
    assert_eq!(v["features"]["triangles"], true);
    assert_eq!(v["features"]["spheres"], false);
    assert!(v["left_out"]["code"]
        .as_array()
        .unwrap()
        .iter()
        .any(|c| c == "sphere intersection"));
    assert_eq!(v["left_out"]["buffers"][0], "planes");
}

#[test]
fn explain_lists_features_and_what_was_left_out() {
    let out = ashray(&[
        "render",
        "builtin:icosphere",
        "-o",
        &out_path("cli-explain.png"),
        "--width",
        "8",
        "--height",
        "8",
        "--explain",
        "--no-cache",
    ]);
    let s = String::from_utf8_lossy(&out.stdout);
    assert_ok(&out);
    assert!(
        s.contains("uses    triangles, vertex normals, Lambert, point lights (1)"),
        "{s}"
    );
    assert!(
        s.contains("left out (code)")
            && s.contains("sphere intersection")
            && s.contains("path stack"),
        "{s}"
    );
    assert!(s.contains("left out (buffers) planes"), "{s}");
}

#[test]
fn bench_reports_and_rejects_bad_input() {
    let json = out_path("bench.json");
    let md = out_path("bench.md");
    let out = ashray(&[
        "bench",
        "--scenes",
        "icosphere",
        "--width",
        "32",
        "--height",
        "24",
        "--runs",
        "2",
        "--no-scaling",
        "--json",
        &json,
        "--markdown",
        &md,
    ]);
    assert_ok(&out);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["suite"], "ashray-bench/3");
    let row = &v["devices"][0]["scenes"][0];
    for key in [
        "bvh",
        "upload_ms",
        "gpu_ms",
        "rays",
        "gpu_mrays_per_s",
        "cpu_ms",
        "gpu_speedup_over_cpu",
        "specialization_speedup",
        "diff_mean",
    ] {
        assert!(!row[key].is_null(), "bench row lacks {key}: {row}");
    }
    assert_eq!(row["rays"]["primary"], 32 * 24);
    assert!(std::fs::read_to_string(&md)
        .unwrap()
        .contains("| icosphere |"));
    assert_fails(
        &ashray(&["bench", "--runs", "0"]),
        &["--runs must be at least 1"],
    );
    assert_fails(&ashray(&["bench", "--scenes", "nope"]), &["nope"]);
    let bad = unwritable("b.json");
    assert_fails(&ashray(&["bench", "--json", &bad]), &[&bad, "cannot write"]);
}

#[test]
fn bench_view_rays_times_both_paths_and_layouts_and_checks_their_hits() {
    let md = out_path("view-rays.md");
    let out = ashray(&[
        "bench",
        "--view-rays",
        "--validate",
        "--scenes",
        "icosphere,instances",
        "--width",
        "32",
        "--height",
        "24",
        "--runs",
        "1",
        "--warmup",
        "0",
        "--markdown",
        &md,
    ]);
    assert_ok(&out);
    let table = std::fs::read_to_string(&md).unwrap();
    for scene in ["icosphere", "instances"] {
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {scene} |")))
            .unwrap_or_else(|| panic!("no row for {scene}: {table}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // | scene | primitives | rays | nodes | CPU binary | CPU wide | GPU binary |
        // GPU wide | agree |: every path and layout ran, 32 × 24 camera rays, and all
        // found the same hits.
        assert!(cells[3].starts_with("768 + "), "{row}");
        for rates in &cells[5..9] {
            assert_eq!(rates.split(" / ").count(), 3, "{row}");
        }
        assert!(cells[9].starts_with("yes ("), "{row}");
    }
    // A scene with nothing in it: every camera ray misses, so the shadow-ray set is
    // empty, and an empty set has no rate ("—") rather than a panic or a NaN.
    let empty = out_path("view-rays-empty.gltf");
    std::fs::write(
        &empty,
        r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[]}],"scene":0}"#,
    )
    .unwrap();
    let out = ashray(&[
        "bench",
        "--view-rays",
        "--scenes",
        &empty,
        "--width",
        "32",
        "--height",
        "24",
        "--runs",
        "1",
        "--warmup",
        "0",
    ]);
    assert_ok(&out);
    let s = String::from_utf8_lossy(&out.stdout);
    let row = s
        .lines()
        .find(|l| l.starts_with("| view-rays-empty |"))
        .unwrap_or_else(|| panic!("{s}"));
    assert!(
        row.contains("| 768 + 0 |") && row.contains(" / — / ") && !row.contains("NaN"),
        "{row}"
    );
    assert_fails(
        &ashray(&["bench", "--view-rays", "--device", "all"]),
        &["--view-rays runs on one device"],
    );
    assert_fails(
        &ashray(&["bench", "--view-rays", "--compare-embree"]),
        &["cannot be used with"],
    );
}

#[test]
fn no_timestamps_falls_back_to_labelled_host_timing() {
    let out = Command::new(env!("CARGO_BIN_EXE_ashray"))
        .args([
            "render",
            "-o",
            &out_path("cli-nots.png"),
            "--width",
            "16",
            "--height",
            "12",
            "--json",
        ])
        .env("ASHRAY_FORCE_NO_TIMESTAMPS", "1")
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["gpu_timing"], "host_fallback");
    assert!(v["gpu_ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn converge_writes_csv_plot_and_slopes() {
    let dir = out_path("converge");
    let _ = std::fs::remove_dir_all(&dir);
    let out = ashray(&[
        "converge",
        "builtin:spheres",
        "--width",
        "24",
        "--height",
        "16",
        "--spp-list",
        "1,4,16",
        "--depth-list",
        "0,2",
        "--depth-spp",
        "4",
        "--ref-spp",
        "64",
        "--runs",
        "1",
        "--out",
        &dir,
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_ok(&out);
    assert!(
        stdout.contains("slope of log RMSE vs log time, gpu spp sweep"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(format!("{dir}/converge.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "path,sweep,spp,max_depth,gpu_ms,wall_ms,rmse,rel_mse,psnr,max_err"
    );
    assert_eq!(
        lines.len(),
        1 + 2 * (3 + 2),
        "GPU and CPU rows for 3 spp and 2 depths"
    );
    // More samples, less error: RMSE at 16 spp below RMSE at 1 spp (GPU rows).
    let rmse = |spp: &str| -> f64 {
        lines
            .iter()
            .find(|l| l.starts_with(&format!("gpu,spp,{spp},")))
            .unwrap()
            .split(',')
            .nth(6)
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(rmse("16") < rmse("1"), "{csv}");
    for f in ["converge.png", "converge.svg"] {
        assert!(
            std::fs::metadata(format!("{dir}/{f}")).unwrap().len() > 1000,
            "{f} written"
        );
    }
    // A cached reference is reused.
    assert!(std::fs::read_dir(&dir).unwrap().any(|e| e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with("reference-")));
    let bad = unwritable("conv");
    assert_fails(&ashray(&["converge", "--out", &bad]), &[&bad]);
    assert_fails(&ashray(&["converge", "builtin:nope"]), &["nope"]);
}
