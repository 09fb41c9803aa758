//! Writing the output: all or nothing, every failure an error naming the path (see
//! src/output.rs); and a cancelled render, which must end in an error and no file.
mod common;

use std::path::Path;
use std::process::Command;

use ashray::output::{write_file, write_image};
use ashray::render::control::{Cancel, Interrupted};
use ashray::render::gpu::GpuRenderer;
use ashray::render::{render_cpu_with, Image, RenderError, RenderSettings};
use ashray::scene::builtin;
use ashray::scene::flatten::FlatScene;

/// A small image whose pixels differ, so that a decoded file can be checked in full.
fn gradient(w: u32, h: u32) -> Image {
    let pixels = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            [x / w as f32, y / h as f32, 0.25]
        })
        .collect();
    Image {
        width: w,
        height: h,
        pixels,
    }
}

/// The files of `dir`, sorted by name.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Asserts that `result` failed with a message containing every one of `needles`.
fn assert_err(result: anyhow::Result<()>, needles: &[&str]) {
    let e = format!("{:#}", result.expect_err("the write must fail"));
    for n in needles {
        assert!(e.contains(n), "error lacks '{n}': {e}");
    }
}

#[test]
fn dev_full_is_refused_directly_and_through_a_link() {
    let img = gradient(4, 3);
    assert_err(
        write_file(Path::new("/dev/full"), b"bytes"),
        &["/dev/full", "a character device, not a regular file"],
    );
    // The device itself, under a name with an image extension (a link).
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("full.png");
    std::os::unix::fs::symlink("/dev/full", &link).unwrap();
    assert_err(
        write_image(&img, &link),
        &[
            &link.display().to_string(),
            "/dev/full",
            "not a regular file",
        ],
    );
    // The link is left alone, and nothing else appears beside it.
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(listing(dir.path()), ["full.png"]);
    // The binary fails before rendering, naming the path.
    for target in ["/dev/full", &link.display().to_string()] {
        let out = Command::new(env!("CARGO_BIN_EXE_ashray"))
            .args(["render", "--cpu", "--width", "8", "--height", "8", "-o"])
            .arg(target)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{target}: exit 0; {stderr}");
        assert!(stderr.contains(target), "{target}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// A disk that fills up mid-write: the file-size limit (RLIMIT_FSIZE, with SIGXFSZ
/// ignored so that the write returns EFBIG instead of killing the process) stops the
/// encoder's writes after a few kilobytes, as a full disk would.
#[test]
fn a_full_disk_fails_the_render_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["full.exr", "full.png"] {
        let target = dir.path().join(name);
        let out = Command::new("sh")
            .arg("-c")
            .arg(r#"trap '' XFSZ; ulimit -f 2; exec "$0" "$@""#)
            .arg(env!("CARGO_BIN_EXE_ashray"))
            .args([
                "render", "--cpu", "--width", "160", "--height", "120", "--spp", "2", "-o",
            ])
            .arg(&target)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: exit 0 on a full disk");
        assert!(stderr.contains(&target.display().to_string()), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        // Neither the target nor a temporary file is left.
        assert_eq!(listing(dir.path()), Vec::<String>::new(), "{name}");
    }
}

#[test]
fn an_existing_file_is_replaced_whole_and_no_temporary_file_stays() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("out.png");
    let exr = dir.path().join("out.exr");
    // A larger file first: a write that did not truncate would leave its tail.
    write_image(&gradient(64, 48), &png).unwrap();
    write_image(&gradient(64, 48), &exr).unwrap();
    let small = gradient(5, 3);
    write_image(&small, &png).unwrap();
    write_image(&small, &exr).unwrap();
    assert_eq!(listing(dir.path()), ["out.exr", "out.png"]);
    let want = ashray::output::to_srgb8_image(&small);
    assert_eq!(image::open(&png).unwrap().to_rgb8(), want);
    let got = image::open(&exr).unwrap().to_rgb32f();
    assert_eq!(got.dimensions(), (5, 3));
    let flat: Vec<f32> = small.pixels.iter().flatten().copied().collect();
    assert_eq!(got.as_raw(), &flat);
}

#[test]
fn a_link_to_a_regular_file_is_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real.png");
    let link = dir.path().join("link.png");
    write_image(&gradient(16, 16), &real).unwrap();
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let small = gradient(3, 2);
    write_image(&small, &link).unwrap();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let want = ashray::output::to_srgb8_image(&small);
    assert_eq!(image::open(&real).unwrap().to_rgb8(), want);
    assert_eq!(listing(dir.path()), ["link.png", "real.png"]);
    // A dangling link and a folder are refused.
    let dangling = dir.path().join("dangling.png");
    std::os::unix::fs::symlink(dir.path().join("nowhere.png"), &dangling).unwrap();
    assert_err(
        write_image(&small, &dangling),
        &[&dangling.display().to_string(), "symbolic link"],
    );
    let folder = dir.path().join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    assert_err(
        write_image(&small, &folder),
        &[&folder.display().to_string(), "a folder"],
    );
}

#[test]
fn a_missing_or_unwritable_folder_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/folder/out.png");
    assert_err(
        write_image(&gradient(2, 2), &missing),
        &[&missing.display().to_string(), "cannot create a file in"],
    );
    assert_err(
        write_file(&missing.with_extension("json"), b"{}"),
        &["out.json"],
    );
    // No one, root included, creates files in /proc.
    let proc = Path::new("/proc/ashray-output-test.png");
    assert_err(
        write_image(&gradient(2, 2), proc),
        &["/proc/ashray-output-test.png"],
    );
    // A read-only folder: an error for an ordinary user; root may write there anyway,
    // and then the file must be whole.
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.path().join("read-only");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let privileged = std::fs::File::create(ro.join("probe")).is_ok();
    let _ = std::fs::remove_file(ro.join("probe"));
    let target = ro.join("out.png");
    let result = write_image(&gradient(2, 2), &target);
    if privileged {
        result.unwrap();
        assert_eq!(image::open(&target).unwrap().to_rgb8().dimensions(), (2, 2));
    } else {
        assert_err(result, &[&target.display().to_string()]);
        assert_eq!(listing(&ro), Vec::<String>::new());
    }
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}

fn settings() -> RenderSettings {
    RenderSettings {
        width: 256,
        height: 192,
        spp: 64,
        ..Default::default()
    }
}

#[test]
fn a_cancelled_cpu_render_is_interrupted() {
    let flat = FlatScene::from_scene(&builtin::by_name("cornell").unwrap()).unwrap();
    // Set before the render starts.
    let cancel = Cancel::new();
    cancel.cancel();
    let r = render_cpu_with(&flat, &settings(), &cancel, false);
    assert!(matches!(r, Err(RenderError::Interrupted(Interrupted))));
    // Set while it runs (the render takes far longer than starting a thread).
    let cancel = Cancel::new();
    let r = std::thread::scope(|s| {
        let render = s.spawn(|| render_cpu_with(&flat, &settings(), &cancel, false));
        cancel.cancel();
        render.join().unwrap()
    });
    assert!(matches!(r, Err(RenderError::Interrupted(Interrupted))));
}

#[test]
fn a_cancelled_gpu_render_is_interrupted_and_tears_down_cleanly() {
    let (ctx, messages) = common::validated_context();
    let mut gpu = GpuRenderer::new(ctx).unwrap();
    // Many tiles, so that it stops between them.
    gpu.samples_per_tile = 4096;
    let flat = FlatScene::from_scene(&builtin::by_name("cornell").unwrap()).unwrap();
    gpu.cancel.cancel();
    let e = gpu.render(&flat, &settings()).unwrap_err();
    assert!(e.downcast_ref::<Interrupted>().is_some(), "{e:#}");
    gpu.cancel = Cancel::new();
    let cancel = gpu.cancel.clone();
    let r = std::thread::scope(|s| {
        let render = s.spawn(|| gpu.render(&flat, &settings()));
        cancel.cancel();
        render.join().unwrap()
    });
    let e = r.expect_err("the render was cancelled");
    assert!(e.downcast_ref::<Interrupted>().is_some(), "{e:#}");
    drop(gpu);
    common::assert_clean(&messages);
}

/// Starts a render far too long to finish, waits for its estimate (printed once the
/// signal handler is in place), sends `signal` and returns the exit status, stderr,
/// and whether the output file exists afterwards.
fn signalled_render(extra: &[&str], signal: libc::c_int) -> (Option<i32>, String, bool) {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("long.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ashray"))
        .args([
            "render", "--width", "1920", "--height", "1080", "--spp", "4096",
        ])
        .args(extra)
        .arg("-o")
        .arg(&target)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap() == 0 {
            panic!("the render ended before its estimate: {seen}");
        }
        seen.push_str(&line);
        if line.contains("estimated") {
            break;
        }
    }
    let pid = child.id() as libc::pid_t;
    // SAFETY: sends a signal to the child process started above, which has not been
    // waited for yet (so the pid is still its own).
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    seen.push_str(&rest);
    let status = child.wait().unwrap();
    (status.code(), seen, target.exists())
}

#[test]
fn sigterm_and_ctrl_c_stop_a_running_render_and_write_nothing() {
    for (extra, signal, name) in [
        (&["--cpu"][..], libc::SIGTERM, "SIGTERM, CPU"),
        (&[][..], libc::SIGINT, "SIGINT, GPU"),
    ] {
        let (code, stderr, exists) = signalled_render(extra, signal);
        assert_eq!(code, Some(130), "{name}: {stderr}");
        assert!(stderr.contains("no output was written"), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        assert!(!exists, "{name}: an output file was written");
    }
}
