//! Runs one case through the real binary, under a wall-clock timeout and an
//! address-space cap, and classifies what happened.
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::mutate::Case;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    /// Exit 0 with a complete, decodable, finite image.
    Ok,
    /// A non-zero exit with a message naming the input, no panic, no output left.
    Clean,
    Panic,
    Timeout,
    /// Killed by the memory cap: allocation failure, abort or SIGKILL.
    Memory,
    StackOverflow,
    Signal,
    /// A non-zero exit whose message names neither the file nor the argument.
    Unnamed,
    /// A non-zero exit that left an output file behind.
    OutputLeft,
    /// Exit 0 though a URI points outside the scene folder (read silently).
    ReadOutside,
    /// Exit 0 without a complete, decodable, finite image of the size asked for.
    BadOutput,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Ok => "ok",
            Kind::Clean => "clean-error",
            Kind::Panic => "panic",
            Kind::Timeout => "timeout",
            Kind::Memory => "memory",
            Kind::StackOverflow => "stack-overflow",
            Kind::Signal => "signal",
            Kind::Unnamed => "error-without-name",
            Kind::OutputLeft => "output-left",
            Kind::ReadOutside => "read-outside",
            Kind::BadOutput => "bad-output",
        }
    }
    pub fn is_failure(self) -> bool {
        !matches!(self, Kind::Ok | Kind::Clean)
    }
}

#[derive(Clone, Copy)]
pub enum Wrap {
    Prlimit,
    Ulimit,
    None,
}

pub struct Limits {
    pub timeout: Duration,
    pub mem_bytes: u64,
    pub wrap: Wrap,
    pub threads: usize,
}

/// How the memory cap is applied here: `prlimit --as`, else `ulimit -v` in sh.
pub fn detect_wrap(mem: u64) -> Wrap {
    let ok = |c: &mut Command| {
        c.stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if ok(Command::new("prlimit")
        .arg(format!("--as={mem}"))
        .arg("--")
        .arg("true"))
    {
        Wrap::Prlimit
    } else if ok(Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {} && exec true", mem / 1024)))
    {
        Wrap::Ulimit
    } else {
        Wrap::None
    }
}

/// The command as a shell line (for cmd.txt and replay.sh).
pub fn shell_line(bin: &Path, case: &Case, limits: &Limits) -> String {
    let q = |s: &str| format!("'{}'", s.replace('\'', r"'\''"));
    let args: Vec<String> = case.args.iter().map(|a| q(a)).collect();
    let pre = match limits.wrap {
        Wrap::Prlimit => format!("prlimit --as={} -- ", limits.mem_bytes),
        Wrap::Ulimit => format!("ulimit -v {}; ", limits.mem_bytes / 1024),
        Wrap::None => String::new(),
    };
    format!(
        "RAYON_NUM_THREADS={} timeout -s KILL {} {pre}{} {}",
        limits.threads,
        limits.timeout.as_secs(),
        q(&bin.display().to_string()),
        args.join(" ")
    )
}

pub struct Outcome {
    pub kind: Kind,
    pub status: Option<ExitStatus>,
    pub wall: Duration,
    pub stderr: String,
    pub why: String,
}

/// Writes the case's files into `dir` (fresh), runs it and classifies the result.
pub fn run_case(bin: &Path, dir: &Path, case: &Case, limits: &Limits) -> Outcome {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir.join("scene")).unwrap();
    let write = |rel: &str, bytes: &[u8]| {
        let p = dir.join(rel);
        if let Some(parent) = p.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        let _ = std::fs::write(&p, bytes);
    };
    for (rel, bytes) in &case.files {
        write(rel, bytes);
    }
    write(&case.scene_rel, &case.scene_bytes);
    for d in &case.dirs {
        let _ = std::fs::create_dir_all(dir.join(d));
    }
    for f in &case.fifos {
        let _ = Command::new("mkfifo").arg(dir.join(f)).status();
    }
    let out_path: Option<PathBuf> = case.out.as_ref().map(|o| dir.join(o));
    let out_existed = out_path.as_ref().is_some_and(|p| p.exists());

    let mut cmd = match limits.wrap {
        Wrap::Prlimit => {
            let mut c = Command::new("prlimit");
            c.arg(format!("--as={}", limits.mem_bytes))
                .arg("--")
                .arg(bin);
            c
        }
        Wrap::Ulimit => {
            let mut c = Command::new("sh");
            c.arg("-c")
                .arg(format!(
                    "ulimit -v {} && exec \"$0\" \"$@\"",
                    limits.mem_bytes / 1024
                ))
                .arg(bin);
            c
        }
        Wrap::None => Command::new(bin),
    };
    let stderr_path = dir.join("_stderr.txt");
    cmd.args(&case.args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join("_stdout.txt")).unwrap())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .env("RAYON_NUM_THREADS", limits.threads.to_string())
        .env("MALLOC_ARENA_MAX", "2")
        .env("RUST_BACKTRACE", "0")
        .env_remove("ASHRAY_DEVICE")
        .env_remove("ASHRAY_VALIDATE");
    let start = Instant::now();
    let mut child = cmd.spawn().expect("spawns the ashray binary");
    let mut timed_out = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) => {}
            Err(_) => break None,
        }
        if start.elapsed() > limits.timeout {
            let _ = child.kill();
            timed_out = true;
            break child.wait().ok();
        }
        std::thread::sleep(Duration::from_millis(15));
    };
    let wall = start.elapsed();
    let stderr =
        String::from_utf8_lossy(&std::fs::read(&stderr_path).unwrap_or_default()).into_owned();
    let (kind, why) = classify(
        case,
        status,
        timed_out,
        &stderr,
        out_path.as_deref(),
        out_existed,
    );
    Outcome {
        kind,
        status,
        wall,
        stderr,
        why,
    }
}

fn classify(
    case: &Case,
    status: Option<ExitStatus>,
    timed_out: bool,
    stderr: &str,
    out: Option<&Path>,
    out_existed: bool,
) -> (Kind, String) {
    if timed_out {
        return (Kind::Timeout, "killed at the timeout".into());
    }
    let Some(status) = status else {
        return (Kind::Signal, "no exit status".into());
    };
    if stderr.contains("has overflowed its stack") {
        return (Kind::StackOverflow, "stack overflow".into());
    }
    if stderr.contains("memory allocation of") || stderr.contains("out of memory") {
        return (
            Kind::Memory,
            "allocation failed under the memory cap".into(),
        );
    }
    if let Some(sig) = status.signal() {
        return match sig {
            6 | 9 => (
                Kind::Memory,
                format!("signal {sig} (abort/kill) under the memory cap"),
            ),
            _ => (Kind::Signal, format!("signal {sig}")),
        };
    }
    let code = status.code().unwrap_or(-1);
    if code == 101 || stderr.contains("panicked at") {
        return (Kind::Panic, format!("exit {code}, panic"));
    }
    if code != 0 {
        if let Some(p) = out.filter(|p| p.is_file() && !out_existed) {
            return (
                Kind::OutputLeft,
                format!("exit {code}, {} left behind", p.display()),
            );
        }
        // clap's usage errors (exit 2, with the usage line) always quote the token.
        let usage = code == 2 && stderr.starts_with("error:") && stderr.contains("Usage:");
        let named = case
            .needles
            .iter()
            .any(|n| !n.is_empty() && stderr.contains(n.as_str()));
        if !usage && !named {
            return (
                Kind::Unnamed,
                format!("exit {code}; stderr names none of {:?}", case.needles),
            );
        }
        return (Kind::Clean, format!("exit {code}"));
    }
    // Exit 0: a URI outside the folder must have been refused, which a success cannot
    // be for a buffer; for an image, only with a warning saying so.
    for (uri, image) in &case.outside {
        let refused = stderr.contains(uri.as_str())
            && [
                "outside",
                "refus",
                "not allowed",
                "asset-root",
                "asset root",
            ]
            .iter()
            .any(|w| stderr.contains(w));
        if !*image || !refused {
            return (
                Kind::ReadOutside,
                format!(
                    "exit 0 with {} uri {uri:?} outside the scene folder",
                    if *image { "image" } else { "buffer" }
                ),
            );
        }
    }
    let Some(out) = out else {
        return (Kind::Ok, "exit 0".into());
    };
    match image::open(out) {
        Err(e) => (
            Kind::BadOutput,
            format!("exit 0 but {}: {e}", out.display()),
        ),
        Ok(img) => {
            if let Some((w, h)) = case.expect_size {
                if (img.width(), img.height()) != (w, h) {
                    return (
                        Kind::BadOutput,
                        format!(
                            "exit 0 but the image is {}x{}, not {w}x{h}",
                            img.width(),
                            img.height()
                        ),
                    );
                }
            }
            if !img
                .to_rgb32f()
                .pixels()
                .all(|p| p.0.iter().all(|c| c.is_finite()))
            {
                return (Kind::BadOutput, "exit 0 with non-finite pixels".into());
            }
            (Kind::Ok, "exit 0, image decodes".into())
        }
    }
}
