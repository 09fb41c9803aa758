//! A fuzz harness for hostile input, on stable Rust: seeded, structure-aware mutations
//! of valid glTF/GLB files (JSON indices, counts, types, numbers, URIs, graphs,
//! extensions, cameras, geometry; GLB chunk framing; raw bytes) and of the
//! `ashray render` command line, each run through the real binary under a timeout and
//! a memory cap. Every case must end in a decodable image or a clean error naming the
//! input: never a panic, hang, blow-up, silent read outside the scene folder, or an
//! output left behind by a failure.
//!
//! Bounded by default (seed 0x5eed, 150 cases or 90 s); `ASHRAY_FUZZ_CASES`,
//! `ASHRAY_FUZZ_SECONDS`, `ASHRAY_FUZZ_SEED`, `ASHRAY_FUZZ_START`, `ASHRAY_FUZZ_JOBS`,
//! `ASHRAY_FUZZ_TIMEOUT` and `ASHRAY_FUZZ_MEM_MB` change that. Failing inputs land in
//! `target/fuzz/<kind>/<n>/` with a replay.sh. See docs/fuzzing.md.
#[path = "fuzz/cli.rs"]
mod cli;
#[path = "fuzz/corpus.rs"]
mod corpus;
#[path = "fuzz/mutate.rs"]
mod mutate;
#[path = "fuzz/rng.rs"]
mod rng;
#[path = "fuzz/run.rs"]
mod run;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use run::{Kind, Limits, Wrap};

fn env_u64(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim();
    let parsed = match v.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => v.parse().ok(),
    };
    Some(parsed.unwrap_or_else(|| panic!("{name}={v} is not a number")))
}

struct Record {
    n: u64,
    kind: Kind,
    seed_id: String,
    notes: Vec<String>,
    first_line: String,
    why: String,
    wall: Duration,
}

/// The line of stderr that says what went wrong (the error or the panic), else the first.
fn first_line(stderr: &str) -> String {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    let pick = lines
        .iter()
        .find(|l| {
            l.starts_with("error")
                || l.contains("panicked")
                || l.contains("memory allocation")
                || l.contains("overflowed")
        })
        .or(lines.first())
        .copied()
        .unwrap_or("(stderr empty)");
    let mut s: String = pick.chars().take(300).collect();
    if pick.chars().count() > 300 {
        s.push_str("...");
    }
    s
}

fn save_failure(fuzz_dir: &Path, work: &Path, case: &mutate::Case, out: &run::Outcome, line: &str) {
    let dest = fuzz_dir.join(out.kind.name()).join(case.n.to_string());
    let _ = std::fs::remove_dir_all(&dest);
    std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
    if std::fs::rename(work, &dest).is_err() {
        return;
    }
    let info = format!(
        "case {}\nseed file {}\nmutations:\n{}\noutcome {} ({}), {:.2} s, status {:?}\n",
        case.n,
        case.seed_id,
        case.notes
            .iter()
            .map(|n| format!("  {n}\n"))
            .collect::<String>(),
        out.kind.name(),
        out.why,
        out.wall.as_secs_f64(),
        out.status,
    );
    let _ = std::fs::write(dest.join("mutation.txt"), info);
    let _ = std::fs::write(dest.join("cmd.txt"), format!("{line}\n"));
    let _ = std::fs::write(
        dest.join("replay.sh"),
        format!("#!/bin/sh\n# Replays fuzz case {} from this folder.\ncd \"$(dirname \"$0\")\" && {line}\n", case.n),
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(
            dest.join("replay.sh"),
            std::fs::Permissions::from_mode(0o755),
        );
    }
}

#[test]
fn hostile_gltf_and_arguments_end_cleanly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_ashray"));
    let campaign = env_u64("ASHRAY_FUZZ_SEED").unwrap_or(0x5eed);
    let start = env_u64("ASHRAY_FUZZ_START").unwrap_or(0);
    let (cases, seconds) = match (env_u64("ASHRAY_FUZZ_CASES"), env_u64("ASHRAY_FUZZ_SECONDS")) {
        (None, None) => (150, Some(90)),
        (Some(c), s) => (c, s),
        (None, Some(s)) => (u64::MAX - start, Some(s)),
    };
    let jobs = env_u64("ASHRAY_FUZZ_JOBS")
        .map(|j| j.max(1) as usize)
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map_or(1, |n| n.get())
                .min(4)
        });
    let mem_bytes = env_u64("ASHRAY_FUZZ_MEM_MB").unwrap_or(2048) << 20;
    let limits = Limits {
        timeout: Duration::from_secs(env_u64("ASHRAY_FUZZ_TIMEOUT").unwrap_or(20)),
        mem_bytes,
        wrap: run::detect_wrap(mem_bytes),
        threads: 1,
    };
    if matches!(limits.wrap, Wrap::None) {
        eprintln!("fuzz: neither prlimit nor `ulimit -v` works here: running without a memory cap");
    }

    mutate::install_quiet_hook();
    let (seeds, notes) = corpus::load_seeds(root);
    for n in &notes {
        eprintln!("fuzz: {n}");
    }
    assert!(!seeds.is_empty(), "no seed files found");

    // target/<profile>/ashray -> target/fuzz
    let fuzz_dir = bin
        .parent()
        .and_then(Path::parent)
        .map_or_else(|| root.join("target"), Path::to_path_buf)
        .join("fuzz");
    let _ = std::fs::remove_dir_all(&fuzz_dir);
    let canary_dir = fuzz_dir.join("canary");
    std::fs::create_dir_all(&canary_dir).unwrap();
    for s in &seeds {
        for (i, b) in s.buffers.iter().enumerate() {
            std::fs::write(mutate::canary_abs(&canary_dir, s, Some(i)), b).unwrap();
        }
        std::fs::write(mutate::canary_abs(&canary_dir, s, None), &s.image).unwrap();
    }
    let work_dir = fuzz_dir.join("work");

    let t0 = Instant::now();
    let next = AtomicU64::new(start);
    let end = start.saturating_add(cases);
    let records = Mutex::new(Vec::<Record>::new());
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                if seconds.is_some_and(|s| t0.elapsed() >= Duration::from_secs(s)) {
                    break;
                }
                let n = next.fetch_add(1, Ordering::SeqCst);
                if n >= end {
                    break;
                }
                let case = mutate::make_case(&seeds, campaign, n, &canary_dir);
                let dir = work_dir.join(n.to_string());
                let out = run::run_case(&bin, &dir, &case, &limits);
                let line = run::shell_line(&bin, &case, &limits);
                let fl = first_line(&out.stderr);
                if out.kind.is_failure() {
                    save_failure(&fuzz_dir, &dir, &case, &out, &line);
                } else {
                    let _ = std::fs::remove_dir_all(&dir);
                }
                records.lock().unwrap().push(Record {
                    n,
                    kind: out.kind,
                    seed_id: case.seed_id.clone(),
                    notes: case.notes.clone(),
                    first_line: fl,
                    why: out.why,
                    wall: out.wall,
                });
            });
        }
    });
    let _ = std::fs::remove_dir_all(&work_dir);
    let mut records = records.into_inner().unwrap();
    records.sort_by_key(|r| r.n);

    let mut by_kind: BTreeMap<Kind, Vec<&Record>> = BTreeMap::new();
    for r in &records {
        by_kind.entry(r.kind).or_default().push(r);
    }
    let failures: usize = records.iter().filter(|r| r.kind.is_failure()).count();
    let mut s = format!(
        "ashray fuzz: seed {campaign:#x}, cases {start}..{} ({} tried in {:.0} s, {jobs} job(s), timeout {} s, memory cap {} MiB via {})\n",
        start + records.len() as u64,
        records.len(),
        t0.elapsed().as_secs_f64(),
        limits.timeout.as_secs(),
        mem_bytes >> 20,
        match limits.wrap {
            Wrap::Prlimit => "prlimit --as",
            Wrap::Ulimit => "ulimit -v",
            Wrap::None => "nothing (no cap)",
        }
    );
    s.push_str(&format!("  {:<20} {:>6}\n", "outcome", "cases"));
    for (k, rs) in &by_kind {
        s.push_str(&format!(
            "  {:<20} {:>6}{}\n",
            k.name(),
            rs.len(),
            if k.is_failure() { "  FAIL" } else { "" }
        ));
    }
    s.push_str(&format!(
        "  handled cleanly {} of {}, failures {failures}\n",
        records.len() - failures,
        records.len()
    ));
    for (k, rs) in by_kind.iter().filter(|(k, _)| k.is_failure()) {
        s.push_str(&format!(
            "\n{} (target/fuzz/{}/<n>/):\n",
            k.name(),
            k.name()
        ));
        for r in rs.iter().take(5) {
            s.push_str(&format!(
                "  #{} {} [{}]: {}\n",
                r.n,
                r.seed_id,
                r.why,
                r.notes.join("; ")
            ));
            s.push_str(&format!("      stderr: {}\n", r.first_line));
        }
    }
    let tsv: String = records
        .iter()
        .map(|r| {
            format!(
                "{}\t{}\t{}\t{:.2}\t{}\t{}\n",
                r.n,
                r.kind.name(),
                r.seed_id,
                r.wall.as_secs_f64(),
                r.notes.join("; ").replace('\t', " "),
                r.first_line.replace('\t', " ")
            )
        })
        .collect();
    std::fs::create_dir_all(&fuzz_dir).unwrap();
    let _ = std::fs::write(fuzz_dir.join("cases.tsv"), tsv);
    let _ = std::fs::write(fuzz_dir.join("summary.txt"), &s);
    eprintln!("{s}");
    assert_eq!(failures, 0, "{failures} fuzz case(s) failed:\n{s}");
}
