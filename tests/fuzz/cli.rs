//! Mutations of the `ashray render` command line: numbers out of range, not numbers,
//! NaN, repeated and unknown flags, odd output paths and scene arguments.
use crate::mutate::Case;
use crate::rng::Rng;

#[derive(Clone, Copy, PartialEq)]
enum K {
    Dim,
    Spp,
    Depth,
    LightSamples,
    Index,
    Float,
    Seed,
}

const FLAGS: &[(&str, K, &[&str])] = &[
    ("--width", K::Dim, &["image size", "width"]),
    ("--height", K::Dim, &["image size", "height"]),
    ("--spp", K::Spp, &["spp"]),
    ("--max-depth", K::Depth, &["max depth"]),
    ("--light-samples", K::LightSamples, &["light samples"]),
    ("--camera", K::Index, &["camera"]),
    ("--scene-index", K::Index, &["scene index", "scene-index"]),
    ("--exposure", K::Float, &["exposure"]),
    ("--fov", K::Float, &["field of view", "fov"]),
    (
        "--min-throughput",
        K::Float,
        &["min throughput", "throughput"],
    ),
    ("--seed", K::Seed, &["seed"]),
];

const GENERIC: &[&str] = &[
    "0",
    "-1",
    "-0",
    "4294967295",
    "4294967296",
    "99999999999999999999",
    "abc",
    "",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e9",
    "1e-9",
    "0x10",
    "1.5",
    " 3",
    "+3",
    "\u{0661}\u{0662}",
    "3abc",
];

fn specific(k: K) -> &'static [&'static str] {
    match k {
        K::Dim => &["1", "16384", "16385", "2"],
        K::Spp => &["65536", "65537", "1"],
        K::Depth => &["0", "1024", "1025"],
        K::LightSamples => &["1", "1024", "1025"],
        K::Index => &["0", "1", "2", "99", "18446744073709551615"],
        K::Float => &[
            "65", "-65", "64", "1e39", "180", "0.0001", "179.9999", "1e-45", "-90",
        ],
        K::Seed => &["4294967295", "1"],
    }
}

const OUTPUTS: &[&str] = &[
    "nodir/out.png",
    "out",
    "out.txt",
    "out.PNG",
    "out.exr",
    ".",
    "",
    "isdir.png",
    "/proc/out.png",
    "sub/deeper/out.exr",
    "out.png/",
    "scene",
    "-",
    "out.jpg",
    ".png",
];

struct Opts {
    scene: String,
    opts: Vec<(String, Option<String>)>,
}

impl Opts {
    fn last(&self, flag: &str) -> Option<&str> {
        self.opts
            .iter()
            .rev()
            .find(|(f, _)| f == flag)
            .and_then(|(_, v)| v.as_deref())
    }
    fn set(&mut self, flag: &str, v: &str) {
        match self.opts.iter_mut().find(|(f, _)| f == flag) {
            Some(o) => o.1 = Some(v.to_string()),
            None => self.opts.push((flag.to_string(), Some(v.to_string()))),
        }
    }
}

fn needles_of(flag: &str) -> Vec<String> {
    let mut n = vec![flag.to_string()];
    if let Some((_, _, syn)) = FLAGS.iter().find(|f| f.0 == flag) {
        n.extend(syn.iter().map(|s| s.to_string()));
    }
    if flag == "-o" {
        n.push("output".into());
    }
    n
}

pub fn mutate_cli(case: &mut Case, rng: &mut Rng) {
    let mut o = Opts {
        scene: case.args[1].clone(),
        opts: Vec::new(),
    };
    let mut it = case.args[2..].iter();
    while let Some(f) = it.next() {
        let v = if f == "--cpu" {
            None
        } else {
            it.next().cloned()
        };
        o.opts.push((f.clone(), v));
    }
    let n_ops = rng.range(1, 3);
    for _ in 0..n_ops {
        let note = match rng.below(20) {
            0..=8 => {
                let (flag, k, _) = *rng.pick(FLAGS);
                let v = if rng.chance(0.5) {
                    *rng.pick(GENERIC)
                } else {
                    *rng.pick(specific(k))
                };
                o.set(flag, v);
                case.needles.extend(needles_of(flag));
                if k == K::Dim {
                    case.expect_size = None;
                }
                format!("{flag} {v:?}")
            }
            9 => {
                let flag = *rng.pick(&["--width", "--height", "--spp", "-o"]);
                o.opts.retain(|(f, _)| f != flag);
                if flag == "-o" {
                    case.out = Some("render.png".into());
                }
                if flag == "--width" || flag == "--height" {
                    case.expect_size = None;
                }
                format!("{flag} left out")
            }
            10 => {
                let (flag, k, _) = *rng.pick(FLAGS);
                let v = *rng.pick(specific(k));
                o.opts.push((flag.to_string(), Some(v.to_string())));
                o.opts.push((flag.to_string(), Some("1".into())));
                case.needles.extend(needles_of(flag));
                case.expect_size = None;
                format!("{flag} given twice ({v:?}, then 1)")
            }
            11 => {
                let t = *rng.pick(&["--bogus", "-x", "--width=", "--spp=-3", "--cpu=yes", "--"]);
                o.opts.push((t.to_string(), None));
                let flag = t.split('=').next().unwrap_or(t);
                case.needles.push(flag.to_string());
                case.needles.push(t.to_string());
                case.expect_size = None;
                format!("extra token {t:?}")
            }
            12 => {
                let (flag, _, _) = *rng.pick(FLAGS);
                o.opts.retain(|(f, _)| f != flag);
                o.opts.push((flag.to_string(), None));
                case.needles.extend(needles_of(flag));
                case.expect_size = None;
                format!("{flag} at the end with no value")
            }
            13..=15 => {
                let v = *rng.pick(OUTPUTS);
                if v == "isdir.png" {
                    case.dirs.push(v.into());
                }
                o.set("-o", v);
                case.out = Some(v.to_string());
                case.needles.extend(needles_of("-o"));
                if !v.is_empty() && v != "." && v != "-" {
                    case.needles.push(v.to_string());
                }
                format!("-o {v:?}")
            }
            16 | 17 => {
                let name = case.scene_rel.rsplit('/').next().unwrap_or("x").to_string();
                let stem = name
                    .rsplit_once('.')
                    .map_or(name.as_str(), |s| s.0)
                    .to_string();
                let ext = name
                    .rsplit_once('.')
                    .map_or("", |s| s.1)
                    .to_ascii_uppercase();
                let v = match rng.below(8) {
                    0 => "scene/nope.gltf".to_string(),
                    1 => "scene".to_string(),
                    2 => {
                        case.files
                            .push(("scene/noext".into(), case.scene_bytes.clone()));
                        "scene/noext".to_string()
                    }
                    3 => {
                        let p = format!("scene/{stem}.{ext}");
                        case.files.push((p.clone(), case.scene_bytes.clone()));
                        p
                    }
                    4 => String::new(),
                    5 => "builtin:nope".to_string(),
                    6 => format!(".//scene//{name}"),
                    _ => "scene/../scene/./".to_string() + &name,
                };
                case.needles.push(v.clone());
                if v.is_empty() {
                    // Nothing to quote: the message must say which argument is empty.
                    case.needles.push("SCENE argument is empty".into());
                }
                if let Some(b) = v.strip_prefix("builtin:") {
                    case.needles.push(format!("'{b}'"));
                }
                if v.ends_with(&name) {
                    // Still the scene: expect it to render as before.
                } else {
                    case.expect_size = None;
                }
                let note = format!("scene argument {v:?}");
                o.scene = v;
                note
            }
            _ => {
                let f = *rng.pick(&["--f64", "--headlight", "--explain", "--json"]);
                o.opts.push((f.to_string(), None));
                f.to_string()
            }
        };
        case.notes.push(format!("cli: {note}"));
    }
    cost_guard(&mut o, case);
    let mut args = vec!["render".to_string(), o.scene.clone()];
    for (f, v) in &o.opts {
        args.push(f.clone());
        if let Some(v) = v {
            args.push(v.clone());
        }
    }
    case.args = args;
}

/// Keeps accepted settings cheap: a valid but enormous render is not a bug, so the
/// mutator does not ask for one (at most 4 Mpixel and 3e7 light samples).
fn cost_guard(o: &mut Opts, case: &mut Case) {
    let num = |o: &Opts, f: &str, default: u64| -> Option<u64> {
        match o.last(f) {
            None if !o.opts.iter().any(|(g, _)| g == f) => Some(default),
            Some(v) => v.parse::<u32>().ok().map(u64::from),
            None => None,
        }
    };
    let w = o.last("--width").and_then(|v| v.parse::<u32>().ok());
    let h = o.last("--height").and_then(|v| v.parse::<u32>().ok());
    let (w, h) = match (w, h) {
        (Some(w), Some(h)) => (w as u64, h as u64),
        (Some(w), None) => (w as u64, w as u64 * 3 / 4),
        (None, Some(h)) => (h as u64 * 4 / 3, h as u64),
        (None, None) => (640, 480),
    };
    let spp = num(o, "--spp", 4).unwrap_or(1);
    let ls = num(o, "--light-samples", 4).unwrap_or(1);
    if w * h > 1 << 22 {
        o.set("--height", "16385");
        o.set("--width", "16");
        case.notes
            .push("cli: cost guard: --width 16 --height 16385".into());
        case.needles.extend(needles_of("--height"));
    } else if w * h * spp * ls > 30_000_000 {
        o.set("--spp", "1");
        o.set("--light-samples", "1");
        case.notes
            .push("cli: cost guard: --spp 1 --light-samples 1".into());
    }
}
